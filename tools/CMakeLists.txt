# The `inbetween` executable: main.cpp plus every *_command.cpp in this folder.
file(GLOB command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_command.cpp)
add_executable(inbetween main.cpp ${command_sources})
target_link_libraries(inbetween PRIVATE CLI11::CLI11 inbetween::runtime nlohmann_json::nlohmann_json)
# Module libraries, linked when the module exists.
foreach(lib inbetween_gltf inbetween_demo inbetween_batch inbetween_server inbetween_client
            inbetween_load inbetween_characters inbetween_record)
  if(TARGET ${lib})
    target_link_libraries(inbetween PRIVATE ${lib})
  endif()
endforeach()
inbetween_warnings(inbetween)
