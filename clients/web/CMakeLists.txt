# The browser viewer and the JavaScript client: `flatc --ts` writes the protocol code into the
# build folder, and build.mjs bundles it with esbuild (from this folder's node_modules, which
# scripts/setup installs with `npm ci`; nothing is downloaded at build time) into
#   ${CMAKE_BINARY_DIR}/clients/web/dist   index.html, viewer.js, viewer.css: what `inbetween
#                                          serve` serves over HTTP by default
#   ${CMAKE_BINARY_DIR}/clients/web/node   inbetween.mjs, the client for Node (cli.mjs, tests)
# Without node or node_modules the target is left out, and CMake says why.
find_program(INBETWEEN_NODE node)
set(web_modules ${CMAKE_CURRENT_SOURCE_DIR}/node_modules)
set(INBETWEEN_WEB_BUILD ${CMAKE_CURRENT_BINARY_DIR} CACHE INTERNAL
    "Where inbetween_web writes dist/ and node/")
if(NOT INBETWEEN_NODE)
  message(STATUS "inbetween_web: no node on PATH, the web viewer is not built (scripts/setup "
                 "installs nodejs)")
  set(INBETWEEN_WEB_ENABLED OFF CACHE INTERNAL "")
  return()
endif()
if(NOT IS_DIRECTORY ${web_modules}/esbuild OR NOT IS_DIRECTORY ${web_modules}/three
   OR NOT IS_DIRECTORY ${web_modules}/flatbuffers)
  message(STATUS "inbetween_web: ${web_modules} lacks esbuild, three or flatbuffers, the web "
                 "viewer is not built (scripts/setup runs `npm ci` in clients/web)")
  set(INBETWEEN_WEB_ENABLED OFF CACHE INTERNAL "")
  return()
endif()
set(INBETWEEN_WEB_ENABLED ON CACHE INTERNAL "Whether inbetween_web is built")

set(generated ${CMAKE_CURRENT_BINARY_DIR}/generated)
inbetween_flatc(web_protocol_stamp SCHEMA ${INBETWEEN_SCHEMA_FILE} OUT_DIR ${generated}
                LANGUAGE ts)
set(web_sources
  src/cli.ts src/client.ts src/compact.ts src/format.ts src/frame-print.ts src/node.ts
  src/protocol.ts src/viewer.ts src/index.html src/viewer.css build.mjs package-lock.json)
list(TRANSFORM web_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
set(web_outputs
  ${CMAKE_CURRENT_BINARY_DIR}/dist/index.html ${CMAKE_CURRENT_BINARY_DIR}/dist/viewer.js
  ${CMAKE_CURRENT_BINARY_DIR}/dist/viewer.css ${CMAKE_CURRENT_BINARY_DIR}/node/inbetween.mjs)
add_custom_command(
  OUTPUT ${web_outputs}
  COMMAND ${INBETWEEN_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/build.mjs --generated ${generated}
          --out ${CMAKE_CURRENT_BINARY_DIR}
  DEPENDS ${web_protocol_stamp} ${web_sources}
  COMMENT "esbuild: web viewer and Node client → ${CMAKE_CURRENT_BINARY_DIR}"
  VERBATIM)
add_custom_target(inbetween_web ALL DEPENDS ${web_outputs})
