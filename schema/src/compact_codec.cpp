#include "inbetween/protocol/compact_codec.h"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>
#include <limits>

#include "inbetween/protocol/wire.h"

// Built with -ffp-contract=off (schema/CMakeLists.txt): dequantisation must round exactly as
// schema/README.md's double-precision formulas do, in every decoder, with no fused multiply-add.

namespace inbetween::protocol {
namespace {

// Width fields of delta frames: rotation deltas fit 16 bits (N ≤ 15), axis deltas 32.
constexpr int kRotationWidthBits = 4;
constexpr int kAxisWidthBits = 5;

const double kSqrt2 = std::sqrt(2.0);

std::uint32_t max_value(int bits) { return (std::uint32_t(1) << bits) - 1u; }

std::uint32_t zigzag(std::int64_t d) {
  return d >= 0 ? std::uint32_t(d) << 1 : (std::uint32_t(-d) << 1) - 1u;
}

std::int64_t unzigzag(std::uint32_t z) {
  return (z & 1u) ? -std::int64_t(z >> 1) - 1 : std::int64_t(z >> 1);
}

int width_of(std::uint32_t max_zigzag) { return std::max(1, int(std::bit_width(max_zigzag))); }

// Which axes of a range are sent: those with a non-zero extent.
int active_axes(const AxisRange& r, bool active[3]) {
  int n = 0;
  for (int a = 0; a < 3; ++a) {
    active[a] = r.extent[a] > 0.0f;
    n += active[a];
  }
  return n;
}

std::uint32_t quantize_unit(double t, int bits) {
  // NaN and values below the range go to 0, values above to the top: the documented clamp.
  if (!(t > 0.0)) t = 0.0;
  if (t > 1.0) t = 1.0;
  return std::uint32_t(std::lround(t * double(max_value(bits))));
}

std::uint32_t quantize_axis(float v, float min, float extent, int bits) {
  if (!(extent > 0.0f)) return 0;
  return quantize_unit((double(v) - double(min)) / double(extent), bits);
}

float dequantize_axis(std::uint32_t u, float min, float extent, int bits) {
  if (!(extent > 0.0f)) return min;
  return float(double(min) + double(extent) * (double(u) / double(max_value(bits))));
}

// Counts bits (the sizing pass) or writes them, least significant bit first (the writing pass):
// one routine walks the joints for both, so the size and the stream cannot disagree.
class BitCounter {
 public:
  void put(std::uint32_t, int bits) { bits_ += std::size_t(bits); }
  std::size_t bits() const { return bits_; }

 private:
  std::size_t bits_ = 0;
};

class BitWriter {
 public:
  explicit BitWriter(std::uint8_t* out) : out_(out) {}
  void put(std::uint32_t value, int bits) {
    assert(bits <= 32 && (bits == 32 || value <= max_value(bits)));
    accumulator_ |= std::uint64_t(value) << filled_;
    filled_ += bits;
    while (filled_ >= 8) {
      *out_++ = std::uint8_t(accumulator_);
      accumulator_ >>= 8;
      filled_ -= 8;
    }
  }
  void finish() {
    if (filled_ > 0) *out_++ = std::uint8_t(accumulator_);
  }

 private:
  std::uint8_t* out_;
  std::uint64_t accumulator_ = 0;
  int filled_ = 0;
};

class BitReader {
 public:
  explicit BitReader(std::span<const std::uint8_t> bytes) : bytes_(bytes) {}
  // False, reading nothing, when fewer than bits remain.
  bool get(int bits, std::uint32_t* value) {
    if (position_ + std::size_t(bits) > bytes_.size() * 8) return false;
    std::uint32_t v = 0;
    int got = 0;
    while (got < bits) {
      const int offset = int(position_ & 7u);
      const int take = std::min(8 - offset, bits - got);
      const std::uint32_t chunk =
          (std::uint32_t(bytes_[position_ >> 3]) >> offset) & ((std::uint32_t(1) << take) - 1u);
      v |= chunk << got;
      got += take;
      position_ += std::size_t(take);
    }
    *value = v;
    return true;
  }
  std::size_t position() const { return position_; }

 private:
  std::span<const std::uint8_t> bytes_;
  std::size_t position_ = 0;
};

template <class Sink>
void put_axes(Sink& sink, const std::uint32_t* values, const bool active[3], int bits) {
  for (int a = 0; a < 3; ++a) {
    if (active[a]) sink.put(values[a], bits);
  }
}

// One joint's translation or scale in a delta frame: "unchanged", or a width and the zigzag
// difference of each sent axis.
template <class Sink>
void put_axes_delta(Sink& sink, const std::uint32_t* values, const std::uint32_t* base,
                    const bool active[3]) {
  std::uint32_t z[3] = {0, 0, 0};
  std::uint32_t widest = 0;
  for (int a = 0; a < 3; ++a) {
    if (active[a]) {
      z[a] = zigzag(std::int64_t(values[a]) - std::int64_t(base[a]));
      widest = std::max(widest, z[a]);
    }
  }
  if (widest == 0) {
    sink.put(0, 1);
    return;
  }
  const int width = width_of(widest);
  sink.put(1, 1);
  sink.put(std::uint32_t(width - 1), kAxisWidthBits);
  for (int a = 0; a < 3; ++a) {
    if (active[a]) sink.put(z[a], width);
  }
}

template <class Sink>
void put_rotation(Sink& sink, const QuantizedJoint& q, int bits) {
  sink.put(q.largest, 2);
  for (int i = 0; i < 3; ++i) sink.put(q.rotation[i], bits);
}

template <class Sink>
void put_joints(Sink& sink, const CompactScheme& scheme, std::span<const QuantizedJoint> pose,
                std::span<const QuantizedJoint> base) {
  const bool delta = !base.empty();
  assert(!delta || base.size() == pose.size());
  for (std::size_t k = 0; k < pose.size(); ++k) {
    const QuantizedJoint& q = pose[k];
    bool t_active[3], s_active[3];
    const int t_count = active_axes(scheme.translation[k], t_active);
    const int s_count = active_axes(scheme.scale[k], s_active);
    const bool fixed = scheme.is_fixed(k);
    if (!delta) {
      if (!fixed) put_rotation(sink, q, scheme.rotation_bits);
      put_axes(sink, q.translation, t_active, scheme.translation_bits);
      put_axes(sink, q.scale, s_active, scheme.scale_bits);
      continue;
    }
    const QuantizedJoint& b = base[k];
    // Rotation (unless fixed): 0 unchanged; 10 + width + three differences; 11 + a whole rotation
    // (the largest component changed, so the differences would mean nothing).
    if (fixed) {
      // Nothing: the layout carries it.
    } else if (q.largest == b.largest && q.rotation[0] == b.rotation[0] &&
               q.rotation[1] == b.rotation[1] && q.rotation[2] == b.rotation[2]) {
      sink.put(0, 1);
    } else if (q.largest == b.largest) {
      std::uint32_t z[3];
      std::uint32_t widest = 0;
      for (int i = 0; i < 3; ++i) {
        z[i] = zigzag(std::int64_t(q.rotation[i]) - std::int64_t(b.rotation[i]));
        widest = std::max(widest, z[i]);
      }
      const int width = width_of(widest);
      sink.put(1, 1);
      sink.put(0, 1);
      sink.put(std::uint32_t(width - 1), kRotationWidthBits);
      for (int i = 0; i < 3; ++i) sink.put(z[i], width);
    } else {
      sink.put(1, 1);
      sink.put(1, 1);
      put_rotation(sink, q, scheme.rotation_bits);
    }
    if (t_count > 0) put_axes_delta(sink, q.translation, b.translation, t_active);
    if (s_count > 0) put_axes_delta(sink, q.scale, b.scale, s_active);
  }
}

}  // namespace

double rotation_error_bound_rad(int rotation_bits) {
  // Each sent component is off by at most half a step, δ = (√2 / M) / 2; the rebuilt largest
  // component by at most √3 times the length of those errors (it is ≥ 1/2, the others' length ≤
  // √3/2), so |Δq| ≤ √12·δ, and the rotation angle is twice the angle between the unit vectors.
  const double delta = 1.0 / (kSqrt2 * double(max_value(rotation_bits)));
  return 4.0 * std::asin(std::sqrt(3.0) * delta);
}

double axis_error_bound(const AxisRange& range, int bits) {
  const glm::dvec3 extent(range.extent);
  return glm::length(extent) / (2.0 * double(max_value(bits)));
}

CompactRangeBuilder::CompactRangeBuilder(std::size_t frame_joints)
    : translation_min_(frame_joints, glm::vec3(std::numeric_limits<float>::max())),
      translation_max_(frame_joints, glm::vec3(std::numeric_limits<float>::lowest())),
      scale_min_(translation_min_),
      scale_max_(translation_max_),
      first_rotation_(frame_joints),
      rotation_constant_(frame_joints, 1) {}

void CompactRangeBuilder::add(std::span<const inbetween::Transform> pose,
                              std::span<const std::uint32_t> joints) {
  const std::size_t n = translation_min_.size();
  assert(joints.empty() ? pose.size() == n : joints.size() == n);
  for (std::size_t k = 0; k < n; ++k) {
    const inbetween::Transform& t = pose[joints.empty() ? k : joints[k]];
    translation_min_[k] = glm::min(translation_min_[k], t.translation);
    translation_max_[k] = glm::max(translation_max_[k], t.translation);
    scale_min_[k] = glm::min(scale_min_[k], t.scale);
    scale_max_[k] = glm::max(scale_max_[k], t.scale);
    if (empty_) {
      first_rotation_[k] = t.rotation;
    } else if (!(t.rotation.x == first_rotation_[k].x && t.rotation.y == first_rotation_[k].y &&
                 t.rotation.z == first_rotation_[k].z && t.rotation.w == first_rotation_[k].w)) {
      rotation_constant_[k] = 0;
    }
  }
  empty_ = false;
}

CompactScheme CompactRangeBuilder::build() const {
  const auto range = [this](glm::vec3 lo, glm::vec3 hi) {
    AxisRange r;
    if (empty_) return r;
    r.min = lo;
    for (int a = 0; a < 3; ++a) {
      float extent = hi[a] - lo[a];
      // The float difference may round down, leaving the largest value just outside the range.
      while (extent > 0.0f && lo[a] + extent < hi[a]) {
        extent = std::nextafter(extent, std::numeric_limits<float>::infinity());
      }
      r.extent[a] = extent;
    }
    return r;
  };
  CompactScheme scheme;
  const std::size_t n = translation_min_.size();
  scheme.translation.resize(n);
  scheme.scale.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    scheme.translation[k] = range(translation_min_[k], translation_max_[k]);
    scheme.scale[k] = range(scale_min_[k], scale_max_[k]);
  }
  if (!empty_ && std::find(rotation_constant_.begin(), rotation_constant_.end(), std::uint8_t(1)) !=
                     rotation_constant_.end()) {
    scheme.rotation_fixed = rotation_constant_;
    scheme.rotation_value = first_rotation_;
  }
  return scheme;
}

void widen_ranges(CompactScheme& scheme, float relative, float absolute) {
  assert(relative >= 0.0f && absolute >= 0.0f);
  for (std::vector<AxisRange>* ranges : {&scheme.translation, &scheme.scale}) {
    for (AxisRange& r : *ranges) {
      for (int a = 0; a < 3; ++a) {
        if (r.extent[a] == 0.0f) continue;
        const float margin = r.extent[a] * relative + absolute;
        r.min[a] -= margin;
        r.extent[a] += 2.0f * margin;
      }
    }
  }
}

CompactScheme select_frame_joints(const CompactScheme& scheme,
                                  std::span<const std::uint32_t> joints) {
  CompactScheme out;
  out.rotation_bits = scheme.rotation_bits;
  out.translation_bits = scheme.translation_bits;
  out.scale_bits = scheme.scale_bits;
  out.key_interval = scheme.key_interval;
  bool any_fixed = false;
  for (const std::uint32_t j : joints) {
    assert(j < scheme.joint_count());
    out.translation.push_back(scheme.translation[j]);
    out.scale.push_back(scheme.scale[j]);
    any_fixed |= scheme.is_fixed(j);
  }
  if (any_fixed) {
    for (const std::uint32_t j : joints) {
      out.rotation_fixed.push_back(scheme.rotation_fixed[j]);
      out.rotation_value.push_back(scheme.rotation_value[j]);
    }
  }
  return out;
}

void quantize_pose(const CompactScheme& scheme, std::span<const inbetween::Transform> pose,
                   std::span<const std::uint32_t> joints, std::span<QuantizedJoint> out) {
  assert(out.size() == scheme.joint_count());
  assert(joints.empty() ? pose.size() == out.size() : joints.size() == out.size());
  const std::uint32_t rotation_max = max_value(scheme.rotation_bits);
  for (std::size_t k = 0; k < out.size(); ++k) {
    const inbetween::Transform& t = pose[joints.empty() ? k : joints[k]];
    QuantizedJoint& q = out[k];
    q.largest = 0;
    q.rotation[0] = q.rotation[1] = q.rotation[2] = 0;
    for (int a = 0; a < 3; ++a) {
      const AxisRange& tr = scheme.translation[k];
      const AxisRange& sr = scheme.scale[k];
      q.translation[a] =
          quantize_axis(t.translation[a], tr.min[a], tr.extent[a], scheme.translation_bits);
      q.scale[a] = quantize_axis(t.scale[a], sr.min[a], sr.extent[a], scheme.scale_bits);
    }
    if (scheme.is_fixed(k)) continue;
    double c[4] = {t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w};
    const double norm = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3]);
    if (!(norm > 0.0) || !std::isfinite(norm)) {
      c[0] = c[1] = c[2] = 0.0;
      c[3] = 1.0;
    } else {
      for (double& v : c) v /= norm;
    }
    int largest = 0;
    for (int i = 1; i < 4; ++i) {
      if (std::fabs(c[i]) > std::fabs(c[largest])) largest = i;
    }
    const double sign = c[largest] < 0.0 ? -1.0 : 1.0;
    q.largest = std::uint8_t(largest);
    for (int i = 0, j = 0; i < 4; ++i) {
      if (i == largest) continue;
      q.rotation[j++] = std::uint16_t(std::min(
          rotation_max, quantize_unit((sign * c[i] * kSqrt2 + 1.0) * 0.5, scheme.rotation_bits)));
    }
  }
}

void dequantize_pose(const CompactScheme& scheme, std::span<const QuantizedJoint> quantized,
                     std::span<inbetween::Transform> out) {
  assert(out.size() == quantized.size() && quantized.size() == scheme.joint_count());
  const double rotation_max = double(max_value(scheme.rotation_bits));
  for (std::size_t k = 0; k < quantized.size(); ++k) {
    const QuantizedJoint& q = quantized[k];
    // schema/README.md gives these formulas; every decoder evaluates them in this order.
    double r[3];
    for (int i = 0; i < 3; ++i) r[i] = (double(q.rotation[i]) / rotation_max * 2.0 - 1.0) / kSqrt2;
    const double sum = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    const double largest = std::sqrt(std::max(0.0, 1.0 - sum));
    const double norm = std::sqrt(sum + largest * largest);
    double c[4];
    for (int i = 0, j = 0; i < 4; ++i) c[i] = i == q.largest ? largest : r[j++];
    inbetween::Transform& t = out[k];
    t.rotation = scheme.is_fixed(k) ? scheme.rotation_value[k]
                                    : glm::quat(float(c[3] / norm), float(c[0] / norm),
                                                float(c[1] / norm), float(c[2] / norm));
    for (int a = 0; a < 3; ++a) {
      const AxisRange& tr = scheme.translation[k];
      const AxisRange& sr = scheme.scale[k];
      t.translation[a] =
          dequantize_axis(q.translation[a], tr.min[a], tr.extent[a], scheme.translation_bits);
      t.scale[a] = dequantize_axis(q.scale[a], sr.min[a], sr.extent[a], scheme.scale_bits);
    }
  }
}

std::size_t compact_stream_bytes(const CompactScheme& scheme, std::span<const QuantizedJoint> pose,
                                 std::span<const QuantizedJoint> base) {
  BitCounter counter;
  put_joints(counter, scheme, pose, base);
  return (counter.bits() + 7) / 8;
}

void encode_compact_pose_frame(flatbuffers::FlatBufferBuilder& b, const FrameHeader& h,
                               const CompactScheme& scheme, std::span<const QuantizedJoint> pose,
                               std::span<const float> floats, const CompactBase& base,
                               HeaderFields fields) {
  assert(pose.size() == scheme.joint_count());
  const std::size_t bytes = compact_stream_bytes(scheme, pose, base.pose);
  std::uint8_t* out = nullptr;
  const auto stream = b.CreateUninitializedVector<std::uint8_t>(bytes, &out);
  BitWriter writer(out);
  put_joints(writer, scheme, pose, base.pose);
  writer.finish();
  flatbuffers::Offset<flatbuffers::Vector<float>> float_vector;
  if (!floats.empty()) float_vector = b.CreateVector(floats.data(), floats.size());
  const auto events = write_frame_events(b, h);
  PoseFrameBuilder frame(b);
  add_frame_scalars(b, frame, h, fields);
  add_frame_extras(frame, h, events);
  if (!base.pose.empty()) frame.add_compact_base(base.sequence);
  frame.add_compact(stream);
  frame.add_floats(float_vector);
  add_frame_subscription_id(b, frame, h, fields);
  finish_envelope(b, 0, frame.Finish());
}

flatbuffers::Offset<CompactLayout> write_compact_layout(flatbuffers::FlatBufferBuilder& b,
                                                        const CompactScheme& scheme) {
  // CreateVectorOfStructs, not CreateUninitializedVectorOfStructs: FlatBuffers 2.0.8's
  // uninitialised vector aligns to the struct's size (12 for Vec3), which is not a power of two,
  // so the finished buffer could end 4 bytes off the 8-byte alignment its doubles need.
  std::vector<Vec3> scratch(scheme.joint_count());
  const auto vectors = [&](std::span<const AxisRange> ranges, bool extents) {
    scratch.resize(ranges.size());
    for (std::size_t k = 0; k < ranges.size(); ++k) {
      const glm::vec3& x = extents ? ranges[k].extent : ranges[k].min;
      scratch[k] = Vec3(x.x, x.y, x.z);
    }
    return b.CreateVectorOfStructs(scratch.data(), scratch.size());
  };
  const auto t_min = vectors(scheme.translation, false);
  const auto t_extent = vectors(scheme.translation, true);
  const auto s_min = vectors(scheme.scale, false);
  const auto s_extent = vectors(scheme.scale, true);
  flatbuffers::Offset<flatbuffers::Vector<std::uint8_t>> fixed;
  flatbuffers::Offset<flatbuffers::Vector<const Quat*>> values;
  if (!scheme.rotation_fixed.empty()) {
    assert(scheme.rotation_fixed.size() == scheme.joint_count() &&
           scheme.rotation_value.size() == scheme.joint_count());
    fixed = b.CreateVector(scheme.rotation_fixed);
    std::vector<Quat> quats;
    quats.reserve(scheme.rotation_value.size());
    for (const glm::quat& q : scheme.rotation_value) quats.emplace_back(q.x, q.y, q.z, q.w);
    values = b.CreateVectorOfStructs(quats.data(), quats.size());
  }
  return CreateCompactLayout(b, std::uint8_t(scheme.rotation_bits),
                             std::uint8_t(scheme.translation_bits), std::uint8_t(scheme.scale_bits),
                             t_min, t_extent, s_min, s_extent, scheme.key_interval, fixed, values);
}

Result<CompactScheme> read_compact_scheme(const CompactLayout* layout, std::size_t frame_joints) {
  if (layout == nullptr)
    return make_error("a Compact subscription's Subscribed has no compact layout");
  CompactScheme scheme;
  scheme.rotation_bits = layout->rotation_bits();
  scheme.translation_bits = layout->translation_bits();
  scheme.scale_bits = layout->scale_bits();
  scheme.key_interval = layout->key_interval();
  if (scheme.rotation_bits < kMinRotationBits || scheme.rotation_bits > kMaxRotationBits) {
    return make_error("compact layout: rotation_bits ", scheme.rotation_bits, " is outside ",
                      kMinRotationBits, "..", kMaxRotationBits);
  }
  for (const auto& [name, bits] : {std::pair{"translation_bits", scheme.translation_bits},
                                   std::pair{"scale_bits", scheme.scale_bits}}) {
    if (bits < kMinAxisBits || bits > kMaxAxisBits) {
      return make_error("compact layout: ", name, " ", bits, " is outside ", kMinAxisBits, "..",
                        kMaxAxisBits);
    }
  }
  const std::pair<const char*, const flatbuffers::Vector<const Vec3*>*> vectors[] = {
      {"translation_min", layout->translation_min()},
      {"translation_extent", layout->translation_extent()},
      {"scale_min", layout->scale_min()},
      {"scale_extent", layout->scale_extent()}};
  for (const auto& [name, v] : vectors) {
    const std::size_t size = v == nullptr ? 0 : v->size();
    if (size != frame_joints) {
      return make_error("compact layout: ", name, " has ", size, " entries for ", frame_joints,
                        " frame joints");
    }
  }
  const auto* fixed = layout->rotation_fixed();
  const auto* values = layout->rotation_value();
  if (fixed != nullptr || values != nullptr) {
    const std::size_t fixed_size = fixed == nullptr ? 0 : fixed->size();
    const std::size_t values_size = values == nullptr ? 0 : values->size();
    if (fixed_size != frame_joints || values_size != frame_joints) {
      return make_error("compact layout: rotation_fixed and rotation_value have ", fixed_size,
                        " and ", values_size, " entries for ", frame_joints, " frame joints");
    }
    for (std::size_t k = 0; k < frame_joints; ++k) {
      const Quat& q = *values->Get(flatbuffers::uoffset_t(k));
      const bool is_fixed = fixed->Get(flatbuffers::uoffset_t(k)) != 0;
      if (is_fixed && !(std::isfinite(q.x()) && std::isfinite(q.y()) && std::isfinite(q.z()) &&
                        std::isfinite(q.w()))) {
        return make_error("compact layout: frame joint ", k, "'s fixed rotation is not finite");
      }
      scheme.rotation_fixed.push_back(is_fixed ? 1 : 0);
      scheme.rotation_value.emplace_back(q.w(), q.x(), q.y(), q.z());
    }
  }
  scheme.translation.resize(frame_joints);
  scheme.scale.resize(frame_joints);
  for (std::size_t k = 0; k < frame_joints; ++k) {
    const auto read = [k](const flatbuffers::Vector<const Vec3*>* v) {
      const Vec3& x = *v->Get(flatbuffers::uoffset_t(k));
      return glm::vec3(x.x(), x.y(), x.z());
    };
    scheme.translation[k] = {read(layout->translation_min()), read(layout->translation_extent())};
    scheme.scale[k] = {read(layout->scale_min()), read(layout->scale_extent())};
    for (const AxisRange* r : {&scheme.translation[k], &scheme.scale[k]}) {
      for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(r->min[a]) || !std::isfinite(r->extent[a]) || r->extent[a] < 0.0f) {
          return make_error("compact layout: frame joint ", k,
                            " has a range that is not finite "
                            "or has a negative extent");
        }
      }
    }
  }
  return scheme;
}

namespace {

// Reads one joint's sent axes, absolute (key frames and whole rotations).
bool get_axes(BitReader& in, std::uint32_t* values, const bool active[3], int bits) {
  for (int a = 0; a < 3; ++a) {
    values[a] = 0;
    if (active[a] && !in.get(bits, &values[a])) return false;
  }
  return true;
}

Status truncated(std::size_t k) {
  return make_error("compact frame: the bit stream ends inside frame joint ", k);
}

Status get_axes_delta(BitReader& in, std::uint32_t* values, const std::uint32_t* base,
                      const bool active[3], int bits, std::size_t k, const char* what) {
  std::uint32_t changed = 0;
  if (!in.get(1, &changed)) return truncated(k);
  for (int a = 0; a < 3; ++a) values[a] = base[a];
  if (!changed) return {};
  std::uint32_t width = 0;
  if (!in.get(kAxisWidthBits, &width)) return truncated(k);
  for (int a = 0; a < 3; ++a) {
    if (!active[a]) continue;
    std::uint32_t z = 0;
    if (!in.get(int(width) + 1, &z)) return truncated(k);
    const std::int64_t v = std::int64_t(base[a]) + unzigzag(z);
    if (v < 0 || v > std::int64_t(max_value(bits))) {
      return make_error("compact frame: frame joint ", k, "'s ", what,
                        " delta leaves the range of its ", bits, "-bit integers");
    }
    values[a] = std::uint32_t(v);
  }
  return {};
}

}  // namespace

Status decode_compact_joints(const CompactScheme& scheme, std::span<const std::uint8_t> bits,
                             std::span<const QuantizedJoint> base, std::span<QuantizedJoint> out) {
  const std::size_t n = scheme.joint_count();
  if (out.size() != n || scheme.scale.size() != n) {
    return make_error("compact frame: ", out.size(), " joints to decode for a layout of ", n);
  }
  if (!scheme.rotation_fixed.empty() &&
      (scheme.rotation_fixed.size() != n || scheme.rotation_value.size() != n)) {
    return make_error("compact frame: the layout's fixed rotations are not one per joint");
  }
  const bool delta = !base.empty();
  if (delta && base.size() != n) {
    return make_error("compact frame: the delta base has ", base.size(), " joints, the layout ", n);
  }
  BitReader in(bits);
  const auto get_rotation = [&](QuantizedJoint& q) {
    std::uint32_t largest = 0;
    if (!in.get(2, &largest)) return false;
    q.largest = std::uint8_t(largest);
    for (int i = 0; i < 3; ++i) {
      std::uint32_t v = 0;
      if (!in.get(scheme.rotation_bits, &v)) return false;
      q.rotation[i] = std::uint16_t(v);
    }
    return true;
  };
  for (std::size_t k = 0; k < n; ++k) {
    QuantizedJoint& q = out[k];
    bool t_active[3], s_active[3];
    const int t_count = active_axes(scheme.translation[k], t_active);
    const int s_count = active_axes(scheme.scale[k], s_active);
    const bool fixed = scheme.is_fixed(k);
    if (fixed) {
      q.largest = 0;
      q.rotation[0] = q.rotation[1] = q.rotation[2] = 0;
    }
    if (!delta) {
      if ((!fixed && !get_rotation(q)) ||
          !get_axes(in, q.translation, t_active, scheme.translation_bits) ||
          !get_axes(in, q.scale, s_active, scheme.scale_bits)) {
        return truncated(k);
      }
      continue;
    }
    const QuantizedJoint& b = base[k];
    std::uint32_t changed = 0, whole = 0;
    if (fixed) {
      // No rotation field.
    } else if (!in.get(1, &changed)) {
      return truncated(k);
    } else if (!changed) {
      q.largest = b.largest;
      for (int i = 0; i < 3; ++i) q.rotation[i] = b.rotation[i];
    } else {
      if (!in.get(1, &whole)) return truncated(k);
      if (whole) {
        if (!get_rotation(q)) return truncated(k);
      } else {
        std::uint32_t width = 0;
        if (!in.get(kRotationWidthBits, &width)) return truncated(k);
        q.largest = b.largest;
        for (int i = 0; i < 3; ++i) {
          std::uint32_t z = 0;
          if (!in.get(int(width) + 1, &z)) return truncated(k);
          const std::int64_t v = std::int64_t(b.rotation[i]) + unzigzag(z);
          if (v < 0 || v > std::int64_t(max_value(scheme.rotation_bits))) {
            return make_error("compact frame: frame joint ", k,
                              "'s rotation delta leaves the range of its ", scheme.rotation_bits,
                              "-bit integers");
          }
          q.rotation[i] = std::uint16_t(v);
        }
      }
    }
    for (int a = 0; a < 3; ++a) {
      q.translation[a] = t_count > 0 ? 0 : b.translation[a];
      q.scale[a] = s_count > 0 ? 0 : b.scale[a];
    }
    if (t_count > 0) {
      if (Status s = get_axes_delta(in, q.translation, b.translation, t_active,
                                    scheme.translation_bits, k, "translation");
          !s) {
        return s;
      }
    }
    if (s_count > 0) {
      if (Status s = get_axes_delta(in, q.scale, b.scale, s_active, scheme.scale_bits, k, "scale");
          !s) {
        return s;
      }
    }
  }
  const std::size_t used = in.position();
  if ((used + 7) / 8 != bits.size()) {
    return make_error("compact frame: the bit stream has ", bits.size(), " bytes, its ", n,
                      " joints take ", (used + 7) / 8);
  }
  if (used % 8 != 0 && (bits.back() >> (used % 8)) != 0) {
    return make_error("compact frame: the padding bits after the last joint are not zero");
  }
  return {};
}

Status CompactHistory::decode(const CompactScheme& scheme, const PoseFrame& f,
                              std::span<inbetween::Transform> out) {
  if (f.compact() == nullptr) {
    return make_error("frame ", f.sequence(), " of Compact subscription ", f.subscription_id(),
                      " has no compact joints");
  }
  std::span<const QuantizedJoint> base;
  if (const auto base_sequence = f.compact_base()) {
    const auto it = std::find_if(kept_.begin(), kept_.end(),
                                 [&](const Kept& k) { return k.sequence == *base_sequence; });
    if (it == kept_.end()) {
      return make_error("frame ", f.sequence(), " of subscription ", f.subscription_id(),
                        " is a delta against frame ", *base_sequence,
                        ", which this receiver does not keep (it keeps the latest ",
                        kCompactBaseWindow, ")");
    }
    base = it->joints;
  }
  Kept decoded{f.sequence(), std::vector<QuantizedJoint>(scheme.joint_count())};
  if (Status s = decode_compact_joints(
          scheme, std::span<const std::uint8_t>(f.compact()->data(), f.compact()->size()), base,
          decoded.joints);
      !s) {
    return make_error("frame ", f.sequence(), " of subscription ", f.subscription_id(), ": ",
                      s.error().message);
  }
  if (out.size() != scheme.joint_count()) {
    return make_error("frame ", f.sequence(), ": ", out.size(), " transforms to fill for ",
                      scheme.joint_count(), " joints");
  }
  dequantize_pose(scheme, decoded.joints, out);
  if (kept_.size() >= kCompactBaseWindow) kept_.pop_front();
  kept_.push_back(std::move(decoded));
  return {};
}

}  // namespace inbetween::protocol
