# Compositions: the reference blend against hand-computed cases and the semantics' defining
# properties, BlendJob against the reference on every SIMD target, compositions of the demo rig's
# clips against the reference evaluator.
inbetween_add_test(blend_tests
  SOURCES composition_test.cpp reference_blend_test.cpp blend_job_test.cpp
          composition_json_test.cpp sample_composition_test.cpp
  LIBS inbetween::blend inbetween::blend_json inbetween::demo nlohmann_json::nlohmann_json)
# sample_composition_test.cpp runs the built `inbetween` executable.
add_dependencies(blend_tests inbetween)
