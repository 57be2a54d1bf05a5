# Compositions: the reference blend against hand-computed cases and the semantics' defining
# properties, BlendJob against the reference on every SIMD target, compositions of the demo rig's
# clips against the reference evaluator.
inbetween_add_test(blend_tests
  SOURCES composition_test.cpp reference_blend_test.cpp blend_job_test.cpp
  LIBS inbetween::blend inbetween::demo)
