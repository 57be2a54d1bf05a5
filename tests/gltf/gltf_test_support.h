// Test support for the glTF importer: building small glTF files by hand (nlohmann-json plus a
// base64 data URI or a GLB BIN chunk) and a minimal independent reader of glTF files, used to
// compute expected values from the files themselves without going through the importer or
// tinygltf.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "inbetween/result.h"
#include "support/temp_dir.h"

namespace inbetween::testing {

using Json = nlohmann::json;
using Bytes = std::vector<std::uint8_t>;

inline constexpr int kByte = 5120;
inline constexpr int kUnsignedByte = 5121;
inline constexpr int kShort = 5122;
inline constexpr int kUnsignedShort = 5123;
inline constexpr int kUnsignedInt = 5125;
inline constexpr int kFloat = 5126;

inline std::string base64_encode(std::span<const std::uint8_t> bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::uint32_t b0 = bytes[i];
    const std::uint32_t b1 = i + 1 < bytes.size() ? bytes[i + 1] : 0;
    const std::uint32_t b2 = i + 2 < bytes.size() ? bytes[i + 2] : 0;
    const std::uint32_t triple = (b0 << 16) | (b1 << 8) | b2;
    out += kAlphabet[(triple >> 18) & 63];
    out += kAlphabet[(triple >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(triple >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? kAlphabet[triple & 63] : '=';
  }
  return out;
}

inline Bytes base64_decode(std::string_view text) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  Bytes out;
  std::uint32_t bits = 0;
  int count = 0;
  for (char c : text) {
    const int v = value(c);
    if (v < 0) break;  // '=' padding ends the data
    bits = (bits << 6) | std::uint32_t(v);
    count += 6;
    if (count >= 8) {
      count -= 8;
      out.push_back(static_cast<std::uint8_t>((bits >> count) & 0xFF));
    }
  }
  return out;
}

template <class T>
Bytes bytes_of(const std::vector<T>& values) {
  Bytes out(values.size() * sizeof(T));
  if (!out.empty()) std::memcpy(out.data(), values.data(), out.size());
  return out;
}

inline Bytes bytes_of(std::string_view text) { return Bytes(text.begin(), text.end()); }

inline void append_u32(Bytes& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

// A GLB container: header, JSON chunk (space-padded), and a BIN chunk (zero-padded) if bin is
// not empty.
inline Bytes make_glb(const Json& document, const Bytes& bin) {
  std::string text = document.dump();
  while (text.size() % 4 != 0) text += ' ';
  Bytes padded_bin = bin;
  while (padded_bin.size() % 4 != 0) padded_bin.push_back(0);
  const std::size_t total = 12 + 8 + text.size() + (bin.empty() ? 0 : 8 + padded_bin.size());
  Bytes out;
  append_u32(out, 0x46546C67);
  append_u32(out, 2);
  append_u32(out, std::uint32_t(total));
  append_u32(out, std::uint32_t(text.size()));
  append_u32(out, 0x4E4F534A);
  out.insert(out.end(), text.begin(), text.end());
  if (!bin.empty()) {
    append_u32(out, std::uint32_t(padded_bin.size()));
    append_u32(out, 0x004E4942);
    out.insert(out.end(), padded_bin.begin(), padded_bin.end());
  }
  return out;
}

// Builds a glTF document whose binary data all lives in one buffer.
class GltfBuilder {
 public:
  GltfBuilder() {
    document["asset"] = {{"version", "2.0"}};
    document["bufferViews"] = Json::array();
    document["accessors"] = Json::array();
  }

  // Appends bytes (4-byte aligned) as a new bufferView; returns its index.
  int add_view(const Bytes& bytes, std::size_t stride = 0) {
    while (bin.size() % 4 != 0) bin.push_back(0);
    Json view = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes.size()}};
    if (stride != 0) view["byteStride"] = stride;
    bin.insert(bin.end(), bytes.begin(), bytes.end());
    document["bufferViews"].push_back(view);
    return int(document["bufferViews"].size()) - 1;
  }

  int add_accessor(Json accessor) {
    document["accessors"].push_back(std::move(accessor));
    return int(document["accessors"].size()) - 1;
  }

  // A tightly packed float accessor of the given type ("SCALAR", "VEC3", …).
  int add_floats(const std::vector<float>& values, const std::string& type) {
    const int view = add_view(bytes_of(values));
    return add_accessor({{"bufferView", view},
                         {"componentType", kFloat},
                         {"count", values.size() / components(type)},
                         {"type", type}});
  }

  template <class T>
  int add_integers(const std::vector<T>& values, int component_type, const std::string& type,
                   bool normalized) {
    const int view = add_view(bytes_of(values));
    return add_accessor({{"bufferView", view},
                         {"componentType", component_type},
                         {"normalized", normalized},
                         {"count", values.size() / components(type)},
                         {"type", type}});
  }

  static std::size_t components(const std::string& type) {
    if (type == "VEC2") return 2;
    if (type == "VEC3") return 3;
    if (type == "VEC4") return 4;
    return 1;
  }

  // The document with its buffer as a base64 data URI.
  Json gltf() const {
    Json out = document;
    out["buffers"] =
        Json::array({{{"byteLength", bin.size()},
                      {"uri", "data:application/octet-stream;base64," + base64_encode(bin)}}});
    return out;
  }
  std::string gltf_text() const { return gltf().dump(); }

  // The document as a GLB with its buffer in the BIN chunk.
  Bytes glb() const {
    Json out = document;
    out["buffers"] = Json::array({{{"byteLength", bin.size()}}});
    return make_glb(out, bin);
  }

  Json document;
  Bytes bin;
};

// A minimal reader of glTF files, independent of the importer: the JSON and each buffer's bytes
// (GLB BIN chunk, base64 data URI or external file), and float accessors.
struct TestDocument {
  Json json;
  std::vector<Bytes> buffers;
};

inline Bytes read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path.string());
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline std::uint32_t u32_at(const Bytes& bytes, std::size_t offset) {
  std::uint32_t v;
  std::memcpy(&v, bytes.data() + offset, 4);
  return v;
}

inline TestDocument read_test_document(const std::filesystem::path& path) {
  const Bytes bytes = read_bytes(path);
  TestDocument doc;
  Bytes bin;
  if (path.extension() == ".glb") {
    const std::uint32_t json_length = u32_at(bytes, 12);
    doc.json = Json::parse(bytes.begin() + 20, bytes.begin() + 20 + json_length);
    const std::size_t bin_at = 20 + json_length;
    if (bin_at + 8 <= bytes.size()) {
      const std::uint32_t bin_length = u32_at(bytes, bin_at);
      bin.assign(bytes.begin() + std::ptrdiff_t(bin_at + 8),
                 bytes.begin() + std::ptrdiff_t(bin_at + 8 + bin_length));
    }
  } else {
    doc.json = Json::parse(bytes.begin(), bytes.end());
  }
  for (const Json& buffer : doc.json["buffers"]) {
    const std::string uri = buffer.value("uri", "");
    if (uri.empty()) {
      doc.buffers.push_back(bin);
    } else if (uri.rfind("data:", 0) == 0) {
      doc.buffers.push_back(base64_decode(uri.substr(uri.find(',') + 1)));
    } else {
      doc.buffers.push_back(read_bytes(path.parent_path() / uri));
    }
  }
  return doc;
}

// The floats of a FLOAT accessor with a bufferView (no sparse), element after element.
inline std::vector<float> read_float_accessor(const TestDocument& doc, std::size_t index) {
  const Json& accessor = doc.json["accessors"][index];
  if (accessor["componentType"] != kFloat || accessor.contains("sparse")) {
    throw std::runtime_error("the test reader handles plain FLOAT accessors only");
  }
  const std::size_t components = GltfBuilder::components(accessor["type"].get<std::string>());
  const Json& view = doc.json["bufferViews"][accessor["bufferView"].get<std::size_t>()];
  const Bytes& buffer = doc.buffers[view["buffer"].get<std::size_t>()];
  const std::size_t stride = view.value("byteStride", components * 4);
  const std::size_t base =
      view.value("byteOffset", std::size_t{0}) + accessor.value("byteOffset", std::size_t{0});
  const std::size_t count = accessor["count"];
  std::vector<float> out(count * components);
  for (std::size_t k = 0; k < count; ++k) {
    std::memcpy(out.data() + k * components, buffer.data() + base + k * stride, components * 4);
  }
  return out;
}

// Expects an error whose message contains every one of the given pieces.
template <class T>
void expect_error(const Result<T>& result, std::initializer_list<std::string_view> pieces) {
  ASSERT_FALSE(result.ok()) << "expected an error containing '" << *pieces.begin() << "'";
  const std::string& message = result.error().message;
  for (std::string_view piece : pieces) {
    EXPECT_NE(message.find(piece), std::string::npos)
        << "message: " << message << "\nmissing: " << piece;
  }
}

}  // namespace inbetween::testing
