# The batch evaluator: compiled clips, the job-shaped SIMD sampler, local-to-model in batch and
# the worker pool. kernels.cpp is compiled once per SIMD target by Highway (see its header).
find_package(hwy REQUIRED)

add_library(inbetween_batch
  compiled_clip.cpp
  sampling_context.cpp
  sample_job.cpp
  local_to_model_job.cpp
  worker_pool.cpp
  simd_target.cpp
  kernels.cpp
)
add_library(inbetween::batch ALIAS inbetween_batch)
target_include_directories(inbetween_batch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(inbetween_batch PUBLIC inbetween::runtime PRIVATE hwy::hwy Threads::Threads)
inbetween_warnings(inbetween_batch)
