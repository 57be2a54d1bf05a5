# inbetween::blend — compositions of layers (override and additive, joint masks, fades and
# crossfades), the double-precision reference blend and the SIMD BlendJob. blend_kernels.cpp is
# compiled once per SIMD target by Highway and follows the batch evaluator's active target.
find_package(hwy REQUIRED)

add_library(inbetween_blend
  composition.cpp
  reference_blend.cpp
  blend_job.cpp
  blend_kernels.cpp
)
add_library(inbetween::blend ALIAS inbetween_blend)
target_include_directories(inbetween_blend
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(inbetween_blend PUBLIC inbetween::runtime inbetween::batch PRIVATE hwy::hwy)
inbetween_warnings(inbetween_blend)

# Compositions written as JSON (`sample --composition`, `client watch --composition`): a target of
# its own so that the blend core keeps to the standard library, GLM and Highway.
add_library(inbetween_blend_json composition_json.cpp)
add_library(inbetween::blend_json ALIAS inbetween_blend_json)
target_link_libraries(inbetween_blend_json PUBLIC inbetween::blend
                                           PRIVATE nlohmann_json::nlohmann_json)
inbetween_warnings(inbetween_blend_json)
