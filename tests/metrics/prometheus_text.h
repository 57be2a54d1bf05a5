// A reader of the Prometheus text exposition format 0.0.4, written for the tests from the
// format's description (prometheus.io/docs/instrumenting/exposition_formats), independently of
// the server's writer: # HELP and # TYPE lines, and samples `name{label="value",…} number`.
#pragma once

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace inbetween::testing {

struct PromSample {
  std::string name;
  std::map<std::string, std::string> labels;
  double value = 0.0;
  std::size_t line = 0;  // 1-based
};

struct PromFamily {
  std::string help;
  std::string type;
  std::size_t help_line = 0;
  std::size_t type_line = 0;
};

struct PromText {
  std::map<std::string, PromFamily> families;
  std::vector<PromSample> samples;
  std::vector<std::string> errors;  // what did not parse, with its line number

  // The value of the one sample of that name and labels, if there is exactly one.
  std::optional<double> value(const std::string& name,
                              const std::map<std::string, std::string>& labels = {}) const {
    std::optional<double> found;
    for (const PromSample& s : samples) {
      if (s.name != name || s.labels != labels) continue;
      if (found) return std::nullopt;
      found = s.value;
    }
    return found;
  }
};

// The family a sample belongs to: a histogram's _bucket, _sum and _count samples belong to the
// histogram's family.
inline std::string family_of(const PromText& text, const std::string& sample_name) {
  for (const char* suffix : {"_bucket", "_sum", "_count"}) {
    const std::string s(suffix);
    if (sample_name.size() > s.size() && sample_name.ends_with(s)) {
      const std::string base = sample_name.substr(0, sample_name.size() - s.size());
      if (auto it = text.families.find(base);
          it != text.families.end() && it->second.type == "histogram") {
        return base;
      }
    }
  }
  return sample_name;
}

inline std::optional<double> parse_prom_number(const std::string& text) {
  if (text == "+Inf") return HUGE_VAL;
  if (text == "-Inf") return -HUGE_VAL;
  if (text == "NaN") return NAN;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size()) return std::nullopt;
  return v;
}

inline PromText parse_prom_text(const std::string& body) {
  PromText out;
  std::istringstream in(body);
  std::string line;
  std::size_t n = 0;
  auto fail = [&](const std::string& what) {
    out.errors.push_back("line " + std::to_string(n) + ": " + what + ": '" + line + "'");
  };
  auto is_name_char = [](char c, bool first) {
    return std::isalpha(static_cast<unsigned char>(c)) || c == '_' || c == ':' ||
           (!first && std::isdigit(static_cast<unsigned char>(c)));
  };
  while (std::getline(in, line)) {
    ++n;
    if (line.empty()) continue;
    if (line.starts_with("# HELP ") || line.starts_with("# TYPE ")) {
      const bool help = line[2] == 'H';
      const std::string rest = line.substr(7);
      const std::size_t space = rest.find(' ');
      if (space == std::string::npos) {
        fail("no text after the metric name");
        continue;
      }
      PromFamily& f = out.families[rest.substr(0, space)];
      if (help) {
        if (f.help_line != 0) fail("a second HELP");
        f.help = rest.substr(space + 1);
        f.help_line = n;
      } else {
        if (f.type_line != 0) fail("a second TYPE");
        f.type = rest.substr(space + 1);
        f.type_line = n;
      }
      continue;
    }
    if (line[0] == '#') continue;  // a comment
    PromSample s;
    s.line = n;
    std::size_t i = 0;
    while (i < line.size() && is_name_char(line[i], i == 0)) ++i;
    s.name = line.substr(0, i);
    if (s.name.empty()) {
      fail("no metric name");
      continue;
    }
    bool ok = true;
    if (i < line.size() && line[i] == '{') {
      ++i;
      while (ok && i < line.size() && line[i] != '}') {
        const std::size_t eq = line.find("=\"", i);
        if (eq == std::string::npos) {
          ok = false;
          break;
        }
        const std::string label = line.substr(i, eq - i);
        std::string value;
        std::size_t j = eq + 2;
        for (; j < line.size() && line[j] != '"'; ++j) {
          if (line[j] == '\\' && j + 1 < line.size()) {
            ++j;
            value += line[j] == 'n' ? '\n' : line[j];
          } else {
            value += line[j];
          }
        }
        if (j == line.size()) {
          ok = false;
          break;
        }
        s.labels[label] = value;
        i = j + 1;
        if (i < line.size() && line[i] == ',') ++i;
      }
      if (!ok || i == line.size()) {
        fail("bad labels");
        continue;
      }
      ++i;  // '}'
    }
    if (i >= line.size() || line[i] != ' ') {
      fail("no space before the value");
      continue;
    }
    std::string value = line.substr(i + 1);
    if (const std::size_t space = value.find(' '); space != std::string::npos) {
      value.resize(space);  // a timestamp follows
    }
    const std::optional<double> v = parse_prom_number(value);
    if (!v) {
      fail("value is not a number");
      continue;
    }
    s.value = *v;
    out.samples.push_back(std::move(s));
  }
  return out;
}

}  // namespace inbetween::testing
