# inbetween::loader — one entry point for every animation file format the project reads (glTF,
# BVH), chosen by the file's extension, so the tool and the server dispatch the same way.
add_library(inbetween_loader load_animation_file.cpp)
add_library(inbetween::loader ALIAS inbetween_loader)
target_include_directories(inbetween_loader PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# Public: LoadOptions holds each importer's options.
target_link_libraries(inbetween_loader PUBLIC inbetween::gltf inbetween::bvh)
inbetween_warnings(inbetween_loader)
