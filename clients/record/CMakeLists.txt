# inbetween::record — recordings of pose streams (`inbetween client record|replay`).
add_library(inbetween_record src/recording.cpp)
add_library(inbetween::record ALIAS inbetween_record)
target_include_directories(inbetween_record PUBLIC include)
target_link_libraries(inbetween_record PUBLIC inbetween::runtime inbetween::schema)
inbetween_warnings(inbetween_record)
