// Escaping for strings that come from outside (names in library files, names a client sends)
// before they reach a log line: a newline could forge a "[critical]" line of its own, an escape
// sequence could clear or rewrite the terminal. Printable UTF-8 passes unchanged, so ordinary
// names ("b_Neck_04", "Läufer") read as they are.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace inbetween {

namespace detail {
// The length of the well-formed UTF-8 sequence at text[i] that encodes a printable code point
// (no C1 control), or 0.
inline std::size_t printable_utf8_length(std::string_view text, std::size_t i) {
  const auto byte = [&](std::size_t k) { return std::uint8_t(text[i + k]); };
  const std::uint8_t lead = byte(0);
  std::size_t length = 0;
  std::uint32_t code = 0;
  if (lead >= 0xC2 && lead <= 0xDF) {
    length = 2, code = lead & 0x1Fu;
  } else if (lead >= 0xE0 && lead <= 0xEF) {
    length = 3, code = lead & 0x0Fu;
  } else if (lead >= 0xF0 && lead <= 0xF4) {
    length = 4, code = lead & 0x07u;
  } else {
    return 0;
  }
  if (i + length > text.size()) return 0;
  for (std::size_t k = 1; k < length; ++k) {
    if ((byte(k) & 0xC0u) != 0x80u) return 0;
    code = (code << 6) | (byte(k) & 0x3Fu);
  }
  const bool overlong = (length == 3 && code < 0x800) || (length == 4 && code < 0x10000);
  const bool surrogate = code >= 0xD800 && code <= 0xDFFF;
  const bool c1_control = code >= 0x80 && code <= 0x9F;
  if (overlong || surrogate || c1_control || code > 0x10FFFF) return 0;
  return length;
}
}  // namespace detail

// text with every byte that is not printable ASCII or printable UTF-8 written as \xNN, and the
// backslash itself as \\, so the escaped form is unambiguous. At most max_bytes of the input are
// shown; a longer text ends in "…(N bytes)".
inline std::string escape_for_log(std::string_view text, std::size_t max_bytes = 256) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  const std::size_t shown = text.size() < max_bytes ? text.size() : max_bytes;
  out.reserve(shown + 8);
  for (std::size_t i = 0; i < shown;) {
    const auto c = std::uint8_t(text[i]);
    if (c == '\\') {
      out += "\\\\";
      ++i;
    } else if (c >= 0x20 && c < 0x7F) {
      out += char(c);
      ++i;
    } else if (const std::size_t n = detail::printable_utf8_length(text, i); n > 0) {
      out.append(text.substr(i, n));
      i += n;
    } else {
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 0xF];
      ++i;
    }
  }
  if (shown < text.size()) out += "…(" + std::to_string(text.size()) + " bytes)";
  return out;
}

}  // namespace inbetween
