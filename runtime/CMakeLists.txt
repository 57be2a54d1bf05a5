# The runtime: one library target per module. The core depends on the standard library and GLM
# alone; importers and the batch evaluator are modules of their own on top of it.
add_library(inbetween_runtime
  src/math.cpp
  src/asset.cpp
  src/track.cpp
  src/clip.cpp
  src/clip_events.cpp
  src/skeleton.cpp
  src/pose.cpp
  src/reference_evaluator.cpp
  src/root_motion.cpp
)
add_library(inbetween::runtime ALIAS inbetween_runtime)
target_include_directories(inbetween_runtime PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(inbetween_runtime PUBLIC glm::glm)
inbetween_warnings(inbetween_runtime)

# Modules on top of the core, each in its own folder with its own CMakeLists.txt.
add_subdirectory(src/gltf)
add_subdirectory(src/demo)
add_subdirectory(src/batch)
add_subdirectory(src/bvh)
add_subdirectory(src/loader)
add_subdirectory(src/blend)
