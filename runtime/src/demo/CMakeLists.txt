# inbetween::demo — the built-in demo rig and clips (no files, no dependencies beyond the core).
add_library(inbetween_demo demo_rig.cpp)
add_library(inbetween::demo ALIAS inbetween_demo)
target_include_directories(inbetween_demo PUBLIC include)
target_link_libraries(inbetween_demo PUBLIC inbetween::runtime)
inbetween_warnings(inbetween_demo)
