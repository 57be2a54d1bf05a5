#include "inbetween/gltf_import.h"

// How the work is split between tinygltf and this file, and why.
//
// tinygltf 2.7.0 (Debian 12) loads the binary data well: data URIs, external .bin files (with an
// exact size check) and the GLB BIN chunk. It is lenient or unsafe elsewhere, so it only ever sees
// a document that has already been checked here:
// - It narrows every index to int (a node index of 2^32 becomes node 0) and silently drops or
//   defaults what it cannot parse (a non-numeric "translation" becomes the default, an animation
//   channel without "node" — every KHR_animation_pointer channel — disappears and shifts the
//   channel indices). So the JSON is parsed with nlohmann-json first, and every field this importer
//   uses is checked for type and range there; nodes, meshes and animations are read from that JSON.
// - Its GLB reader trusts the BIN chunk length without counting the chunk's 8-byte header, throws
//   std::out_of_range for a zero-length GLB buffer (tinygltf PR #548), and reads images from
//   bufferViews without a bounds check (PR #512). So the GLB container is parsed and checked here
//   and handed to tinygltf rebuilt, buffer lengths are checked first, and images, textures and
//   animations are removed from the JSON it parses (the importer needs none of them from it).
// - Its JSON-to-Value conversion of "extras" recurses once per nesting level, so nesting depth is
//   limited while parsing.
// What is taken from tinygltf's Model afterwards: buffers (their bytes), bufferViews and accessors.

#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <limits>
#include <nlohmann/json.hpp>
#include <span>
#include <string_view>
#include <utility>
#include <vector>

#include "events_json.h"

namespace inbetween::gltf {

namespace {

static_assert(std::endian::native == std::endian::little,
              "glTF binary data is little-endian and is read by memcpy");

namespace fs = std::filesystem;
using Json = nlohmann::json;

#define INBETWEEN_RETURN_IF_ERROR(expr)                   \
  do {                                                    \
    if (::inbetween::Status status_ = (expr); !status_) { \
      return status_.error();                             \
    }                                                     \
  } while (0)

constexpr std::uint32_t kGlbMagic = 0x46546C67;   // "glTF"
constexpr std::uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
constexpr std::uint32_t kChunkBin = 0x004E4942;   // "BIN\0"
constexpr std::size_t kGlbHeaderBytes = 12;
constexpr std::size_t kChunkHeaderBytes = 8;
// Deeper JSON would overflow tinygltf's recursive conversion of "extras"; real files use a few
// levels.
constexpr int kMaxJsonDepth = 128;
// An accessor without a bufferView is all zeros; its count is not bounded by any file bytes, so it
// is bounded here.
constexpr std::uint64_t kMaxZeroFilledElements = std::uint64_t{1} << 24;
constexpr std::uint64_t kMaxIndex = std::uint64_t(std::numeric_limits<int>::max());
// Matrix decomposition: how far from orthogonal the normalised axes may be (float matrices written
// by exporters are orthogonal to about 1e-7) and how far the bottom row may be from (0, 0, 0, 1).
constexpr double kOrthogonalityTolerance = 1e-4;
constexpr double kAffineTolerance = 1e-6;

// Shortest decimal text that reads back as the same double, for messages.
std::string number_text(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

std::string quote(std::string_view text) {
  constexpr std::size_t kMaxShown = 80;
  // Appended piece by piece: `"'" + std::string(…)` inserts at the front, where GCC 12 at -O3
  // reports a -Wrestrict overlap that cannot happen (GCC PR 105651).
  std::string quoted = "'";
  quoted.append(text.substr(0, kMaxShown));
  quoted.append(text.size() <= kMaxShown ? "'" : "…'");
  return quoted;
}

// tinygltf's messages end in newlines and may quote a whole data URI; keep them readable.
std::string clean_message(std::string_view text) {
  constexpr std::size_t kMaxLine = 200;
  std::string out;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.remove_suffix(1);
    if (!line.empty()) {
      if (!out.empty()) out += "; ";
      if (line.size() > kMaxLine) {
        out += line.substr(0, kMaxLine);
        out += "…";
      } else {
        out += line;
      }
    }
    start = end + 1;
  }
  return out;
}

std::uint32_t read_u32(std::span<const std::uint8_t> bytes, std::size_t offset) {
  std::uint32_t value;
  std::memcpy(&value, bytes.data() + offset, 4);
  return value;
}

void append_u32(std::vector<std::uint8_t>& out, std::uint32_t value) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
  out.insert(out.end(), p, p + 4);
}

const char* accessor_type_name(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return "SCALAR";
    case TINYGLTF_TYPE_VEC2:
      return "VEC2";
    case TINYGLTF_TYPE_VEC3:
      return "VEC3";
    case TINYGLTF_TYPE_VEC4:
      return "VEC4";
    case TINYGLTF_TYPE_MAT2:
      return "MAT2";
    case TINYGLTF_TYPE_MAT3:
      return "MAT3";
    case TINYGLTF_TYPE_MAT4:
      return "MAT4";
  }
  return "?";
}

const char* component_type_name(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
      return "BYTE";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return "UNSIGNED_BYTE";
    case TINYGLTF_COMPONENT_TYPE_SHORT:
      return "SHORT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return "UNSIGNED_SHORT";
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
      return "UNSIGNED_INT";
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return "FLOAT";
  }
  return "?";
}

std::size_t component_bytes(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
  }
  return 0;
}

// One component as a float. Integer components are normalised with the glTF 2.0 formulas
// (section 3.11): signed c ↦ max(c / (2^(n−1) − 1), −1), unsigned c ↦ c / (2^n − 1).
float decode_component(const std::uint8_t* p, int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float f;
      std::memcpy(&f, p, 4);
      return f;
    }
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      std::int8_t c;
      std::memcpy(&c, p, 1);
      return static_cast<float>(std::max(c / 127.0, -1.0));
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return static_cast<float>(p[0] / 255.0);
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      std::int16_t c;
      std::memcpy(&c, p, 2);
      return static_cast<float>(std::max(c / 32767.0, -1.0));
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      std::uint16_t c;
      std::memcpy(&c, p, 2);
      return static_cast<float>(c / 65535.0);
    }
  }
  return 0.0f;
}

std::uint32_t decode_index(const std::uint8_t* p, int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return p[0];
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      std::uint16_t c;
      std::memcpy(&c, p, 2);
      return c;
    }
    default: {
      std::uint32_t c;
      std::memcpy(&c, p, 4);
      return c;
    }
  }
}

// Percent-decoding of a relative URI reference, as tinygltf does before opening the file.
std::string percent_decode(std::string_view uri) {
  auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  std::string out;
  for (std::size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] == '%' && i + 2 < uri.size() && hex(uri[i + 1]) >= 0 && hex(uri[i + 2]) >= 0) {
      out += static_cast<char>(hex(uri[i + 1]) * 16 + hex(uri[i + 2]));
      i += 2;
    } else {
      out += uri[i];
    }
  }
  return out;
}

// A node as the JSON gives it, after checking.
struct NodeDesc {
  std::string name;
  std::int32_t parent = kNoParent;
  std::int32_t mesh = -1;
  Transform rest;
  bool has_children = false;
  // extras.inbetween_joint is false: a node that draws the skeleton (the exporter's skinned-mesh
  // node), not a bone of it.
  bool marked_not_a_joint = false;
};

// The extra our exporter puts on its skinned-mesh node (gltf_export.cpp).
constexpr const char* kNotAJointExtra = "inbetween_joint";

struct SamplerDesc {
  int input = -1;
  int output = -1;
  Interpolation interpolation = Interpolation::kLinear;
  bool cubic = false;
};

struct ChannelDesc {
  std::size_t index = 0;  // in the file's channel list
  int sampler = -1;
  int node = -1;
  TargetPath path = TargetPath::kTranslation;
};

struct AnimationDesc {
  std::string label;  // "animation 2 'Run'" for messages
  std::string clip_name;
  std::vector<ClipEvent> events;  // extras.events, as written
  std::vector<SamplerDesc> samplers;
  std::vector<ChannelDesc> channels;
};

class Importer {
 public:
  Importer(std::string label, const ImportOptions& options)
      : label_(std::move(label)), options_(options) {}

  Result<Asset> run(std::span<const std::uint8_t> bytes, bool binary, const fs::path& base_dir,
                    std::string asset_name);

 private:
  template <class... Parts>
  Error fail(const Parts&... parts) const {
    return make_error(label_, ": ", parts...);
  }
  void warn(const std::string& text) { warnings_.push_back(label_ + ": " + text); }

  Status split_glb(std::span<const std::uint8_t> bytes);
  Status parse_json(std::string_view text);
  Status check_asset();
  Status check_buffers(const fs::path& base_dir);
  Status check_inside(const fs::path& base_dir, const fs::path& file, const std::string& uri,
                      const std::string& where) const;
  Status check_buffer_views();
  Status check_accessors();
  Status check_meshes();
  Status check_nodes();
  // The nodes that are joints: all of them but trailing ones marked not a joint (kNotAJointExtra)
  // that stand alone (no parent, no children) and that no animation targets. Only trailing ones,
  // so that every other node keeps its index as its joint index.
  std::size_t skeleton_node_count() const;
  Status check_animations();
  Status run_tinygltf(bool binary, const fs::path& base_dir);
  Status check_loaded_model();

  Result<Clip> build_clip(const AnimationDesc& animation);
  Result<Channel> build_channel(const AnimationDesc& animation, const ChannelDesc& channel);
  Result<std::vector<float>> read_accessor(int index, int expected_type, bool allow_normalized,
                                           const std::string& where);
  Status spend_floats(std::uint64_t floats, const std::string& here);

  // JSON field readers. where names the object ("accessor 3"); every error names the field.
  Result<const Json*> array_of_objects(const Json& parent, const char* key, const char* what,
                                       bool required, const std::string& where = "") const;
  Status read_uint(const Json& object, const char* key, bool required, std::uint64_t& out,
                   const std::string& where) const;
  Status read_index(const Json& object, const char* key, bool required, std::size_t count,
                    const char* what, int& out, const std::string& where) const;
  Status read_string(const Json& object, const char* key, bool required, std::string& out,
                     const std::string& where) const;
  Status read_numbers(const Json& object, const char* key, std::size_t count,
                      std::vector<double>& out, const std::string& where) const;
  Result<Transform> node_rest_pose(const Json& node, const std::string& where);

  std::string label_;
  ImportOptions options_;
  bool binary_ = false;
  std::vector<std::string> warnings_;
  // What the file has cost so far: bytes read (the file and its external buffers) and floats
  // decoded from accessors, against ImportOptions::max_floats_per_input_byte.
  std::uint64_t input_bytes_ = 0;
  std::uint64_t decoded_floats_ = 0;
  // Bytes of every joint name together, the part of each clip's description they all share.
  std::uint64_t joint_name_bytes_ = 0;

  // The JSON text (for GLB: the JSON chunk) and the GLB BIN chunk when there is one.
  std::string_view json_text_;
  std::span<const std::uint8_t> bin_chunk_;
  bool has_bin_chunk_ = false;

  Json root_;
  const Json* buffers_ = nullptr;
  const Json* buffer_views_ = nullptr;
  const Json* accessors_ = nullptr;
  std::vector<std::uint64_t> buffer_lengths_;
  std::vector<std::size_t> mesh_target_counts_;
  std::vector<NodeDesc> nodes_;
  std::vector<AnimationDesc> animations_;

  tinygltf::Model model_;
};

Result<const Json*> Importer::array_of_objects(const Json& parent, const char* key,
                                               const char* what, bool required,
                                               const std::string& where) const {
  static const Json kEmpty = Json::array();
  const std::string prefix = where.empty() ? where : where + ": ";
  const auto it = parent.find(key);
  if (it == parent.end()) {
    if (required) return fail(prefix, "'", key, "' is missing");
    return &kEmpty;
  }
  if (!it->is_array()) return fail(prefix, "'", key, "' is not an array");
  for (std::size_t i = 0; i < it->size(); ++i) {
    if (!(*it)[i].is_object()) return fail(prefix, what, " ", i, " is not a JSON object");
  }
  return &*it;
}

Status Importer::read_uint(const Json& object, const char* key, bool required, std::uint64_t& out,
                           const std::string& where) const {
  const auto it = object.find(key);
  if (it == object.end()) {
    if (required) return fail(where, ": '", key, "' is missing");
    return {};
  }
  // nlohmann-json stores non-negative integer literals as unsigned; negative ones and any literal
  // with a fraction or exponent are something else.
  if (!it->is_number_unsigned()) {
    return fail(where, ": '", key, "' must be a non-negative integer, not ", quote(it->dump()));
  }
  out = it->get<std::uint64_t>();
  return {};
}

Status Importer::read_index(const Json& object, const char* key, bool required, std::size_t count,
                            const char* what, int& out, const std::string& where) const {
  const auto it = object.find(key);
  if (it == object.end()) {
    out = -1;
    if (required) return fail(where, ": '", key, "' is missing");
    return {};
  }
  if (!it->is_number_unsigned()) {
    return fail(where, ": '", key, "' must be an index (a non-negative integer), not ",
                quote(it->dump()));
  }
  const std::uint64_t value = it->get<std::uint64_t>();
  if (value >= count || value > kMaxIndex) {
    return fail(where, ": ", key, " ", value, " is out of range (the file has ", count, " ", what,
                ")");
  }
  out = static_cast<int>(value);
  return {};
}

Status Importer::read_string(const Json& object, const char* key, bool required, std::string& out,
                             const std::string& where) const {
  const auto it = object.find(key);
  if (it == object.end()) {
    if (required) return fail(where, ": '", key, "' is missing");
    return {};
  }
  if (!it->is_string()) return fail(where, ": '", key, "' must be a string");
  out = it->get<std::string>();
  return {};
}

Status Importer::read_numbers(const Json& object, const char* key, std::size_t count,
                              std::vector<double>& out, const std::string& where) const {
  out.clear();
  const auto it = object.find(key);
  if (it == object.end()) return {};
  if (!it->is_array() || it->size() != count) {
    return fail(where, ": '", key, "' must be an array of ", count, " numbers");
  }
  for (std::size_t i = 0; i < count; ++i) {
    const Json& v = (*it)[i];
    if (!v.is_number()) return fail(where, ": '", key, "' element ", i, " is not a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) return fail(where, ": '", key, "' element ", i, " is not finite");
    out.push_back(d);
  }
  return {};
}

Status Importer::split_glb(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < kGlbHeaderBytes) {
    return fail("truncated GLB: ", bytes.size(), " bytes, less than the 12-byte header");
  }
  if (read_u32(bytes, 0) != kGlbMagic) {
    return fail("not a binary glTF file: it does not start with the GLB magic 'glTF'");
  }
  const std::uint32_t version = read_u32(bytes, 4);
  if (version != 2) return fail("GLB container version ", version, " is not supported (only 2)");
  const std::uint32_t length = read_u32(bytes, 8);
  if (length > bytes.size()) {
    return fail("truncated GLB: the header says ", length, " bytes but there are only ",
                bytes.size());
  }
  if (length < bytes.size()) {
    warn(std::to_string(bytes.size() - length) + " bytes after the end of the GLB ignored");
    bytes = bytes.first(length);
  }
  if (length < kGlbHeaderBytes + kChunkHeaderBytes) {
    return fail("truncated GLB: ", length, " bytes, no room for the JSON chunk header");
  }
  const std::uint32_t json_length = read_u32(bytes, 12);
  const std::uint32_t json_type = read_u32(bytes, 16);
  if (json_type != kChunkJson) return fail("the first GLB chunk is not the JSON chunk");
  std::size_t pos = kGlbHeaderBytes + kChunkHeaderBytes;
  if (json_length > length - pos) {
    return fail("truncated GLB: the JSON chunk claims ", json_length, " bytes but only ",
                length - pos, " follow its header");
  }
  if (json_length == 0) return fail("the GLB JSON chunk is empty");
  json_text_ = std::string_view(reinterpret_cast<const char*>(bytes.data() + pos), json_length);
  pos += json_length;

  // The spec puts the BIN chunk right after the JSON chunk and says to ignore chunks of unknown
  // type; every chunk must fit whole.
  for (std::size_t chunk = 1; pos < length; ++chunk) {
    if (length - pos < kChunkHeaderBytes) {
      return fail("truncated GLB: ", length - pos, " bytes after chunk ", chunk - 1,
                  ", too few for a chunk header");
    }
    const std::uint32_t chunk_length = read_u32(bytes, pos);
    const std::uint32_t chunk_type = read_u32(bytes, pos + 4);
    pos += kChunkHeaderBytes;
    if (chunk_length > length - pos) {
      return fail("truncated GLB: chunk ", chunk, " claims ", chunk_length, " bytes but only ",
                  length - pos, " remain");
    }
    if (chunk_type == kChunkBin) {
      if (chunk != 1) return fail("GLB chunk ", chunk, " is a BIN chunk; only chunk 1 may be");
      bin_chunk_ = bytes.subspan(pos, chunk_length);
      has_bin_chunk_ = true;
    }
    pos += chunk_length;
  }
  return {};
}

// The deepest nesting of arrays and objects in JSON text, in one pass. Brackets inside strings do
// not count; malformed text gives some figure and is refused by the parser afterwards.
int json_depth(std::string_view text) {
  int depth = 0, deepest = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') {
        ++i;  // the escaped character, whatever it is
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return deepest;
}

Status Importer::parse_json(std::string_view text) {
  // The depth is measured before parsing, not with a parser callback: nlohmann-json's callback
  // parser scans the enclosing array for discarded values after every element, which made
  // parsing quadratic in an array's length (100,000 nodes took 3.7 s, 200,000 took 16.4 s).
  if (const int depth = json_depth(text); depth > kMaxJsonDepth) {
    return fail("bad JSON: nested deeper than ", kMaxJsonDepth, " levels (", depth, ")");
  }
  try {
    root_ = Json::parse(text.begin(), text.end(), /*cb=*/nullptr, /*allow_exceptions=*/true);
  } catch (const Json::exception& e) {
    // Drop nlohmann's "[json.exception.parse_error.101] " prefix; the rest says where.
    std::string_view what = e.what();
    if (const auto close = what.find("] "); close != std::string_view::npos) {
      what.remove_prefix(close + 2);
    }
    return fail("bad JSON: ", std::string(what));
  }
  if (!root_.is_object()) return fail("bad JSON: the top level is not an object");
  return {};
}

Status Importer::check_asset() {
  const auto asset = root_.find("asset");
  if (asset == root_.end() || !asset->is_object()) return fail("'asset' is missing");
  std::string version;
  INBETWEEN_RETURN_IF_ERROR(read_string(*asset, "version", true, version, "asset"));
  std::string min_version;
  INBETWEEN_RETURN_IF_ERROR(read_string(*asset, "minVersion", false, min_version, "asset"));
  auto major_minor = [](const std::string& text, int& major, int& minor) {
    const char* end = text.data() + text.size();
    auto r = std::from_chars(text.data(), end, major);
    if (r.ec != std::errc() || r.ptr == end || *r.ptr != '.') return false;
    r = std::from_chars(r.ptr + 1, end, minor);
    return r.ec == std::errc() && r.ptr == end;
  };
  int major = 0, minor = 0;
  if (!major_minor(version, major, minor)) {
    return fail("asset.version ", quote(version), " is not of the form MAJOR.MINOR");
  }
  if (major != 2) return fail("glTF ", version, " is not supported (only glTF 2.x)");
  if (!min_version.empty()) {
    if (!major_minor(min_version, major, minor) || major != 2 || minor > 0) {
      return fail("asset.minVersion ", quote(min_version), " needs a newer glTF than 2.0");
    }
  }
  if (const auto required = root_.find("extensionsRequired"); required != root_.end()) {
    if (!required->is_array()) return fail("'extensionsRequired' is not an array");
    for (const Json& name : *required) {
      if (!name.is_string()) return fail("'extensionsRequired' holds a non-string");
      // These change how bufferView bytes are stored, so animation data could not be read.
      const std::string& text = name.get_ref<const std::string&>();
      if (text == "EXT_meshopt_compression" || text == "KHR_meshopt_compression") {
        return fail("required extension ", text, " is not supported");
      }
    }
  }
  return {};
}

Status Importer::check_buffers(const fs::path& base_dir) {
  Result<const Json*> buffers = array_of_objects(root_, "buffers", "buffer", false);
  if (!buffers) return buffers.error();
  buffers_ = *buffers;
  static constexpr std::string_view kDataHeaders[] = {"data:application/octet-stream;base64,",
                                                      "data:application/gltf-buffer;base64,"};
  for (std::size_t i = 0; i < buffers_->size(); ++i) {
    const Json& buffer = (*buffers_)[i];
    const std::string where = "buffer " + std::to_string(i);
    std::uint64_t length = 0;
    INBETWEEN_RETURN_IF_ERROR(read_uint(buffer, "byteLength", true, length, where));
    if (length == 0) return fail(where, ": byteLength must be at least 1");
    buffer_lengths_.push_back(length);
    std::string uri;
    INBETWEEN_RETURN_IF_ERROR(read_string(buffer, "uri", false, uri, where));

    if (uri.empty()) {
      if (binary_ && i == 0) {
        if (!has_bin_chunk_) return fail(where, ": it has no uri and the GLB has no BIN chunk");
        if (length > bin_chunk_.size()) {
          return fail(where, ": byteLength ", length, " is larger than the GLB BIN chunk (",
                      bin_chunk_.size(), " bytes)");
        }
        continue;
      }
      return fail(where, ": it has no uri",
                  binary_ ? " (only buffer 0 of a GLB may use the BIN chunk)" : "");
    }

    if (uri.rfind("data:", 0) == 0) {
      std::string_view payload;
      for (std::string_view header : kDataHeaders) {
        if (std::string_view(uri).substr(0, header.size()) == header) {
          payload = std::string_view(uri).substr(header.size());
        }
      }
      if (payload.data() == nullptr) {
        return fail(where, ": unsupported data URI ", quote(uri.substr(0, uri.find(','))),
                    " (expected data:application/octet-stream;base64,… or "
                    "data:application/gltf-buffer;base64,…)");
      }
      std::size_t padding = 0;
      for (std::size_t k = 0; k < payload.size(); ++k) {
        const char c = payload[k];
        const bool base64 = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') ||
                            (c >= '0' && c <= '9') || c == '+' || c == '/';
        if (c == '=' && k + 2 >= payload.size()) {
          ++padding;
        } else if (!base64 || padding > 0) {
          return fail(where, ": the data URI has a character that is not base64 at offset ", k);
        }
      }
      // Each base64 character carries 6 bits; a partial last byte is dropped.
      const std::uint64_t decoded = (std::uint64_t(payload.size()) - padding) * 6 / 8;
      if (decoded != length) {
        return fail(where, ": its data URI holds ", decoded, " bytes but byteLength is ", length);
      }
      continue;
    }

    const std::string decoded = percent_decode(uri);
    if (uri.find("://") != std::string::npos || decoded.empty() || decoded.front() == '/' ||
        decoded.find('\0') != std::string::npos) {
      return fail(where, ": uri ", quote(uri), " is not a relative file reference");
    }
    const fs::path file = base_dir / decoded;
    std::error_code error;
    if (!options_.allow_external_resources) {
      INBETWEEN_RETURN_IF_ERROR(check_inside(base_dir, file, uri, where));
    }
    if (!fs::is_regular_file(file, error)) {
      return fail(where, ": external file ", quote(uri), " not found (looked for ", file.string(),
                  ")");
    }
    const std::uintmax_t size = fs::file_size(file, error);
    if (error) return fail(where, ": cannot read the size of ", file.string());
    if (size != length) {
      return fail(where, ": external file ", quote(uri), " has ", size, " bytes but byteLength is ",
                  length);
    }
    if (size > options_.max_file_bytes) {
      return fail(where, ": external file ", quote(uri), " is larger than the limit of ",
                  options_.max_file_bytes, " bytes");
    }
    input_bytes_ += size;
    // tinygltf decodes URIs as form data ('+' becomes a space) and, when a file is not in the
    // base directory, tries the working directory. Hand it the checked name with '%' and '+'
    // escaped, so that its decoding gives back exactly the file found above.
    std::string escaped;
    for (const char c : decoded) {
      if (c == '%') {
        escaped += "%25";
      } else if (c == '+') {
        escaped += "%2B";
      } else {
        escaped += c;
      }
    }
    root_["buffers"][i]["uri"] = escaped;
  }
  return {};
}

Status Importer::check_inside(const fs::path& base_dir, const fs::path& file,
                              const std::string& uri, const std::string& where) const {
  // weakly_canonical resolves ".." and every symlink along the part of the path that exists, so
  // "../x", "..%2Fx" (decoded before this) and "link/x" with link pointing elsewhere all end up
  // where the file really is; the folder is resolved the same way, so a library reached through a
  // symlink still works.
  // Both are made absolute first (an empty base_dir is the working directory), so that a part
  // of the path that does not exist is never left relative.
  auto resolve = [](const fs::path& path, std::error_code& error) {
    const fs::path absolute = fs::absolute(path, error);
    return error ? fs::path() : fs::weakly_canonical(absolute, error);
  };
  std::error_code error;
  fs::path folder = resolve(base_dir.empty() ? fs::path(".") : base_dir, error);
  if (error) {
    return fail(where, ": cannot resolve the folder ", base_dir.string(), ": ", error.message());
  }
  if (!folder.has_filename()) folder = folder.parent_path();  // "/a/b/" is "/a/b"
  const fs::path resolved = resolve(file, error);
  if (error) return fail(where, ": cannot resolve uri ", quote(uri), ": ", error.message());
  // Inside means folder is a proper prefix of resolved, component by component ("/a/bc" is not
  // inside "/a/b").
  auto f = folder.begin(), r = resolved.begin();
  for (; f != folder.end() && r != resolved.end() && *f == *r; ++f, ++r) {
  }
  if (f != folder.end() || r == resolved.end()) {
    return fail(where, ": uri ", quote(uri), " resolves to ", resolved.string(),
                ", outside the folder of the glTF (", folder.string(),
                "); external resources must stay inside it (a trusted library may allow more: "
                "ImportOptions::allow_external_resources, `--allow-external-resources`)");
  }
  return {};
}

Status Importer::check_buffer_views() {
  Result<const Json*> views = array_of_objects(root_, "bufferViews", "bufferView", false);
  if (!views) return views.error();
  buffer_views_ = *views;
  for (std::size_t i = 0; i < buffer_views_->size(); ++i) {
    const Json& view = (*buffer_views_)[i];
    const std::string where = "bufferView " + std::to_string(i);
    int buffer = -1;
    INBETWEEN_RETURN_IF_ERROR(
        read_index(view, "buffer", true, buffers_->size(), "buffers", buffer, where));
    std::uint64_t offset = 0, length = 0, stride = 0;
    INBETWEEN_RETURN_IF_ERROR(read_uint(view, "byteOffset", false, offset, where));
    INBETWEEN_RETURN_IF_ERROR(read_uint(view, "byteLength", true, length, where));
    INBETWEEN_RETURN_IF_ERROR(read_uint(view, "byteStride", false, stride, where));
    if (length == 0) return fail(where, ": byteLength must be at least 1");
    if (view.contains("byteStride") && (stride < 4 || stride > 252 || stride % 4 != 0)) {
      return fail(where, ": byteStride ", stride, " is not a multiple of 4 in [4, 252]");
    }
    const std::uint64_t buffer_length = buffer_lengths_[buffer];
    if (offset > buffer_length || length > buffer_length - offset) {
      return fail(where, ": bytes ", offset, " to ", number_text(double(offset) + double(length)),
                  " run past the end of buffer ", buffer, " (", buffer_length, " bytes)");
    }
  }
  return {};
}

Status Importer::check_accessors() {
  Result<const Json*> accessors = array_of_objects(root_, "accessors", "accessor", false);
  if (!accessors) return accessors.error();
  accessors_ = *accessors;
  static constexpr std::string_view kTypes[] = {"SCALAR", "VEC2", "VEC3", "VEC4",
                                                "MAT2",   "MAT3", "MAT4"};
  for (std::size_t i = 0; i < accessors_->size(); ++i) {
    const Json& accessor = (*accessors_)[i];
    const std::string where = "accessor " + std::to_string(i);
    int view = -1;
    INBETWEEN_RETURN_IF_ERROR(read_index(accessor, "bufferView", false, buffer_views_->size(),
                                         "bufferViews", view, where));
    std::uint64_t offset = 0, component_type = 0, count = 0;
    INBETWEEN_RETURN_IF_ERROR(read_uint(accessor, "byteOffset", false, offset, where));
    INBETWEEN_RETURN_IF_ERROR(read_uint(accessor, "componentType", true, component_type, where));
    INBETWEEN_RETURN_IF_ERROR(read_uint(accessor, "count", true, count, where));
    if (component_bytes(int(std::min<std::uint64_t>(component_type, 1u << 20))) == 0) {
      return fail(where, ": componentType ", component_type, " is not a glTF component type");
    }
    if (count == 0) return fail(where, ": count must be at least 1");
    std::string type;
    INBETWEEN_RETURN_IF_ERROR(read_string(accessor, "type", true, type, where));
    if (std::find(std::begin(kTypes), std::end(kTypes), type) == std::end(kTypes)) {
      return fail(where, ": type ", quote(type), " is not a glTF accessor type");
    }
    if (const auto normalized = accessor.find("normalized");
        normalized != accessor.end() && !normalized->is_boolean()) {
      return fail(where, ": 'normalized' must be true or false");
    }
    const auto sparse = accessor.find("sparse");
    if (sparse == accessor.end()) continue;
    const std::string swhere = where + " sparse";
    if (!sparse->is_object()) return fail(swhere, ": not a JSON object");
    std::uint64_t sparse_count = 0;
    INBETWEEN_RETURN_IF_ERROR(read_uint(*sparse, "count", true, sparse_count, swhere));
    if (sparse_count == 0 || sparse_count > count || sparse_count > kMaxIndex) {
      return fail(swhere, ": count ", sparse_count, " is not in [1, ", count, "]");
    }
    for (const char* part : {"indices", "values"}) {
      const std::string pwhere = swhere + " " + part;
      const auto object = sparse->find(part);
      if (object == sparse->end() || !object->is_object()) {
        return fail(pwhere, ": missing or not a JSON object");
      }
      int part_view = -1;
      INBETWEEN_RETURN_IF_ERROR(read_index(*object, "bufferView", true, buffer_views_->size(),
                                           "bufferViews", part_view, pwhere));
      std::uint64_t part_offset = 0;
      INBETWEEN_RETURN_IF_ERROR(read_uint(*object, "byteOffset", false, part_offset, pwhere));
      // tinygltf keeps these offsets in an int.
      if (part_offset > kMaxIndex) return fail(pwhere, ": byteOffset is too large");
      if (std::string_view(part) == "indices") {
        std::uint64_t index_type = 0;
        INBETWEEN_RETURN_IF_ERROR(read_uint(*object, "componentType", true, index_type, pwhere));
        if (index_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
            index_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
            index_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
          return fail(pwhere, ": componentType ", index_type,
                      " is not UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
        }
      }
    }
  }
  return {};
}

Status Importer::check_meshes() {
  Result<const Json*> meshes = array_of_objects(root_, "meshes", "mesh", false);
  if (!meshes) return meshes.error();
  for (std::size_t i = 0; i < (*meshes)->size(); ++i) {
    const Json& mesh = (**meshes)[i];
    const std::string where = "mesh " + std::to_string(i);
    const auto primitives = mesh.find("primitives");
    if (primitives == mesh.end() || !primitives->is_array() || primitives->empty()) {
      return fail(where, ": 'primitives' must be a non-empty array");
    }
    std::size_t targets = 0;
    for (std::size_t p = 0; p < primitives->size(); ++p) {
      const Json& primitive = (*primitives)[p];
      const std::string pwhere = where + " primitive " + std::to_string(p);
      if (!primitive.is_object()) return fail(pwhere, ": not a JSON object");
      if (!primitive.contains("attributes") || !primitive["attributes"].is_object()) {
        return fail(pwhere, ": 'attributes' is missing or not an object");
      }
      std::size_t count = 0;
      if (const auto list = primitive.find("targets"); list != primitive.end()) {
        if (!list->is_array()) return fail(pwhere, ": 'targets' is not an array");
        for (const Json& target : *list) {
          if (!target.is_object()) return fail(pwhere, ": a morph target is not an object");
        }
        count = list->size();
      }
      if (p > 0 && count != targets) {
        return fail(where, ": primitive ", p, " has ", count, " morph targets but primitive 0 has ",
                    targets);
      }
      targets = count;
    }
    if (const auto weights = mesh.find("weights"); weights != mesh.end()) {
      if (!weights->is_array() || weights->size() != targets) {
        return fail(where, ": 'weights' must be an array of ", targets,
                    " numbers, one per morph target");
      }
    }
    mesh_target_counts_.push_back(targets);
  }
  return {};
}

Result<Transform> Importer::node_rest_pose(const Json& node, const std::string& where) {
  std::vector<double> matrix, t, r, s;
  INBETWEEN_RETURN_IF_ERROR(read_numbers(node, "matrix", 16, matrix, where));
  INBETWEEN_RETURN_IF_ERROR(read_numbers(node, "translation", 3, t, where));
  INBETWEEN_RETURN_IF_ERROR(read_numbers(node, "rotation", 4, r, where));
  INBETWEEN_RETURN_IF_ERROR(read_numbers(node, "scale", 3, s, where));
  Transform rest;
  if (!matrix.empty()) {
    if (!t.empty() || !r.empty() || !s.empty()) {
      return fail(where, ": it has both a matrix and translation/rotation/scale");
    }
    // glTF matrices are column-major: column j is matrix[4j .. 4j+3].
    const auto m = [&](int row, int column) { return matrix[column * 4 + row]; };
    const double bottom_error = std::max(
        {std::abs(m(3, 0)), std::abs(m(3, 1)), std::abs(m(3, 2)), std::abs(m(3, 3) - 1.0)});
    if (bottom_error > kAffineTolerance) {
      return fail(where, ": its matrix is not affine (the bottom row is not 0, 0, 0, 1)");
    }
    // M = T · R · S: the translation is column 3 and each of the first three columns is a column
    // of R scaled by its scale factor, so the scale factors are the column lengths and the axes of
    // R are the normalised columns. A negative determinant means a mirroring, folded into the X
    // scale (as three.js does); the axes must then be orthogonal, or the matrix has shear.
    glm::dvec3 axis[3];
    double scale[3];
    double largest = 0.0;
    for (int c = 0; c < 3; ++c) {
      const glm::dvec3 column(m(0, c), m(1, c), m(2, c));
      scale[c] = glm::length(column);
      largest = std::max(largest, scale[c]);
      axis[c] = column;
    }
    int zero_axes = 0;
    const double zero = 1e-12 * std::max(1.0, largest);
    for (int c = 0; c < 3; ++c) {
      if (scale[c] <= zero) {
        scale[c] = 0.0;
        ++zero_axes;
      } else {
        axis[c] /= scale[c];
      }
    }
    for (int a = 0; a < 3; ++a) {
      for (int b = a + 1; b < 3; ++b) {
        if (scale[a] == 0.0 || scale[b] == 0.0) continue;
        const double dot = glm::dot(axis[a], axis[b]);
        if (std::abs(dot) > kOrthogonalityTolerance) {
          return fail(where, ": its matrix has shear (columns ", a, " and ", b,
                      " are not orthogonal: cosine ", number_text(dot),
                      "), so it cannot be decomposed into translation, rotation and scale");
        }
      }
    }
    // A zero scale leaves its axis undetermined: complete the basis with any right-handed choice,
    // which gives the same matrix.
    if (zero_axes == 3) {
      axis[0] = {1, 0, 0};
      axis[1] = {0, 1, 0};
      axis[2] = {0, 0, 1};
    } else if (zero_axes == 2) {
      const int known = scale[0] != 0.0 ? 0 : (scale[1] != 0.0 ? 1 : 2);
      const glm::dvec3 k = axis[known];
      const glm::dvec3 helper = std::abs(k.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
      const glm::dvec3 u = glm::normalize(glm::cross(k, helper));
      axis[(known + 1) % 3] = u;
      axis[(known + 2) % 3] = glm::cross(k, u);
    } else if (zero_axes == 1) {
      const int missing = scale[0] == 0.0 ? 0 : (scale[1] == 0.0 ? 1 : 2);
      axis[missing] = glm::normalize(glm::cross(axis[(missing + 1) % 3], axis[(missing + 2) % 3]));
    }
    if (glm::dot(axis[0], glm::cross(axis[1], axis[2])) < 0.0) {
      axis[0] = -axis[0];
      scale[0] = -scale[0];
    }
    const glm::dmat3 rotation(axis[0], axis[1], axis[2]);
    const glm::dquat q = glm::normalize(glm::quat_cast(rotation));
    rest.translation = glm::vec3(glm::dvec3(m(0, 3), m(1, 3), m(2, 3)));
    rest.rotation = glm::quat(glm::dquat(q.w, q.x, q.y, q.z));
    rest.scale = glm::vec3(glm::dvec3(scale[0], scale[1], scale[2]));
    return rest;
  }
  if (!t.empty()) rest.translation = glm::vec3(glm::dvec3(t[0], t[1], t[2]));
  if (!s.empty()) rest.scale = glm::vec3(glm::dvec3(s[0], s[1], s[2]));
  if (!r.empty()) {
    const double norm = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    if (!(norm > 1e-6)) return fail(where, ": its rotation is a zero quaternion");
    if (std::abs(norm - 1.0) > kQuatUnitTolerance) {
      if (options_.non_unit_quat == NonUnitQuatPolicy::kRefuse) {
        return fail(where, ": its rotation is not a unit quaternion (norm ", number_text(norm),
                    ")");
      }
      warn(where + ": rotation normalised (norm was " + number_text(norm) + ")");
    }
    rest.rotation =
        glm::quat(float(r[3] / norm), float(r[0] / norm), float(r[1] / norm), float(r[2] / norm));
  }
  return rest;
}

Status Importer::check_nodes() {
  Result<const Json*> nodes = array_of_objects(root_, "nodes", "node", false);
  if (!nodes) return nodes.error();
  const std::size_t count = (*nodes)->size();
  if (count > options_.max_joints) {
    return fail("the file has ", count, " nodes, more than the limit of ", options_.max_joints,
                " joints (every node is a joint, sent in every frame)");
  }
  nodes_.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    const Json& node = (**nodes)[i];
    std::string where = "node " + std::to_string(i);
    NodeDesc& desc = nodes_[i];
    INBETWEEN_RETURN_IF_ERROR(read_string(node, "name", false, desc.name, where));
    if (!desc.name.empty()) {
      // Two appends, not `" " + quote(…)`: see quote() for GCC 12's -Wrestrict false positive.
      where += ' ';
      where += quote(desc.name);
    }
    if (desc.name.empty()) desc.name = "node_" + std::to_string(i);
    INBETWEEN_RETURN_IF_ERROR(
        read_index(node, "mesh", false, mesh_target_counts_.size(), "meshes", desc.mesh, where));
    Result<Transform> rest = node_rest_pose(node, where);
    if (!rest) return rest.error();
    desc.rest = *rest;
    if (const auto extras = node.find("extras"); extras != node.end() && extras->is_object()) {
      const auto flag = extras->find(kNotAJointExtra);
      desc.marked_not_a_joint = flag != extras->end() && flag->is_boolean() && !flag->get<bool>();
    }
    joint_name_bytes_ += desc.name.size();
  }
  if (joint_name_bytes_ > options_.max_name_bytes) {
    return fail("the node names take ", joint_name_bytes_, " bytes, more than the limit of ",
                options_.max_name_bytes, " bytes of names (sent whole to every subscriber)");
  }
  for (std::size_t i = 0; i < count; ++i) {
    const Json& node = (**nodes)[i];
    const auto children = node.find("children");
    if (children == node.end()) continue;
    const std::string where = "node " + std::to_string(i);
    if (!children->is_array()) return fail(where, ": 'children' is not an array");
    for (const Json& child : *children) {
      if (!child.is_number_unsigned() || child.get<std::uint64_t>() >= count) {
        return fail(where, ": child ", quote(child.dump()), " is not a node index (the file has ",
                    count, " nodes)");
      }
      const std::size_t c = child.get<std::size_t>();
      if (c == i) return fail(where, ": it lists itself as a child");
      if (nodes_[c].parent != kNoParent) {
        return fail("node ", c, " is a child of both node ", nodes_[c].parent, " and node ", i);
      }
      nodes_[c].parent = static_cast<std::int32_t>(i);
      nodes_[i].has_children = true;
    }
  }
  return {};
}

std::size_t Importer::skeleton_node_count() const {
  std::size_t count = nodes_.size();
  while (count > 1) {
    const NodeDesc& last = nodes_[count - 1];
    if (!last.marked_not_a_joint || last.parent != kNoParent || last.has_children) break;
    const auto targets_it = [&](const AnimationDesc& animation) {
      return std::ranges::any_of(animation.channels, [&](const ChannelDesc& channel) {
        return std::size_t(channel.node) == count - 1;
      });
    };
    if (std::ranges::any_of(animations_, targets_it)) break;
    --count;
  }
  return count;
}

Status Importer::check_animations() {
  Result<const Json*> animations = array_of_objects(root_, "animations", "animation", false);
  if (!animations) return animations.error();
  for (std::size_t a = 0; a < (*animations)->size(); ++a) {
    const Json& animation = (**animations)[a];
    AnimationDesc desc;
    std::string name;
    desc.label = "animation " + std::to_string(a);
    INBETWEEN_RETURN_IF_ERROR(read_string(animation, "name", false, name, desc.label));
    if (!name.empty()) {
      desc.label += ' ';  // two appends: see quote()
      desc.label += quote(name);
    }
    desc.clip_name = name.empty() ? std::to_string(a) : name;
    // Events are an extension by convention: {"extras": {"events": [{"time", "name"}, …]}}.
    if (const auto extras = animation.find("extras");
        extras != animation.end() && extras->is_object()) {
      if (const auto events = extras->find("events"); events != extras->end()) {
        Result<std::vector<ClipEvent>> parsed = detail::events_from_json(*events);
        if (!parsed) return fail(desc.label, ": extras.events: ", parsed.error().message);
        desc.events = std::move(*parsed);
      }
    }

    Result<const Json*> samplers =
        array_of_objects(animation, "samplers", "sampler", true, desc.label);
    if (!samplers) return samplers.error();
    for (std::size_t s = 0; s < (*samplers)->size(); ++s) {
      const Json& sampler = (**samplers)[s];
      const std::string where = desc.label + " sampler " + std::to_string(s);
      SamplerDesc sd;
      INBETWEEN_RETURN_IF_ERROR(
          read_index(sampler, "input", true, accessors_->size(), "accessors", sd.input, where));
      INBETWEEN_RETURN_IF_ERROR(
          read_index(sampler, "output", true, accessors_->size(), "accessors", sd.output, where));
      std::string interpolation = "LINEAR";
      INBETWEEN_RETURN_IF_ERROR(read_string(sampler, "interpolation", false, interpolation, where));
      if (interpolation == "LINEAR") {
        sd.interpolation = Interpolation::kLinear;
      } else if (interpolation == "STEP") {
        sd.interpolation = Interpolation::kStep;
      } else if (interpolation == "CUBICSPLINE") {
        sd.interpolation = Interpolation::kCubic;
        sd.cubic = true;
      } else {
        return fail(where, ": unknown interpolation ", quote(interpolation),
                    " (expected STEP, LINEAR or CUBICSPLINE)");
      }
      desc.samplers.push_back(sd);
    }

    Result<const Json*> channels =
        array_of_objects(animation, "channels", "channel", true, desc.label);
    if (!channels) return channels.error();
    for (std::size_t c = 0; c < (*channels)->size(); ++c) {
      const Json& channel = (**channels)[c];
      const std::string where = desc.label + " channel " + std::to_string(c);
      ChannelDesc cd;
      cd.index = c;
      INBETWEEN_RETURN_IF_ERROR(read_index(channel, "sampler", true, desc.samplers.size(),
                                           "samplers in this animation", cd.sampler, where));
      const auto target = channel.find("target");
      if (target == channel.end() || !target->is_object()) {
        return fail(where, ": 'target' is missing or not an object");
      }
      std::string path;
      INBETWEEN_RETURN_IF_ERROR(read_string(*target, "path", true, path, where + " target"));
      if (path == "translation") {
        cd.path = TargetPath::kTranslation;
      } else if (path == "rotation") {
        cd.path = TargetPath::kRotation;
      } else if (path == "scale") {
        cd.path = TargetPath::kScale;
      } else if (path == "weights") {
        cd.path = TargetPath::kWeights;
      } else {
        // Extensions such as KHR_animation_pointer ("pointer") add paths this runtime cannot
        // drive; the rest of the animation still plays.
        warn(where + ": target path " + quote(path) + " is not supported; channel skipped");
        continue;
      }
      INBETWEEN_RETURN_IF_ERROR(
          read_index(*target, "node", false, nodes_.size(), "nodes", cd.node, where + " target"));
      if (cd.node < 0) return fail(where, ": the target has no node");
      desc.channels.push_back(cd);
    }
    if ((*channels)->empty()) warn(desc.label + ": it has no channels");
    animations_.push_back(std::move(desc));
  }
  return {};
}

Status Importer::run_tinygltf(bool binary, const fs::path& base_dir) {
  // tinygltf parses only what it is trusted with (see the top of this file).
  root_.erase("images");
  root_.erase("textures");
  root_.erase("animations");
  const std::string text = root_.dump();
  std::vector<std::uint8_t> glb;
  if (binary) {
    const std::size_t json_padded = (text.size() + 3) / 4 * 4;
    const std::size_t bin_padded = (bin_chunk_.size() + 3) / 4 * 4;
    const std::size_t total = kGlbHeaderBytes + kChunkHeaderBytes + json_padded +
                              (has_bin_chunk_ ? kChunkHeaderBytes + bin_padded : 0);
    if (total > std::numeric_limits<std::uint32_t>::max()) {
      return fail("the GLB is too large for tinygltf (4 GiB or more)");
    }
    glb.reserve(total);
    append_u32(glb, kGlbMagic);
    append_u32(glb, 2);
    append_u32(glb, static_cast<std::uint32_t>(total));
    append_u32(glb, static_cast<std::uint32_t>(json_padded));
    append_u32(glb, kChunkJson);
    glb.insert(glb.end(), text.begin(), text.end());
    glb.resize(glb.size() + (json_padded - text.size()), ' ');
    if (has_bin_chunk_) {
      append_u32(glb, static_cast<std::uint32_t>(bin_padded));
      append_u32(glb, kChunkBin);
      glb.insert(glb.end(), bin_chunk_.begin(), bin_chunk_.end());
      glb.resize(total, 0);
    }
  } else if (text.size() > std::numeric_limits<std::uint32_t>::max()) {
    return fail("the JSON is too large for tinygltf (4 GiB or more)");
  }

  tinygltf::TinyGLTF loader;
  std::string err, warnings;
  bool loaded = false;
  try {
    if (binary) {
      loaded =
          loader.LoadBinaryFromMemory(&model_, &err, &warnings, glb.data(),
                                      static_cast<unsigned int>(glb.size()), base_dir.string());
    } else {
      loaded =
          loader.LoadASCIIFromString(&model_, &err, &warnings, text.data(),
                                     static_cast<unsigned int>(text.size()), base_dir.string());
    }
  } catch (const std::exception& e) {
    return fail("tinygltf failed: ", e.what());
  }
  if (!loaded) return fail("tinygltf: ", clean_message(err));
  if (!warnings.empty()) warn("tinygltf: " + clean_message(warnings));
  return {};
}

Status Importer::check_loaded_model() {
  // The checks above make tinygltf's Model a faithful copy of the file; verify the parts used.
  if (model_.buffers.size() != buffers_->size() ||
      model_.bufferViews.size() != buffer_views_->size() ||
      model_.accessors.size() != accessors_->size()) {
    return fail("tinygltf read ", model_.buffers.size(), " buffers, ", model_.bufferViews.size(),
                " bufferViews and ", model_.accessors.size(), " accessors, but the file has ",
                buffers_->size(), ", ", buffer_views_->size(), " and ", accessors_->size());
  }
  for (std::size_t i = 0; i < model_.buffers.size(); ++i) {
    if (model_.buffers[i].data.size() != buffer_lengths_[i]) {
      return fail("buffer ", i, ": tinygltf loaded ", model_.buffers[i].data.size(),
                  " bytes but byteLength is ", buffer_lengths_[i]);
    }
  }
  for (std::size_t i = 0; i < model_.bufferViews.size(); ++i) {
    const tinygltf::BufferView& view = model_.bufferViews[i];
    const std::size_t size = model_.buffers[view.buffer].data.size();
    if (view.byteOffset > size || view.byteLength > size - view.byteOffset) {
      return fail("bufferView ", i, " runs past the end of buffer ", view.buffer);
    }
  }
  return {};
}

Status Importer::spend_floats(std::uint64_t floats, const std::string& here) {
  constexpr std::uint64_t kMax = std::numeric_limits<std::uint64_t>::max();
  const std::uint64_t per_byte = options_.max_floats_per_input_byte;
  const std::uint64_t scaled =
      per_byte == 0 ? 0 : (input_bytes_ > kMax / per_byte ? kMax : input_bytes_ * per_byte);
  const std::uint64_t budget = std::max(options_.min_float_budget, scaled);
  if (floats > budget - std::min(budget, decoded_floats_)) {
    return fail(here, ": its ", floats, " floats would bring the floats decoded from this file to ",
                number_text(double(decoded_floats_) + double(floats)), ", more than the limit of ",
                budget, " for ", input_bytes_, " bytes of input (",
                options_.max_floats_per_input_byte,
                " per byte, at least ", options_.min_float_budget, ")");
  }
  decoded_floats_ += floats;
  return {};
}

Result<std::vector<float>> Importer::read_accessor(int index, int expected_type,
                                                   bool allow_normalized,
                                                   const std::string& where) {
  const tinygltf::Accessor& accessor = model_.accessors[index];
  const std::string here = where + " accessor " + std::to_string(index);
  if (accessor.type != expected_type) {
    return fail(here, " is ", accessor_type_name(accessor.type), ", expected ",
                accessor_type_name(expected_type));
  }
  const int type = accessor.componentType;
  if (type != TINYGLTF_COMPONENT_TYPE_FLOAT) {
    const bool normalizable =
        type == TINYGLTF_COMPONENT_TYPE_BYTE || type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
        type == TINYGLTF_COMPONENT_TYPE_SHORT || type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
    if (!allow_normalized || !normalizable) {
      return fail(here, " has component type ", component_type_name(type), "; ",
                  allow_normalized ? "FLOAT or normalized BYTE, UNSIGNED_BYTE, SHORT or "
                                     "UNSIGNED_SHORT is needed here"
                                   : "FLOAT is needed here");
    }
    if (!accessor.normalized) {
      return fail(here, " has ", component_type_name(type),
                  " components that are not marked normalized");
    }
  }
  const std::size_t components = std::size_t(tinygltf::GetNumComponentsInType(accessor.type));
  const std::size_t bytes = component_bytes(type);
  const std::size_t element = components * bytes;
  const std::size_t count = accessor.count;
  // Counted before anything is allocated. count is at most 2^31 (tinygltf's int), so the product
  // cannot overflow.
  INBETWEEN_RETURN_IF_ERROR(spend_floats(std::uint64_t(count) * components, here));

  std::vector<float> values;
  if (accessor.bufferView >= 0) {
    const tinygltf::BufferView& view = model_.bufferViews[accessor.bufferView];
    const std::size_t stride = view.byteStride != 0 ? view.byteStride : element;
    if (stride < element) {
      return fail(here, ": bufferView ", accessor.bufferView, " byteStride ", stride,
                  " is smaller than one element (", element, " bytes)");
    }
    // The last element ends at byteOffset + (count − 1) · stride + element ≤ byteLength; compared
    // by division so that no product can overflow.
    const std::size_t available =
        accessor.byteOffset <= view.byteLength ? view.byteLength - accessor.byteOffset : 0;
    if (available < element || (count - 1) > (available - element) / stride) {
      return fail(here, ": ", count, " elements of ", element, " bytes (stride ", stride,
                  ") from byteOffset ", accessor.byteOffset, " do not fit in bufferView ",
                  accessor.bufferView, " (", view.byteLength, " bytes)");
    }
    const std::uint8_t* base =
        model_.buffers[view.buffer].data.data() + view.byteOffset + accessor.byteOffset;
    values.resize(count * components);
    for (std::size_t k = 0; k < count; ++k) {
      for (std::size_t c = 0; c < components; ++c) {
        values[k * components + c] = decode_component(base + k * stride + c * bytes, type);
      }
    }
  } else {
    if (count > kMaxZeroFilledElements) {
      return fail(here, ": ", count, " elements without a bufferView is more than the limit of ",
                  kMaxZeroFilledElements);
    }
    values.assign(count * components, 0.0f);
  }

  if (accessor.sparse.isSparse) {
    const auto& sparse = accessor.sparse;
    const std::size_t n = std::size_t(sparse.count);
    const int index_type = sparse.indices.componentType;
    const std::size_t index_bytes = component_bytes(index_type);
    struct Part {
      const char* name;
      int view;
      std::size_t offset;
      std::size_t element;
    };
    const Part parts[] = {
        {"indices", sparse.indices.bufferView, std::size_t(sparse.indices.byteOffset), index_bytes},
        {"values", sparse.values.bufferView, std::size_t(sparse.values.byteOffset), element}};
    const std::uint8_t* data[2] = {nullptr, nullptr};
    for (int p = 0; p < 2; ++p) {
      const tinygltf::BufferView& view = model_.bufferViews[parts[p].view];
      if (parts[p].offset > view.byteLength ||
          n > (view.byteLength - parts[p].offset) / parts[p].element) {
        return fail(here, ": sparse ", parts[p].name, " (", n, " of ", parts[p].element,
                    " bytes from byteOffset ", parts[p].offset, ") do not fit in bufferView ",
                    parts[p].view, " (", view.byteLength, " bytes)");
      }
      data[p] = model_.buffers[view.buffer].data.data() + view.byteOffset + parts[p].offset;
    }
    std::uint64_t previous = 0;
    for (std::size_t j = 0; j < n; ++j) {
      const std::uint32_t target = decode_index(data[0] + j * index_bytes, index_type);
      if (target >= count) {
        return fail(here, ": sparse index ", j, " is ", target, ", out of range for ", count,
                    " elements");
      }
      if (j > 0 && target <= previous) {
        return fail(here, ": sparse indices must be strictly increasing, but index ", j, " (",
                    target, ") follows ", previous);
      }
      previous = target;
      for (std::size_t c = 0; c < components; ++c) {
        values[target * components + c] = decode_component(data[1] + j * element + c * bytes, type);
      }
    }
  }
  return values;
}

Result<Channel> Importer::build_channel(const AnimationDesc& animation,
                                        const ChannelDesc& channel) {
  const std::string where = animation.label + " channel " + std::to_string(channel.index);
  const SamplerDesc& sampler = animation.samplers[channel.sampler];
  const std::string sampler_where = where + ": sampler " + std::to_string(channel.sampler);

  Result<std::vector<float>> times =
      read_accessor(sampler.input, TINYGLTF_TYPE_SCALAR, false, sampler_where + " input");
  if (!times) return times.error();
  const std::size_t keys = times->size();
  for (std::size_t k = 0; k < keys; ++k) {
    // NaN and infinities are Track::make's to refuse (with its own message), as is the order.
    if (std::isfinite((*times)[k]) && std::abs((*times)[k]) > options_.max_abs_key_time_s) {
      return fail(sampler_where, " input accessor ", sampler.input, ": key ", k, " time ",
                  number_text((*times)[k]), " s is outside the limit of ±",
                  number_text(options_.max_abs_key_time_s), " s");
    }
  }

  int output_type = TINYGLTF_TYPE_VEC3;
  ValueType value_type = ValueType::kVec3;
  bool allow_normalized = false;
  if (channel.path == TargetPath::kRotation) {
    output_type = TINYGLTF_TYPE_VEC4;
    value_type = ValueType::kQuat;
    allow_normalized = true;
  } else if (channel.path == TargetPath::kWeights) {
    output_type = TINYGLTF_TYPE_SCALAR;
    value_type = ValueType::kFloat;
    allow_normalized = true;
  }
  // CUBICSPLINE stores [in-tangent, value, out-tangent] per key.
  const std::size_t per_key = sampler.cubic ? 3 : 1;
  const tinygltf::Accessor& output = model_.accessors[sampler.output];
  if (output.type != output_type) {
    return fail(sampler_where, " output accessor ", sampler.output, " is ",
                accessor_type_name(output.type), ", expected ", accessor_type_name(output_type));
  }
  const std::size_t output_count = output.count;
  const std::string counts = "input accessor " + std::to_string(sampler.input) + " has " +
                             std::to_string(keys) + " keys but output accessor " +
                             std::to_string(sampler.output) + " has " +
                             std::to_string(output_count) + " values";
  std::size_t components = std::size_t(components_of(value_type));
  if (channel.path == TargetPath::kWeights) {
    if (output_count % (keys * per_key) != 0) {
      return fail(sampler_where, ": ", counts, ", not a multiple of ", sampler.cubic ? "3 × " : "",
                  keys, " keys");
    }
    components = output_count / (keys * per_key);
    // Checked before the values are read: this many floats go out in every frame.
    if (components > options_.max_floats_per_frame) {
      return fail(where, ": ", components, " weights per key is more than the limit of ",
                  options_.max_floats_per_frame, " floats per frame");
    }
    const int mesh = nodes_[channel.node].mesh;
    if (mesh >= 0 && mesh_target_counts_[mesh] != components) {
      return fail(where, ": ", components, " weights per key, but mesh ", mesh, " of node ",
                  channel.node, " has ", mesh_target_counts_[mesh], " morph targets");
    }
  } else if (output_count != keys * per_key) {
    return fail(
        sampler_where, ": ", counts,
        sampler.cubic ? " (CUBICSPLINE needs 3 per key: in-tangent, value, out-tangent)" : "");
  }
  Result<std::vector<float>> outputs =
      read_accessor(sampler.output, output_type, allow_normalized, sampler_where + " output");
  if (!outputs) return outputs.error();

  TrackOptions track_options;
  track_options.non_unit_quat = options_.non_unit_quat;
  track_options.warnings = &warnings_;
  track_options.context = label_ + ": " + where;
  Result<Track> track = [&]() -> Result<Track> {
    if (!sampler.cubic) {
      return Track::make(value_type, sampler.interpolation, *times, *outputs,
                         static_cast<int>(components), track_options);
    }
    std::vector<float> in(keys * components), values(keys * components), out(keys * components);
    for (std::size_t k = 0; k < keys; ++k) {
      const float* triplet = outputs->data() + k * 3 * components;
      std::copy_n(triplet, components, in.begin() + k * components);
      std::copy_n(triplet + components, components, values.begin() + k * components);
      std::copy_n(triplet + 2 * components, components, out.begin() + k * components);
    }
    return Track::make_hermite(value_type, *times, values, in, out, static_cast<int>(components),
                               track_options);
  }();
  if (!track) return track.error();  // Track messages already carry the context.

  Channel result;
  result.target.joint = channel.node;
  result.target.path = channel.path;
  result.track = std::move(*track);
  return result;
}

Result<Clip> Importer::build_clip(const AnimationDesc& animation) {
  std::vector<Channel> channels;
  channels.reserve(animation.channels.size());
  for (const ChannelDesc& desc : animation.channels) {
    Result<Channel> channel = build_channel(animation, desc);
    if (!channel) return channel.error();
    channels.push_back(std::move(*channel));
  }
  Result<Clip> clip = Clip::make(animation.clip_name, std::move(channels), nodes_.size());
  if (!clip) return fail(animation.label, ": ", clip.error().message);
  if (clip->float_count() > options_.max_floats_per_frame) {
    return fail(animation.label, ": its channels have ", clip->float_count(),
                " morph weights, more than the limit of ", options_.max_floats_per_frame,
                " floats per frame");
  }
  // The server names each weight "JOINT/weights/K"; K is counted at its longest.
  std::uint64_t name_bytes = joint_name_bytes_;
  for (const Channel& channel : clip->channels()) {
    if (channel.target.path != TargetPath::kWeights) continue;
    const std::size_t components = std::size_t(channel.track.components());
    const std::size_t extra =
        std::string_view("/weights/").size() + std::to_string(components).size();
    name_bytes += components * (nodes_[channel.target.joint].name.size() + extra);
  }
  if (name_bytes > options_.max_name_bytes) {
    return fail(animation.label, ": its joint and morph weight names take ", name_bytes,
                " bytes, more than the limit of ", options_.max_name_bytes,
                " bytes of names (sent whole to every subscriber)");
  }
  return clip;
}

Result<Asset> Importer::run(std::span<const std::uint8_t> bytes, bool binary,
                            const fs::path& base_dir, std::string asset_name) {
  if (bytes.size() > options_.max_file_bytes) {
    return fail(bytes.size(), " bytes is more than the limit of ", options_.max_file_bytes);
  }
  binary_ = binary;
  input_bytes_ = bytes.size();
  if (binary) {
    INBETWEEN_RETURN_IF_ERROR(split_glb(bytes));
  } else {
    json_text_ = std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    if (json_text_.empty()) return fail("bad JSON: the file is empty");
  }
  INBETWEEN_RETURN_IF_ERROR(parse_json(json_text_));
  INBETWEEN_RETURN_IF_ERROR(check_asset());
  INBETWEEN_RETURN_IF_ERROR(check_buffers(base_dir));
  INBETWEEN_RETURN_IF_ERROR(check_buffer_views());
  INBETWEEN_RETURN_IF_ERROR(check_accessors());
  INBETWEEN_RETURN_IF_ERROR(check_meshes());
  INBETWEEN_RETURN_IF_ERROR(check_nodes());
  INBETWEEN_RETURN_IF_ERROR(check_animations());
  INBETWEEN_RETURN_IF_ERROR(run_tinygltf(binary, base_dir));
  INBETWEEN_RETURN_IF_ERROR(check_loaded_model());

  Asset asset;
  asset.name = std::move(asset_name);
  std::vector<std::string> names;
  std::vector<std::int32_t> parents;
  std::vector<Transform> rest;
  for (const NodeDesc& node : std::span(nodes_).first(skeleton_node_count())) {
    names.push_back(node.name);
    parents.push_back(node.parent);
    rest.push_back(node.rest);
  }
  Result<Skeleton> skeleton = Skeleton::make(std::move(names), std::move(parents), std::move(rest));
  if (!skeleton) return fail("nodes: ", skeleton.error().message);
  asset.skeleton = std::move(*skeleton);

  for (const AnimationDesc& animation : animations_) {
    Result<Clip> clip = build_clip(animation);
    if (!clip) return clip.error();
    for (const Clip& other : asset.clips) {
      if (other.name() == clip->name()) {
        warn(animation.label + ": another animation has the same name");
        break;
      }
    }
    Result<std::vector<ClipEvent>> events = make_clip_events(animation.events, *clip);
    if (!events) return fail(animation.label, ": extras.events: ", events.error().message);
    asset.events.push_back(std::move(*events));
    asset.clips.push_back(std::move(*clip));
  }
  asset.warnings = std::move(warnings_);
  return asset;
}

std::string lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

}  // namespace

Result<Asset> load_file(const std::filesystem::path& path, const ImportOptions& options) {
  std::error_code error;
  if (!fs::exists(path, error)) return make_error(path.string(), ": no such file");
  if (fs::is_directory(path, error)) return make_error(path.string(), ": is a directory");
  const std::uintmax_t size = fs::file_size(path, error);
  if (error) return make_error(path.string(), ": cannot read its size: ", error.message());
  const std::string label = path.filename().string();
  if (size > options.max_file_bytes) {
    return make_error(label, ": ", size, " bytes is more than the limit of ",
                      options.max_file_bytes);
  }
  std::vector<std::uint8_t> bytes(size);
  std::ifstream in(path, std::ios::binary);
  if (!in || !in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(size))) {
    return make_error(path.string(), ": cannot read the file");
  }
  const bool binary =
      lower(path.extension().string()) == ".glb" || (size >= 4 && read_u32(bytes, 0) == kGlbMagic);
  Importer importer(label, options);
  return importer.run(bytes, binary, path.parent_path(), path.stem().string());
}

Result<Asset> load_memory(std::span<const std::uint8_t> bytes, std::string name, bool binary,
                          const std::filesystem::path& base_dir, const ImportOptions& options) {
  Importer importer(name, options);
  return importer.run(bytes, binary, base_dir, std::move(name));
}

}  // namespace inbetween::gltf
