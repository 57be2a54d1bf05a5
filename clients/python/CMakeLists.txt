# The Python client: flatc --python generates the protocol package from schema/inbetween.fbs into
# BUILD_DIR/python at build time, beside a copy of inbetween_client, so that
#   PYTHONPATH=BUILD_DIR/python /usr/bin/python3 -m inbetween_client list --server HOST:PORT
# works from any build directory (nothing generated is committed).
set(python_out ${CMAKE_BINARY_DIR}/python)
inbetween_flatc(python_stamp SCHEMA ${INBETWEEN_SCHEMA_FILE} OUT_DIR ${python_out}
                LANGUAGE python)
set(package_sources)
foreach(file __init__.py __main__.py _generated.py client.py compact.py)
  list(APPEND package_sources ${CMAKE_CURRENT_SOURCE_DIR}/inbetween_client/${file})
endforeach()
set(package_stamp ${python_out}/inbetween_client.stamp)
add_custom_command(
  OUTPUT ${package_stamp}
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/inbetween_client
          ${python_out}/inbetween_client
  COMMAND ${CMAKE_COMMAND} -E touch ${package_stamp}
  DEPENDS ${package_sources}
  COMMENT "Python package inbetween_client → ${python_out}"
  VERBATIM)
add_custom_target(inbetween_python ALL DEPENDS ${python_stamp} ${package_stamp})
