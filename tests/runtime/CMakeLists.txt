set(runtime_test_sources
  clip_events_test.cpp
  clip_test.cpp
  interpolation_test.cpp
  math_test.cpp
  pose_test.cpp
  reference_evaluator_test.cpp
  root_motion_test.cpp
  skeleton_test.cpp
  track_test.cpp
)
inbetween_add_test(runtime_tests SOURCES ${runtime_test_sources} LIBS inbetween::runtime)
