# inbetween::characters — client-side playout of pose streams for networked characters: the
# interpolation (jitter) buffer, and an example driver on the C++ client.
add_library(inbetween_characters src/interpolation_buffer.cpp src/character_driver.cpp)
add_library(inbetween::characters ALIAS inbetween_characters)
target_include_directories(inbetween_characters PUBLIC include)
target_link_libraries(inbetween_characters PUBLIC inbetween::runtime inbetween::client)
inbetween_warnings(inbetween_characters)
