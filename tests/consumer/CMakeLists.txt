# A project that uses an installed Inbetween as an engine's build would: find_package only, no
# path into the source or build tree (tests/install/test_install.py builds it against a fresh
# prefix). It checks that every installed header compiles on its own through the targets' usage
# requirements, the C header as C too, and links and runs a program on the C++ targets.
cmake_minimum_required(VERSION 3.25)
project(InbetweenConsumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(Inbetween CONFIG REQUIRED)
get_filename_component(prefix_include ${Inbetween_DIR}/../../../include ABSOLUTE)

# One translation unit per installed header, including nothing else: a header that needs another
# include first, or that names a private header, fails here. Globbing the installed prefix is the
# point: a header installed by mistake is checked too.
file(GLOB_RECURSE installed_headers RELATIVE ${prefix_include} ${prefix_include}/inbetween/*.h)
if(NOT installed_headers)
  message(FATAL_ERROR "no headers under ${prefix_include}/inbetween")
endif()
set(header_units)
foreach(header ${installed_headers})
  string(MAKE_C_IDENTIFIER ${header} unit)
  set(unit_file ${CMAKE_CURRENT_BINARY_DIR}/headers/${unit}.cpp)
  file(WRITE ${unit_file} "#include <${header}>\n")
  list(APPEND header_units ${unit_file})
endforeach()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/headers/c_api.c "#include <inbetween/inbetween.h>\n")
add_library(header_checks OBJECT ${header_units} ${CMAKE_CURRENT_BINARY_DIR}/headers/c_api.c)
target_link_libraries(header_checks PRIVATE Inbetween::runtime Inbetween::gltf Inbetween::batch
                                            Inbetween::schema Inbetween::client Inbetween::c)
target_compile_options(header_checks PRIVATE -Wall -Wextra -Werror)
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/headers/c_api.c PROPERTIES
                            COMPILE_OPTIONS "-std=c99;-Wpedantic")

add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE Inbetween::gltf Inbetween::batch Inbetween::client)
