# cmake -DWRITER=… -DNODE=… -DOUT_DIR=… -P run_validator.cmake: writes the demo library with its
# body (write_demo_library: DemoRig.glb, the server's bytes, and DemoRig.gltf) and runs Khronos'
# glTF-Validator on both (validate.js). Fails on any error or warning; prints "SKIPPED: …", which
# ctest reads as a skip, when node or the gltf-validator package (scripts/setup's npm step) is
# missing. A control copy of the .gltf whose mesh node has a transform (a warning: glTF ignores a
# skinned mesh node's transform) must fail, so a validator that reports nothing cannot pass.
if(NOT NODE)
  message("SKIPPED: node was not found when the build was configured (scripts/setup installs it)")
  return()
endif()
execute_process(COMMAND "${WRITER}" "${OUT_DIR}" RESULT_VARIABLE written)
if(NOT written EQUAL 0)
  message(FATAL_ERROR "write_demo_library failed (${written})")
endif()
get_filename_component(here "${CMAKE_CURRENT_LIST_FILE}" DIRECTORY)
execute_process(COMMAND "${NODE}" "${here}/validate.js" "${OUT_DIR}/DemoRig.glb"
                        "${OUT_DIR}/DemoRig.gltf"
                RESULT_VARIABLE validated)
if(validated EQUAL 77)
  return()  # validate.js printed why
endif()
if(NOT validated EQUAL 0)
  message(FATAL_ERROR "glTF-Validator found errors or warnings in the demo library (${validated})")
endif()

file(READ "${OUT_DIR}/DemoRig.gltf" gltf_text)
string(REPLACE "\"skin\": 0" "\"skin\": 0, \"translation\": [0, 1, 0]" control "${gltf_text}")
if(control STREQUAL gltf_text)
  message(FATAL_ERROR "the control file could not be made: no '\"skin\": 0' in DemoRig.gltf")
endif()
file(WRITE "${OUT_DIR}/control/DemoRig.gltf" "${control}")
message("The control file must fail with NODE_SKINNED_MESH_LOCAL_TRANSFORMS:")
execute_process(COMMAND "${NODE}" "${here}/validate.js" "${OUT_DIR}/control/DemoRig.gltf"
                RESULT_VARIABLE control_validated OUTPUT_VARIABLE control_output)
message("${control_output}")
if(NOT control_validated EQUAL 1 OR NOT control_output MATCHES "NODE_SKINNED_MESH_LOCAL_TRANSFORMS")
  message(FATAL_ERROR "glTF-Validator did not flag the control file (${control_validated})")
endif()
