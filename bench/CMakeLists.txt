# One Google Benchmark executable per module, bench_<module>, all in <build>/bench so that
# scripts/bench finds and runs every one of them.
add_executable(bench_batch batch/bench_batch.cpp)
target_link_libraries(bench_batch PRIVATE inbetween::batch benchmark::benchmark)
set_target_properties(bench_batch PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
inbetween_warnings(bench_batch)
