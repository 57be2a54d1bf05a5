# inbetween::bvh — BVH motion-capture import. The standard library, GLM and the runtime core only.
add_library(inbetween_bvh bvh_import.cpp)
add_library(inbetween::bvh ALIAS inbetween_bvh)
target_include_directories(inbetween_bvh PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(inbetween_bvh PUBLIC inbetween::runtime)
inbetween_warnings(inbetween_bvh)
