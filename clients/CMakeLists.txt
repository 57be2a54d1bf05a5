# Every client module is a subfolder with its own CMakeLists.txt (C++ client library, networked
# characters, …); each is added here automatically.
file(GLOB client_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${client_dirs})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
