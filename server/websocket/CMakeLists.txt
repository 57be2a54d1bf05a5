# inbetween::websocket — RFC 6455 framing and the HTTP/1.1 the server's viewer port needs, with no
# I/O (so that the fuzzer and the tests drive exactly what the server runs). OpenSSL's libcrypto
# gives the handshake its SHA-1.
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(inbetween_websocket src/frame.cpp src/http.cpp)
add_library(inbetween::websocket ALIAS inbetween_websocket)
target_include_directories(inbetween_websocket PUBLIC include)
target_link_libraries(inbetween_websocket PUBLIC inbetween::runtime PRIVATE OpenSSL::Crypto)
inbetween_warnings(inbetween_websocket)
