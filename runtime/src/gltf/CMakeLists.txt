# inbetween::gltf — glTF 2.0 import (gltf_import.cpp) and export (gltf_export.cpp) with tinygltf,
# and event lists in JSON (gltf_events.cpp: extras.events and events sidecar files).
add_library(inbetween_gltf gltf_import.cpp gltf_export.cpp gltf_events.cpp)
add_library(inbetween::gltf ALIAS inbetween_gltf)
target_include_directories(inbetween_gltf PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(inbetween_gltf PUBLIC inbetween::runtime PRIVATE TinyGLTF::TinyGLTF
                                            nlohmann_json::nlohmann_json)
inbetween_warnings(inbetween_gltf)
