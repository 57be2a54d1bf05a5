# libFuzzer targets (clang only): configured by scripts/fuzz with -DINBETWEEN_FUZZ=ON, which makes
# the top-level CMakeLists.txt instrument every target for coverage (-fsanitize=fuzzer-no-link).
# Run them with their seed corpus (corpus/NAME; make_*_seeds.py wrote the hand-made ones) and
# dictionary (dict/NAME.dict), e.g.
#   build/fuzz/fuzz/fuzz_gltf -dict=fuzz/dict/gltf.dict -max_total_time=60 CORPUS_COPY
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "INBETWEEN_FUZZ needs clang (libFuzzer); configure with CXX=clang++")
endif()

# inbetween_add_fuzzer(NAME SOURCE LIBS …): one libFuzzer executable.
function(inbetween_add_fuzzer name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  inbetween_warnings(${name})
endfunction()

inbetween_add_fuzzer(fuzz_envelope fuzz_envelope.cpp inbetween::schema)
inbetween_add_fuzzer(fuzz_gltf fuzz_gltf.cpp inbetween::gltf inbetween::batch)
inbetween_add_fuzzer(fuzz_bvh fuzz_bvh.cpp inbetween::bvh inbetween::batch)
inbetween_add_fuzzer(fuzz_websocket fuzz_websocket.cpp inbetween::websocket inbetween::schema)
