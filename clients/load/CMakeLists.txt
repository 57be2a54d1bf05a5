# inbetween::load — the load generator behind `inbetween load`.
add_library(inbetween_load src/load_generator.cpp)
add_library(inbetween::load ALIAS inbetween_load)
target_include_directories(inbetween_load PUBLIC include)
target_link_libraries(inbetween_load PUBLIC inbetween::runtime PRIVATE inbetween::schema inbetween::websocket
                                     inbetween::asio nlohmann_json::nlohmann_json)
inbetween_warnings(inbetween_load)
