// Option checks with messages a person can read. CLI11's own (CLI::Range, CLI::PositiveNumber)
// print their bounds with %f, so "--count 0" answered "Value 0 not in range 0.000000 to 1797693…"
// with 300 digits; these say "must be at least 1 (got 0)".
#pragma once

#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

#include <CLI/CLI.hpp>

namespace inbetween::tools {

namespace detail {
inline std::string number_text(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.10g", value);
  return text;
}

// Accepts a number in [low, high] (either bound may be infinite); what is written in the error.
inline CLI::Validator bounded(double low, double high, bool low_open, std::string description) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size() || std::isnan(value)) {
          return "expected a number, got '" + text + "'";
        }
        const bool too_low = low_open ? !(value > low) : value < low;
        if (too_low || value > high) return description + " (got " + text + ")";
        return {};
      },
      description);
}
}  // namespace detail

// A number from low to high, both included.
inline CLI::Validator in_range(double low, double high) {
  return detail::bounded(low, high, false,
                         "must be from " + detail::number_text(low) + " to " +
                             detail::number_text(high));
}

// A number greater than zero.
inline CLI::Validator positive() {
  return detail::bounded(0.0, std::numeric_limits<double>::infinity(), true,
                         "must be greater than 0");
}

// Zero or more.
inline CLI::Validator non_negative() {
  return detail::bounded(0.0, std::numeric_limits<double>::infinity(), false,
                         "must be 0 or more");
}

}  // namespace inbetween::tools
