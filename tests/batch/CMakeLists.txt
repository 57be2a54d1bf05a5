set(batch_test_sources
  compiled_clip_test.cpp
  local_to_model_job_test.cpp
  quantized_keys_test.cpp
  sample_job_test.cpp
  simd_target_test.cpp
  time_mapping_test.cpp
  worker_pool_test.cpp
)
inbetween_add_test(batch_tests SOURCES ${batch_test_sources} LIBS inbetween::batch inbetween::gltf)
# White-box tests of the module's private helpers (time_mapping_test.cpp) include its headers.
target_include_directories(batch_tests PRIVATE ${CMAKE_SOURCE_DIR}/runtime/src/batch)
