// The little HTTP/1.1 the pose server speaks on its HTTP port: parsing one request head, the
// WebSocket opening handshake (RFC 6455 §4.2), and response heads. No I/O here either.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "inbetween/result.h"

namespace inbetween::websocket {

// A request head is refused beyond these.
inline constexpr std::size_t kMaxRequestHeadBytes = 16 * 1024;
inline constexpr std::size_t kMaxRequestHeaders = 100;

struct HttpRequest {
  std::string method;
  std::string target;   // as sent: "/library/Fox?x=1"
  std::string version;  // "HTTP/1.1"
  std::vector<std::pair<std::string, std::string>> headers;  // names lower-cased

  // The first header of that (lower-case) name, or nullopt.
  std::optional<std::string_view> header(std::string_view lower_name) const;
  // Whether a comma-separated header holds token (case-insensitive), as Connection: keep-alive,
  // Upgrade does.
  bool header_has_token(std::string_view lower_name, std::string_view token) const;
  // The target without its query, percent-decoded; an error for a malformed escape, an encoded
  // NUL or an encoded slash (which would let one path name two files).
  Result<std::string> path() const;
  // Whether the client wants the connection kept open after the response.
  bool keep_alive() const;
};

// Parses a request head: everything before and including the blank line that ends it.
Result<HttpRequest> parse_request(std::string_view head);

// What the opening handshake needs of a request to /ws: an error names what is missing or wrong,
// and the status to answer with (400, or 426 for an unsupported version).
struct HandshakeError {
  int status;
  std::string message;
};
std::optional<HandshakeError> check_websocket_request(const HttpRequest& request);

// Sec-WebSocket-Accept for a Sec-WebSocket-Key: base64(SHA-1(key + the RFC's GUID)).
std::string accept_key(std::string_view client_key);

// The 101 response completing the handshake.
std::string switching_protocols_response(std::string_view client_key);

// A complete response head for status with these headers (each "Name: value"), and
// Content-Length body_size.
std::string response_head(int status, std::string_view content_type, std::size_t body_size,
                          bool keep_alive, const std::vector<std::string>& extra_headers = {});

// "OK", "Not Found", … for the statuses the server sends.
std::string_view reason_phrase(int status);

}  // namespace inbetween::websocket
