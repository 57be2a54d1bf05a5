# Every client module, a subfolder with its own CMakeLists.txt; a new one is added here.
add_subdirectory(cpp)
add_subdirectory(characters)
add_subdirectory(load)
add_subdirectory(nats)
add_subdirectory(record)
add_subdirectory(python)
add_subdirectory(web)
