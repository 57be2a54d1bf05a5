// The one parser of "HOST:PORT" that every command and library uses (serve --listen, the
// clients' --server, the load generator), so they all accept the same spellings.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "inbetween/result.h"

namespace inbetween::protocol {

// HOST is a numeric IPv4 address ("127.0.0.1"), a host name ("localhost"), or a bracketed IPv6
// address ("[::1]"); host keeps it without brackets. The port is required.
struct HostPort {
  std::string host;
  std::uint16_t port = 0;
};

// Whether port 0 ("any free port", meaningful only when listening) is accepted.
enum class PortZero { kRefuse, kAllow };

// Parses text; the error says what was expected and what was given.
[[nodiscard]] Result<HostPort> parse_host_port(std::string_view text,
                                               PortZero port_zero = PortZero::kRefuse);

// "host:port", with brackets around an IPv6 host: the inverse of parse_host_port.
[[nodiscard]] std::string host_port_text(std::string_view host, std::uint16_t port);

}  // namespace inbetween::protocol
