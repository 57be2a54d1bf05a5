#include "inbetween/protocol/host_port.h"

#include <charconv>

namespace inbetween::protocol {

Result<HostPort> parse_host_port(std::string_view text, PortZero port_zero) {
  const std::size_t colon = text.rfind(':');
  if (colon == std::string_view::npos || colon == 0 || colon + 1 == text.size()) {
    return make_error("expected HOST:PORT (for example 127.0.0.1:7450), got '", text, "'");
  }
  std::string_view host = text.substr(0, colon);
  if (host.front() == '[') {
    if (host.size() < 3 || host.back() != ']') {
      return make_error("expected HOST:PORT with an IPv6 host in brackets ([::1]:7450), got '",
                        text, "'");
    }
    host = host.substr(1, host.size() - 2);
  } else if (host.find(':') != std::string_view::npos) {
    return make_error("an IPv6 address needs brackets, as in [::1]:7450; got '", text, "'");
  }
  const std::string_view port_text = text.substr(colon + 1);
  const unsigned lowest = port_zero == PortZero::kAllow ? 0 : 1;
  unsigned port = 0;
  const auto [end, ec] =
      std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (ec != std::errc() || end != port_text.data() + port_text.size() || port < lowest ||
      port > 65535) {
    return make_error("port must be a number from ", lowest, " to 65535, got '", port_text,
                      "' in '", text, "'");
  }
  return HostPort{std::string(host), std::uint16_t(port)};
}

std::string host_port_text(std::string_view host, std::uint16_t port) {
  const bool v6 = host.find(':') != std::string_view::npos;
  std::string text;
  if (v6) text += '[';
  text += host;
  if (v6) text += ']';
  text += ':';
  text += std::to_string(port);
  return text;
}

}  // namespace inbetween::protocol
