# The batch evaluator: compiled clips, the job-shaped SIMD sampler, local-to-model in batch and
# the worker pool. kernels.cpp is compiled once per SIMD target by Highway (see its header).
find_package(hwy REQUIRED)

add_library(inbetween_batch
  compiled_clip.cpp
  sampling_steps.cpp
  sampling_context.cpp
  sample_job.cpp
  local_to_model_job.cpp
  worker_pool.cpp
  simd_target.cpp
  kernels.cpp
)
add_library(inbetween::batch ALIAS inbetween_batch)
target_include_directories(inbetween_batch
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(inbetween_batch PUBLIC inbetween::runtime PRIVATE hwy::hwy Threads::Threads)
inbetween_warnings(inbetween_batch)
# kernels.cpp is every kernel for every SIMD target: full debug information makes its object
# (and the assembler's memory) several times larger. Line tables are enough to profile it.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" OR CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set_source_files_properties(kernels.cpp PROPERTIES COMPILE_OPTIONS
                              "$<$<CONFIG:Debug,RelWithDebInfo>:-g1>")
endif()
