# BVH import: the parser on files written by the tests, the real mocap files in ../shared/data
# (against three.js's conversion of one of them), the formats' one entry point
# (inbetween::loader) with `inbetween sample` on .bvh files, and BVH clips in the server's library.
inbetween_add_test(bvh_tests
  SOURCES bvh_import_test.cpp bvh_files_test.cpp load_animation_file_test.cpp
          bvh_library_test.cpp
  LIBS inbetween::bvh inbetween::loader inbetween::server inbetween::client
       nlohmann_json::nlohmann_json)
# load_animation_file_test.cpp runs the built `inbetween` executable.
add_dependencies(bvh_tests inbetween)
