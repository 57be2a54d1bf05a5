// format_reference: the C++ tools' number formats, as the reference the JavaScript formatters
// (clients/web/src/format.ts) are tested against. Reads lines from stdin, each "f HEX" (the bits
// of a float32) or "d HEX" (the bits of a double), and prints per line what the C++ client
// prints for that value: for a float, float_text(f) (the list's duration), a tab, and the JSON
// of tidy(f) (a joint value in `watch --json`); for a double, its JSON (clip_time).
#include <bit>
#include <cstdint>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "frame_json.h"

int main() {
  std::string line;
  while (std::getline(std::cin, line)) {
    std::istringstream in(line);
    char kind = 0;
    std::uint64_t bits = 0;
    in >> kind >> std::hex >> bits;
    if (kind == 'f') {
      const float f = std::bit_cast<float>(static_cast<std::uint32_t>(bits));
      std::cout << inbetween::tools::float_text(f) << '\t'
                << nlohmann::json(inbetween::tools::tidy(f)).dump() << '\n';
    } else if (kind == 'd') {
      std::cout << nlohmann::json(std::bit_cast<double>(bits)).dump() << '\n';
    } else {
      std::cerr << "format_reference: expected 'f HEX' or 'd HEX', got '" << line << "'\n";
      return 1;
    }
  }
  return 0;
}
