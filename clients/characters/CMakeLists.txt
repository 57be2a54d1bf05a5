# inbetween::characters — client-side playout of pose streams for networked characters.
add_library(inbetween_characters src/interpolation_buffer.cpp)
add_library(inbetween::characters ALIAS inbetween_characters)
target_include_directories(inbetween_characters PUBLIC include)
target_link_libraries(inbetween_characters PUBLIC inbetween::runtime)
inbetween_warnings(inbetween_characters)
