#include "inbetween/websocket/http.h"

#include <openssl/evp.h>

#include <algorithm>
#include <array>
#include <cctype>

#include "inbetween/log_escape.h"

namespace inbetween::websocket {

namespace {

std::string lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = char(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string_view trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  return text;
}

// A header field name is an RFC 9110 token.
bool is_token(std::string_view text) {
  if (text.empty()) return false;
  return std::all_of(text.begin(), text.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) ||
           std::string_view("!#$%&'*+-.^_`|~").find(c) != std::string_view::npos;
  });
}

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::optional<std::string_view> HttpRequest::header(std::string_view lower_name) const {
  for (const auto& [name, value] : headers) {
    if (name == lower_name) return std::string_view(value);
  }
  return std::nullopt;
}

bool HttpRequest::header_has_token(std::string_view lower_name, std::string_view token) const {
  const std::string wanted = lower(token);
  for (const auto& [name, value] : headers) {
    if (name != lower_name) continue;
    std::string_view rest = value;
    while (!rest.empty()) {
      const std::size_t comma = rest.find(',');
      if (lower(trim(rest.substr(0, comma))) == wanted) return true;
      if (comma == std::string_view::npos) break;
      rest.remove_prefix(comma + 1);
    }
  }
  return false;
}

Result<std::string> HttpRequest::path() const {
  const std::string_view raw = std::string_view(target).substr(0, target.find('?'));
  std::string out;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    if (raw[i] != '%') {
      out += raw[i];
      continue;
    }
    const int high = i + 2 < raw.size() ? hex_value(raw[i + 1]) : -1;
    const int low = i + 2 < raw.size() ? hex_value(raw[i + 2]) : -1;
    if (high < 0 || low < 0) return make_error("malformed percent escape in the path");
    const char c = char(high * 16 + low);
    if (c == '\0' || c == '/' || c == '\\') {
      return make_error("the path encodes a NUL or a slash");
    }
    out += c;
    i += 2;
  }
  return out;
}

bool HttpRequest::keep_alive() const {
  if (header_has_token("connection", "close")) return false;
  return version == "HTTP/1.1" || header_has_token("connection", "keep-alive");
}

Result<HttpRequest> parse_request(std::string_view head) {
  if (head.size() > kMaxRequestHeadBytes) {
    return make_error("request head of ", head.size(), " bytes exceeds ", kMaxRequestHeadBytes);
  }
  HttpRequest request;
  std::size_t line_end = head.find("\r\n");
  if (line_end == std::string_view::npos) return make_error("request line not terminated");
  const std::string_view line = head.substr(0, line_end);
  const std::size_t sp1 = line.find(' ');
  const std::size_t sp2 = sp1 == std::string_view::npos ? sp1 : line.find(' ', sp1 + 1);
  if (sp2 == std::string_view::npos || line.find(' ', sp2 + 1) != std::string_view::npos) {
    return make_error("malformed request line '", escape_for_log(line, 80), "'");
  }
  request.method = std::string(line.substr(0, sp1));
  request.target = std::string(line.substr(sp1 + 1, sp2 - sp1 - 1));
  request.version = std::string(line.substr(sp2 + 1));
  if (!is_token(request.method)) return make_error("malformed method");
  if (request.target.empty() || request.target.front() != '/') {
    return make_error("the target must be a path beginning with '/'");
  }
  for (char c : request.target) {
    if (static_cast<unsigned char>(c) <= 0x20 || c == 0x7f) return make_error("control byte in the target");
  }
  if (request.version != "HTTP/1.1" && request.version != "HTTP/1.0") {
    return make_error("unsupported HTTP version '", escape_for_log(request.version, 20), "'");
  }
  std::size_t at = line_end + 2;
  while (at < head.size()) {
    line_end = head.find("\r\n", at);
    if (line_end == std::string_view::npos) return make_error("header line not terminated");
    const std::string_view field = head.substr(at, line_end - at);
    at = line_end + 2;
    if (field.empty()) return request;  // the blank line: the end of the head
    if (request.headers.size() == kMaxRequestHeaders) {
      return make_error("more than ", kMaxRequestHeaders, " header fields");
    }
    const std::size_t colon = field.find(':');
    if (colon == std::string_view::npos || !is_token(field.substr(0, colon))) {
      return make_error("malformed header field '", escape_for_log(field, 80), "'");
    }
    request.headers.emplace_back(lower(field.substr(0, colon)),
                                 std::string(trim(field.substr(colon + 1))));
  }
  return make_error("request head has no terminating blank line");
}

std::optional<HandshakeError> check_websocket_request(const HttpRequest& request) {
  if (request.method != "GET") return HandshakeError{405, "a WebSocket opens with GET"};
  if (request.version != "HTTP/1.1") {
    return HandshakeError{400, "a WebSocket opens with an HTTP/1.1 request"};
  }
  if (!request.header_has_token("upgrade", "websocket")) {
    return HandshakeError{426, "this path is a WebSocket: send Upgrade: websocket"};
  }
  if (!request.header_has_token("connection", "upgrade")) {
    return HandshakeError{400, "a WebSocket request needs Connection: Upgrade"};
  }
  if (request.header("sec-websocket-version") != std::optional<std::string_view>("13")) {
    return HandshakeError{426, "only WebSocket version 13 is supported"};
  }
  const auto key = request.header("sec-websocket-key");
  // The key is 16 random bytes in base64: 24 characters ending in "==".
  if (!key || key->size() != 24 || key->substr(22) != "==" ||
      !std::all_of(key->begin(), key->begin() + 22, [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '+' || c == '/';
      })) {
    return HandshakeError{400, "Sec-WebSocket-Key must be 16 bytes in base64"};
  }
  return std::nullopt;
}

std::string accept_key(std::string_view client_key) {
  static constexpr std::string_view kGuid = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11";
  const std::string input = std::string(client_key) + std::string(kGuid);
  std::array<unsigned char, EVP_MAX_MD_SIZE> digest{};
  unsigned int digest_size = 0;
  EVP_Digest(input.data(), input.size(), digest.data(), &digest_size, EVP_sha1(), nullptr);
  std::array<unsigned char, 4 * ((EVP_MAX_MD_SIZE + 2) / 3) + 1> encoded{};
  const int encoded_size = EVP_EncodeBlock(encoded.data(), digest.data(), int(digest_size));
  return std::string(reinterpret_cast<const char*>(encoded.data()), std::size_t(encoded_size));
}

std::string switching_protocols_response(std::string_view client_key) {
  return "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
         "Sec-WebSocket-Accept: " +
         accept_key(client_key) + "\r\n\r\n";
}

std::string response_head(int status, std::string_view content_type, std::size_t body_size,
                          bool keep_alive, const std::vector<std::string>& extra_headers) {
  std::string head = "HTTP/1.1 " + std::to_string(status) + " " + std::string(reason_phrase(status)) +
                     "\r\nContent-Type: " + std::string(content_type) +
                     "\r\nContent-Length: " + std::to_string(body_size) +
                     "\r\nCache-Control: no-cache\r\nX-Content-Type-Options: nosniff\r\n";
  head += keep_alive ? "Connection: keep-alive\r\n" : "Connection: close\r\n";
  for (const std::string& header : extra_headers) head += header + "\r\n";
  return head + "\r\n";
}

std::string_view reason_phrase(int status) {
  switch (status) {
    case 101: return "Switching Protocols";
    case 200: return "OK";
    case 400: return "Bad Request";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 408: return "Request Timeout";
    case 426: return "Upgrade Required";
    case 431: return "Request Header Fields Too Large";
    case 500: return "Internal Server Error";
    case 503: return "Service Unavailable";
    default: return "Unknown";
  }
}

}  // namespace inbetween::websocket
