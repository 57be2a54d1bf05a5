# One Google Benchmark executable per module, bench_<module>, all in <build>/bench so that
# scripts/bench finds and runs every one of them.
add_executable(bench_batch batch/bench_batch.cpp)
target_link_libraries(bench_batch PRIVATE inbetween::batch benchmark::benchmark)
set_target_properties(bench_batch PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
inbetween_warnings(bench_batch)

# Sampling real motion capture (../shared/data/bvh, found through INBETWEEN_SHARED_DIR; every case
# skips with a message without it).
add_executable(bench_bvh bvh/bench_bvh.cpp)
target_link_libraries(bench_bvh PRIVATE inbetween::batch inbetween::bvh benchmark::benchmark)
target_compile_definitions(bench_bvh PRIVATE INBETWEEN_SHARED_DIR="${INBETWEEN_SHARED_DIR}")
set_target_properties(bench_bvh PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
inbetween_warnings(bench_bvh)

# Sampling every real clip of the shared data (../shared/data/gltf and mocap-gltf) per SIMD target,
# beside the reference evaluator (issue 15); every case skips with a message without the data.
add_executable(bench_clips clips/bench_clips.cpp)
target_link_libraries(bench_clips PRIVATE inbetween::batch inbetween::gltf benchmark::benchmark)
target_compile_definitions(bench_clips PRIVATE INBETWEEN_SHARED_DIR="${INBETWEEN_SHARED_DIR}")
set_target_properties(bench_clips PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
inbetween_warnings(bench_clips)

# Blending layer poses: BlendJob beside the reference blend (issue 14).
add_executable(bench_blend blend/bench_blend.cpp)
target_link_libraries(bench_blend PRIVATE inbetween::blend benchmark::benchmark)
set_target_properties(bench_blend PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
inbetween_warnings(bench_blend)

# Frame codecs (issue 11): float32 and Compact frames built and decoded, beside a memcpy of a frame.
add_executable(bench_schema schema/bench_schema.cpp)
target_link_libraries(bench_schema PRIVATE inbetween::schema inbetween::demo benchmark::benchmark)
set_target_properties(bench_schema PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
inbetween_warnings(bench_schema)
