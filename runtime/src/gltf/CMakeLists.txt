# inbetween::gltf — glTF 2.0 import (gltf_import.cpp) and export (gltf_export.cpp) with tinygltf.
file(GLOB gltf_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(gltf_sources)
  add_library(inbetween_gltf ${gltf_sources})
  add_library(inbetween::gltf ALIAS inbetween_gltf)
  target_include_directories(inbetween_gltf PUBLIC include)
  target_link_libraries(inbetween_gltf PUBLIC inbetween::runtime PRIVATE TinyGLTF::TinyGLTF
                                              nlohmann_json::nlohmann_json)
  inbetween_warnings(inbetween_gltf)
endif()
