# inbetween::demo — the built-in demo rig and clips (demo_rig.cpp: no files, nothing beyond the
# core) and its skinned body (demo_mesh.cpp), with the whole library as GLB bytes, hence glTF.
add_library(inbetween_demo demo_rig.cpp demo_mesh.cpp)
add_library(inbetween::demo ALIAS inbetween_demo)
target_include_directories(inbetween_demo PUBLIC include)
target_link_libraries(inbetween_demo PUBLIC inbetween::runtime inbetween::gltf)
inbetween_warnings(inbetween_demo)
