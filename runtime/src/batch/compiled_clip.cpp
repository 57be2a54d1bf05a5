#include "inbetween/batch/compiled_clip.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <tuple>

#include "layout.h"

namespace inbetween::batch {

namespace detail {

namespace {

// One lane of the layout, before it has a place in a block.
struct LaneSource {
  const Track* track = nullptr;
  int component = 0;  // kScalar lanes: the component of the track's float array
  LaneKind kind = LaneKind::kVec3;
  Interpolation interpolation = Interpolation::kStep;
  std::int32_t out_index = 0;
  int time_id = 0;  // identical key-time arrays share an id
};

int rows_of(LaneKind kind, Interpolation interpolation) {
  const int c = components_of(kind);
  return interpolation == Interpolation::kCubic ? 3 * c : c;
}

bool flips_keys(LaneKind kind, Interpolation interpolation) {
  // The reference negates the second key of a pair whose dot product is negative for SLERP and
  // nlerp only; its cubic rotations blend the keys as stored, so they must stay as stored.
  return kind == LaneKind::kQuat &&
         (interpolation == Interpolation::kLinear || interpolation == Interpolation::kNlerp);
}

// Rotation key k of track as the reference evaluator reads it: its double-precision normalisation.
void normalised_key(const Track& track, std::size_t k, double* q) {
  const std::span<const float> v = track.value(k);
  for (int i = 0; i < 4; ++i) q[i] = v[std::size_t(i)];
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int i = 0; i < 4; ++i) q[i] /= norm;
}

// Per key of a rotation track: whether the stored key is negated so that consecutive stored keys
// have a non-negative dot product. The sign test must be the reference evaluator's to the bit
// (reference_evaluator.cpp): it reads each key as its double-precision normalisation and negates
// the second key of a pair when their dot product is below zero. For keys 180° apart that dot is
// zero up to rounding, and deciding it any other way would pick the other arc; so this repeats
// the same operations in the same order.
std::vector<bool> hemisphere_flips(const Track& track) {
  const std::size_t n = track.key_count();
  std::vector<bool> flipped(n, false);
  double a[4], b[4];
  if (n > 0) normalised_key(track, 0, b);
  for (std::size_t k = 0; k + 1 < n; ++k) {
    std::copy(b, b + 4, a);
    normalised_key(track, k + 1, b);
    double dot = 0.0;
    for (int i = 0; i < 4; ++i) dot += a[i] * b[i];
    flipped[k + 1] = flipped[k] != (dot < 0.0);
  }
  return flipped;
}

// The floats of lane source `lane` at key k (clamped to its last key), row by row, into out.
// negate: the key is stored negated, with the flag in the lowest mantissa bit of w (layout.h).
void lane_key_rows(const LaneSource& lane, std::size_t k, bool flip, bool negate, float* out) {
  const Track& track = *lane.track;
  const std::size_t n = track.key_count();
  k = std::min(k, n - 1);
  const int c = track.components();
  const int lane_c = components_of(lane.kind);
  const int first = lane.kind == LaneKind::kScalar ? lane.component : 0;
  const std::span<const float> times = track.times();
  const std::span<const float> values = track.values();
  for (int r = 0; r < lane_c; ++r) {
    const float v = values[k * c + first + r];
    out[r] = negate ? -v : v;
  }
  if (flip) {
    const std::uint32_t w = (std::bit_cast<std::uint32_t>(out[3]) & ~1u) | (negate ? 1u : 0u);
    out[3] = std::bit_cast<float>(w);
  }
  if (lane.interpolation != Interpolation::kCubic) return;
  const std::span<const float> in = track.in_tangents();
  const std::span<const float> outs = track.out_tangents();
  // M0 starts the segment after key k; M1 ends the segment before it. The products are what the
  // reference forms (Δt · tangent), rounded to float once.
  const double dt_after = k + 1 < n ? double(times[k + 1]) - times[k] : 0.0;
  const double dt_before = k > 0 ? double(times[k]) - times[k - 1] : 0.0;
  for (int r = 0; r < lane_c; ++r) {
    out[lane_c + r] = static_cast<float>(dt_after * outs[k * c + first + r]);
    out[2 * lane_c + r] = static_cast<float>(dt_before * in[k * c + first + r]);
  }
}

// Whether a vec3 or rotation track samples to one value at every time: every key's value is the
// first key's (bit for bit) and, for cubic tracks, every tangent is zero.
bool is_constant(const Track& track) {
  const std::span<const float> values = track.values();
  const std::size_t c = std::size_t(track.components());
  for (std::size_t i = c; i < values.size(); ++i) {
    if (values[i] != values[i % c]) return false;
  }
  if (track.interpolation() == Interpolation::kCubic) {
    for (const float t : track.in_tangents()) {
      if (t != 0.0f) return false;
    }
    for (const float t : track.out_tangents()) {
      if (t != 0.0f) return false;
    }
  }
  return true;
}

// What the reference evaluator gives at any time for a constant track: the key, and for rotations
// the key normalised in double precision as it reads every rotation key.
void constant_value(const Track& track, float* out) {
  const std::span<const float> v = track.values();
  if (track.type() != ValueType::kQuat) {
    std::copy_n(v.begin(), 3, out);
    return;
  }
  const double norm = std::sqrt(double(v[0]) * v[0] + double(v[1]) * v[1] + double(v[2]) * v[2] +
                                double(v[3]) * v[3]);
  for (int i = 0; i < 4; ++i) out[i] = static_cast<float>(v[std::size_t(i)] / norm);
}

// CompileOptions::static_tolerance: whether a step or linear vec3 track's keys all lie within
// `tolerance` (relative above magnitude 1) of the midpoint of each component's range, and if so
// that midpoint in `mid`. Step and linear samples never leave the keys' range, so holding the
// midpoint is within the tolerance at every time.
bool is_nearly_constant(const Track& track, float tolerance, float* mid) {
  if (!(tolerance > 0.0f) || track.type() != ValueType::kVec3 ||
      track.interpolation() == Interpolation::kCubic) {
    return false;
  }
  const std::span<const float> values = track.values();
  float m3[3];
  for (std::size_t c = 0; c < 3; ++c) {
    double lo = values[c], hi = values[c];
    for (std::size_t i = 3 + c; i < values.size(); i += 3) {
      lo = std::min(lo, double(values[i]));
      hi = std::max(hi, double(values[i]));
    }
    const float m = static_cast<float>(0.5 * (lo + hi));
    const double reach = std::max(double(m) - lo, hi - double(m));
    if (!(reach <= double(tolerance) * std::max(1.0, std::abs(double(m))))) return false;
    m3[c] = m;
  }
  std::copy_n(m3, 3, mid);
  return true;
}

// Whether a vec3 or rotation track is held rather than sampled (bit for bit constant, or nearly
// constant within CompileOptions::static_tolerance), and if so the value it is held at in out.
bool held_value(const Track& track, float static_tolerance, float* out) {
  if (is_constant(track)) {
    constant_value(track, out);
    return true;
  }
  return is_nearly_constant(track, static_tolerance, out);
}

// What CompileOptions::quantize applies to (layout.h): step and linear vec3 tracks; step, linear
// and nlerp rotations, whose components lie in [−1, 1].
bool quantizable(LaneKind kind, Interpolation interpolation) {
  if (kind == LaneKind::kScalar || interpolation == Interpolation::kCubic) return false;
  return kind == LaneKind::kQuat || interpolation != Interpolation::kNlerp;
}

// Float rotation blocks on a grid that SLERP may blend store each segment's θ² (Block::angles).
bool stores_slerp_angles(const Block& b) {
  return b.time_source == TimeSource::kGrid && !b.quantized && b.kind == LaneKind::kQuat &&
         b.interpolation == Interpolation::kLinear;
}

// θ² of the segment from key k to key k + 1 of a rotation track, θ being half the rotation
// between them, as the reference evaluator computes it: the keys' double-precision
// normalisations, the second negated when their dot product is negative, and θ from atan2 of the
// chord and the sum.
float slerp_angle_squared(const Track& track, std::size_t k) {
  double a[4], b[4];
  normalised_key(track, k, a);
  normalised_key(track, k + 1, b);
  double dot = 0.0;
  for (int i = 0; i < 4; ++i) dot += a[i] * b[i];
  const double sign = dot < 0.0 ? -1.0 : 1.0;
  double diff2 = 0.0, sum2 = 0.0;
  for (int i = 0; i < 4; ++i) {
    diff2 += (sign * b[i] - a[i]) * (sign * b[i] - a[i]);
    sum2 += (sign * b[i] + a[i]) * (sign * b[i] + a[i]);
  }
  const double theta = 2.0 * std::atan2(std::sqrt(diff2), std::sqrt(sum2));
  return static_cast<float>(theta * theta);
}

// Values from one lane of a grid block's key row to the same lane of the next row: 1 or 2 for the
// smallest blocks, else the lane count rounded up to a multiple of 4 (a 128-bit group), so that
// an 11-track block pads one lane, not five. Kernel groups load whole vectors whatever the stride.
std::size_t grid_lane_stride(std::size_t lanes) {
  return lanes <= 2 ? std::bit_ceil(lanes) : (lanes + 3) / 4 * 4;
}

bool is_uniform(const std::vector<float>& times, double& step) {
  const std::size_t n = times.size();
  if (n < 2) return false;
  step = (double(times.back()) - times.front()) / double(n - 1);
  // A quarter step of slack: the computed index is then off by at most one key, and the exact
  // comparisons against the stored times that follow fix it.
  for (std::size_t k = 0; k < n; ++k) {
    const double ideal = times.front() + double(k) * step;
    if (std::abs(times[k] - ideal) > 0.25 * step) return false;
  }
  return step > 0.0;
}

std::atomic<std::uint64_t> next_clip_id{1};

}  // namespace

namespace {

// A lane with the block it will be in, before the block has its keys.
struct PendingBlock {
  Block block;
  std::vector<std::size_t> members;  // indices into LayoutBuilder::lanes_, lane order
};

// Builds a ClipLayout from a Clip and its Skeleton, one phase per function, in the order build()
// calls them. Each phase reads what the earlier ones left in the builder's members.
class LayoutBuilder {
 public:
  LayoutBuilder(const Clip& clip, const Skeleton& skeleton, const CompileOptions& options)
      : clip_(clip), skeleton_(skeleton), options_(options) {}

  Result<std::unique_ptr<ClipLayout>> build() {
    if (Status s = describe_clip(); !s) return s.error();
    if (Status s = collect_lanes(); !s) return s.error();
    choose_time_sources();
    make_blocks();
    order_blocks_by_tile();
    allocate_arena();
    fill_keys();
    link_runs();
    collect_rest();
    count_storage();
    return std::move(layout_);
  }

 private:
  // Phase 1: the layout's header (name, sizes, time line, id), after the size limits, and the rest
  // pose as floats.
  Status describe_clip() {
    joints_ = skeleton_.joint_count();
    if (joints_ > std::size_t(std::numeric_limits<std::int32_t>::max() / kTransformFloats)) {
      return make_error("clip '", clip_.name(), "': the skeleton has too many joints (", joints_,
                        ")");
    }
    if (clip_.float_count() > std::size_t(std::numeric_limits<std::int32_t>::max())) {
      return make_error("clip '", clip_.name(), "': too many float outputs");
    }
    layout_->name = clip_.name();
    layout_->joint_count = joints_;
    layout_->float_count = clip_.float_count();
    layout_->time_line = TimeLine::of(clip_.start_time(), clip_.duration());
    layout_->id = next_clip_id.fetch_add(1, std::memory_order_relaxed);
    const std::span<const Transform> rest = skeleton_.rest_pose();
    rest_floats_.resize(joints_ * kTransformFloats);
    for (std::size_t j = 0; j < joints_; ++j) {
      const Transform& t = rest[j];
      float* f = rest_floats_.data() + j * kTransformFloats;
      f[0] = t.translation.x, f[1] = t.translation.y, f[2] = t.translation.z;
      f[3] = t.rotation.x, f[4] = t.rotation.y, f[5] = t.rotation.z, f[6] = t.rotation.w;
      f[7] = t.scale.x, f[8] = t.scale.y, f[9] = t.scale.z;
    }
    return {};
  }

  // Phase 2: a lane per vec3 or quaternion track and per component of a float array, identical
  // key-time arrays numbered, and the Transform floats that some lane writes. A vec3 or rotation
  // track that never changes (glTF exporters write many), or a translation or scale whose keys
  // differ only by rounding noise (CompileOptions::static_tolerance), gets no lane: its value goes
  // into the rest floats, written with the rest pose.
  Status collect_lanes() {
    animated_.assign(joints_ * kTransformFloats, false);
    constexpr std::size_t kMaxKeys = std::size_t(1) << 24;
    const std::span<const Channel> channels = clip_.channels();
    for (std::size_t i = 0; i < channels.size(); ++i) {
      const Channel& channel = channels[i];
      const Track& track = channel.track;
      const std::int32_t joint = channel.target.joint;
      if (joint < 0 || std::size_t(joint) >= joints_) {
        return make_error("clip '", clip_.name(), "' channel ", i, ": joint ", joint,
                          " is not in the skeleton of ", joints_, " joints");
      }
      if (track.key_count() == 0 || track.key_count() > kMaxKeys) {
        return make_error("clip '", clip_.name(), "' channel ", i, ": ", track.key_count(),
                          " keys (1 to 2^24 supported)");
      }
      const std::vector<float> times(track.times().begin(), track.times().end());
      const int time_id =
          time_ids_.emplace(times, static_cast<int>(time_ids_.size())).first->second;
      LaneSource lane;
      lane.track = &track;
      lane.interpolation = track.interpolation();
      lane.time_id = time_id;
      int field = -1;
      switch (channel.target.path) {
        case TargetPath::kTranslation:
          field = kTranslationOffset;
          lane.kind = LaneKind::kVec3;
          break;
        case TargetPath::kScale:
          field = kScaleOffset;
          lane.kind = LaneKind::kVec3;
          break;
        case TargetPath::kRotation:
          field = kRotationOffset;
          lane.kind = LaneKind::kQuat;
          break;
        case TargetPath::kWeights:
        case TargetPath::kProperty:
          lane.kind = LaneKind::kScalar;
          break;
      }
      const bool fits = lane.kind == LaneKind::kScalar ? track.type() == ValueType::kFloat
                        : lane.kind == LaneKind::kQuat ? track.type() == ValueType::kQuat
                                                       : track.type() == ValueType::kVec3;
      if (!fits) {
        return make_error("clip '", clip_.name(), "' channel ", i, ": a ", to_string(track.type()),
                          " track cannot drive ", to_string(channel.target.path));
      }
      if (lane.kind == LaneKind::kScalar) {
        for (int c = 0; c < track.components(); ++c) {
          lane.component = c;
          lane.out_index = channel.float_offset + c;
          lanes_.push_back(lane);
        }
      } else if (held_value(track, options_.static_tolerance,
                            rest_floats_.data() + joint * kTransformFloats + field)) {
        constant_floats_ += std::size_t(components_of(lane.kind));
      } else {
        lane.out_index = joint * kTransformFloats + field;
        for (int c = 0; c < components_of(lane.kind); ++c) {
          animated_[std::size_t(lane.out_index + c)] = true;
        }
        lanes_.push_back(lane);
      }
    }
    return {};
  }

  // Phase 3: lanes grouped by (key times, kind, interpolation); groups of at least
  // min_grid_tracks lanes share a time grid, and so do smaller
  // groups whose key times are a grid already (its segment is computed once a call anyway, and a
  // per-lane cursor costs more). The other lanes get per-lane cursors.
  void choose_time_sources() {
    using GroupKey = std::tuple<int, LaneKind, Interpolation>;
    std::map<GroupKey, std::vector<std::size_t>> grid_groups;
    for (std::size_t i = 0; i < lanes_.size(); ++i) {
      grid_groups[{lanes_[i].time_id, lanes_[i].kind, lanes_[i].interpolation}].push_back(i);
    }
    const std::size_t min_grid = std::size_t(std::clamp(options_.min_grid_tracks, 1, kLanes));
    std::map<int, int> grid_of_time;  // time id → grid index
    std::vector<const std::vector<float>*> times_of_id(time_ids_.size());
    for (const auto& [times, id] : time_ids_) times_of_id[std::size_t(id)] = &times;
    for (const auto& [key, members] : grid_groups) {
      const int time_id = std::get<0>(key);
      if (members.size() < min_grid || grid_of_time.count(time_id)) continue;
      grid_of_time.emplace(time_id, static_cast<int>(layout_->grids.size()));
      layout_->grids.push_back(make_grid(*times_of_id[std::size_t(time_id)]));
    }
    for (auto& [key, members] : grid_groups) {
      const auto [time_id, kind, interpolation] = key;
      const auto grid = grid_of_time.find(time_id);
      if (grid == grid_of_time.end()) {
        auto& list = free_groups_[{kind, interpolation}];
        list.insert(list.end(), members.begin(), members.end());
        continue;
      }
      grid_lane_lists_.emplace_back(grid->second, members);
    }
    std::stable_sort(grid_lane_lists_.begin(), grid_lane_lists_.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
  }

  static Grid make_grid(const std::vector<float>& times) {
    Grid grid;
    grid.times = times;
    double step = 0.0;
    grid.uniform = is_uniform(grid.times, step);
    grid.start_s = grid.times.front();
    grid.inv_step = grid.uniform ? 1.0 / step : 0.0;
    return grid;
  }

  // Within a group, translations before scales (their field offset in the Transform), then by
  // joint: a block of consecutive joints' translations writes at a fixed stride (Block::strided).
  std::pair<std::int32_t, std::int32_t> output_order(std::size_t i) const {
    const LaneSource& lane = lanes_[i];
    const std::int32_t field =
        lane.kind == LaneKind::kScalar ? 0 : lane.out_index % kTransformFloats;
    return std::make_pair(field, lane.out_index);
  }

  // Phase 4: blocks of up to kLanes lanes: in output order within a grid group (stores then walk
  // memory forward), by key count then output order in free groups (so lanes of a block pad
  // little).
  void make_blocks() {
    for (auto& [grid, members] : grid_lane_lists_) {
      if (lanes_[members.front()].interpolation == Interpolation::kCubic) {
        layout_->grids[std::size_t(grid)].cubic = true;
      }
      std::sort(members.begin(), members.end(),
                [&](std::size_t a, std::size_t b) { return output_order(a) < output_order(b); });
      add_blocks(members, TimeSource::kGrid, grid);
    }
    for (auto& [key, members] : free_groups_) {
      std::sort(members.begin(), members.end(), [&](std::size_t a, std::size_t b) {
        return std::make_pair(lanes_[a].track->key_count(), output_order(a)) <
               std::make_pair(lanes_[b].track->key_count(), output_order(b));
      });
      add_blocks(members, TimeSource::kFree, -1);
    }
  }

  void add_blocks(const std::vector<std::size_t>& members, TimeSource source, int grid) {
    for (std::size_t first = 0; first < members.size(); first += kLanes) {
      PendingBlock p;
      const std::size_t count = std::min<std::size_t>(kLanes, members.size() - first);
      p.members.assign(members.begin() + std::ptrdiff_t(first),
                       members.begin() + std::ptrdiff_t(first + count));
      const LaneSource& lane0 = lanes_[p.members.front()];
      Block& b = p.block;
      b.kind = lane0.kind;
      b.interpolation = lane0.interpolation;
      b.time_source = source;
      b.grid = grid;
      b.lane_count = static_cast<std::uint8_t>(count);
      b.rows = rows_of(b.kind, b.interpolation);
      std::size_t max_keys = 1;
      for (std::size_t m : p.members) max_keys = std::max(max_keys, lanes_[m].track->key_count());
      b.key_count = static_cast<std::int32_t>(max_keys);
      b.search_step = max_keys > 1 ? static_cast<std::int32_t>(std::bit_floor(max_keys - 1)) : 0;
      if (source == TimeSource::kGrid) {
        b.lane_stride = static_cast<std::int32_t>(grid_lane_stride(count));
        b.quantized = options_.quantize && quantizable(b.kind, b.interpolation);
      } else {
        // Key after key when that pads the records by no more than a quarter (layout.h).
        std::size_t keys = 0;
        for (std::size_t m : p.members) keys += lanes_[m].track->key_count();
        const std::size_t side_by_side = std::bit_ceil(count);
        if (side_by_side > 1 && 4 * max_keys * side_by_side <= 5 * keys) {
          b.key_shift = std::countr_zero(side_by_side);
        }
      }
      for (int l = 0; l < kLanes; ++l) {
        const bool valid = std::size_t(l) < count;
        b.out_index[l] = valid ? lanes_[p.members[std::size_t(l)]].out_index : 0;
        b.lane_keys[l] =
            valid ? static_cast<std::int32_t>(lanes_[p.members[std::size_t(l)]].track->key_count())
                  : 1;
      }
      const std::int32_t stride = b.kind == LaneKind::kScalar ? 1 : kTransformFloats;
      b.strided = true;
      for (std::size_t l = 1; l < count; ++l) {
        b.strided = b.strided && b.out_index[l] == b.out_index[0] + std::int32_t(l) * stride;
      }
      pending_.push_back(std::move(p));
    }
  }

  // Phase 5: blocks tile by tile: the blocks of every kind for joints [0, 64), then [64, 128), …
  // (within a grid, or among the per-track-cursor blocks). Runs of identical blocks are then at
  // most a few blocks long, which costs a kernel call per run, but a pool that splits one big
  // instance by ranges of blocks hands each thread whole joints: with all translations before all
  // rotations, two threads would write the same Transforms (and cache lines) every frame.
  void order_blocks_by_tile() {
    constexpr std::int32_t kTileJoints = 64;
    auto tile_of = [&](const PendingBlock& p) {
      const Block& b = p.block;
      if (b.kind == LaneKind::kScalar) return std::numeric_limits<std::int32_t>::max();
      return b.out_index[0] / kTransformFloats / kTileJoints;
    };
    std::stable_sort(pending_.begin(), pending_.end(),
                     [&](const PendingBlock& a, const PendingBlock& b) {
                       return std::make_tuple(a.block.time_source, a.block.grid, tile_of(a)) <
                              std::make_tuple(b.block.time_source, b.block.grid, tile_of(b));
                     });
  }

  // Floats of a free block's key records, [time, rows…] each: each lane's own keys, or key_count
  // rows of 2^key_shift lanes (layout.h).
  std::size_t free_floats(const PendingBlock& p) const {
    const std::size_t record = std::size_t(1 + p.block.rows);
    if (p.block.key_shift > 0) {
      return std::size_t(p.block.key_count) * (std::size_t(1) << p.block.key_shift) * record;
    }
    std::size_t floats = 0;
    for (std::size_t m : p.members) floats += lanes_[m].track->key_count() * record;
    return floats;
  }

  // Floats of a quantized vec3 block's decoding parameters (offset and scale per row and lane).
  static std::size_t param_floats(const Block& b) {
    return b.kind == LaneKind::kVec3 ? 2 * std::size_t(b.rows) * std::size_t(b.lane_stride) : 0;
  }

  // Floats a block takes in the arena. Grid blocks: key_count × rows × lane_stride values (floats,
  // or 16-bit values after their decoding parameters); free blocks: their key records. Nothing
  // is rounded up: the kernels' loads and gathers need no alignment, and rounding every block to
  // a cache line would make a clip of a few short tracks larger than its raw float keys.
  std::size_t arena_floats_of(const PendingBlock& p) const {
    const Block& b = p.block;
    std::size_t floats = free_floats(p);
    if (b.time_source == TimeSource::kGrid) {
      const std::size_t values =
          std::size_t(b.key_count) * std::size_t(b.rows) * std::size_t(b.lane_stride);
      floats = b.quantized ? param_floats(b) + (values + 1) / 2 : values;
      if (stores_slerp_angles(b))
        floats += std::size_t(b.key_count - 1) * std::size_t(b.lane_stride);
    }
    return floats;
  }

  // Phase 6: one aligned, zeroed arena for every block's keys, and kLanes floats of slack at its
  // end for the kernel groups that load whole vectors from a narrower block's last row.
  // Full-width grid blocks start on a cache line: each of their row loads then touches one line,
  // not two (which made 8192-joint clips measurably slower). Narrower blocks are small, and
  // rounding them up would make a clip of a few short tracks larger than its raw float keys.
  void allocate_arena() {
    std::size_t arena_floats = 0;
    for (const PendingBlock& p : pending_) {
      if (p.block.time_source == TimeSource::kGrid && p.block.lane_stride == kLanes) {
        arena_floats = (arena_floats + kLanes - 1) / kLanes * kLanes;
      }
      block_offsets_.push_back(arena_floats);
      arena_floats += arena_floats_of(p);
    }
    key_floats_ = arena_floats;
    if (arena_floats > 0) arena_floats += kLanes;
    layout_->arena_floats = arena_floats;
    if (arena_floats > 0) {
      layout_->arena.reset(static_cast<float*>(
          ::operator new[](arena_floats * sizeof(float), std::align_val_t(kAlignment))));
      std::fill_n(layout_->arena.get(), arena_floats, 0.0f);
    }
  }

  // Phase 7: every block's keys into the arena, and the context space of per-track-cursor blocks.
  void fill_keys() {
    for (std::size_t i = 0; i < pending_.size(); ++i) {
      PendingBlock& p = pending_[i];
      float* const cursor = layout_->arena.get() + block_offsets_[i];
      p.block.keys = cursor;
      if (p.block.quantized) {
        fill_quantized_block(p, cursor);
      } else if (p.block.time_source == TimeSource::kGrid) {
        if (stores_slerp_angles(p.block)) {
          p.block.angles = cursor + std::size_t(p.block.key_count) * std::size_t(p.block.rows) *
                                        std::size_t(p.block.lane_stride);
        }
        fill_grid_block(p, cursor);
      } else {
        fill_free_block(p, cursor);
      }
    }
    layout_->lane_cursor_count = lane_cursors_;
    layout_->segment_floats = segment_floats_;
  }

  // Row by row, lane by lane; padding lanes hold zeros (the identity rotation for quaternions, so
  // no lane ever normalises a zero vector, and an angle of 0).
  void fill_grid_block(const PendingBlock& p, float* keys_out) const {
    const Block& b = p.block;
    const std::size_t keys = std::size_t(b.key_count);
    const bool flip = flips_keys(b.kind, b.interpolation);
    const std::size_t lanes = std::size_t(b.lane_stride);
    const std::size_t stride = std::size_t(b.rows) * lanes;
    float rows[12];
    for (std::size_t l = 0; l < lanes; ++l) {
      if (l >= p.members.size()) {
        if (b.kind == LaneKind::kQuat) {
          for (std::size_t k = 0; k < keys; ++k) keys_out[k * stride + 3 * lanes + l] = 1.0f;
        }
        continue;
      }
      const LaneSource& lane = lanes_[p.members[l]];
      const std::vector<bool> negated = flip ? hemisphere_flips(*lane.track) : std::vector<bool>{};
      for (std::size_t k = 0; k < keys; ++k) {
        lane_key_rows(lane, k, flip, flip && negated[k], rows);
        for (int r = 0; r < b.rows; ++r) {
          keys_out[k * stride + std::size_t(r) * lanes + l] = rows[r];
        }
      }
      if (b.angles == nullptr) continue;
      float* const angles = keys_out + keys * stride;
      for (std::size_t k = 0; k + 1 < keys; ++k) {
        angles[k * lanes + l] = slerp_angle_squared(*lane.track, k);
      }
    }
  }

  // A quantized grid block (layout.h says how values are coded): vec3 blocks' decoding parameters
  // first, then the 16-bit keys, laid out like a float block's. Padding lanes hold zeros (decoding
  // to the identity rotation's w of 0: they are never stored, and a zero norm only gives them
  // garbage).
  void fill_quantized_block(PendingBlock& p, float* out) const {
    Block& b = p.block;
    const std::size_t keys = std::size_t(b.key_count);
    const std::size_t lanes = std::size_t(b.lane_stride);
    const std::size_t rows_n = std::size_t(b.rows);
    const std::size_t stride = rows_n * lanes;
    const bool flip = flips_keys(b.kind, b.interpolation);
    float* const offsets = out;
    float* const scales = out + rows_n * lanes;
    auto* const q = reinterpret_cast<std::uint16_t*>(out + param_floats(b));
    b.qkeys = q;
    float rows[12];
    for (std::size_t l = 0; l < p.members.size(); ++l) {
      const LaneSource& lane = lanes_[p.members[l]];
      const std::vector<bool> negated = flip ? hemisphere_flips(*lane.track) : std::vector<bool>{};
      if (b.kind == LaneKind::kVec3) {
        for (std::size_t r = 0; r < rows_n; ++r) {
          float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
          for (std::size_t k = 0; k < keys; ++k) {
            lane_key_rows(lane, k, false, false, rows);
            lo = std::min(lo, rows[r]);
            hi = std::max(hi, rows[r]);
          }
          offsets[r * lanes + l] = lo;
          scales[r * lanes + l] = static_cast<float>((double(hi) - double(lo)) / 65535.0);
        }
      }
      for (std::size_t k = 0; k < keys; ++k) {
        const bool negate = flip && negated[k];
        lane_key_rows(lane, k, false, negate, rows);
        for (std::size_t r = 0; r < rows_n; ++r) {
          std::uint16_t code;
          if (b.kind == LaneKind::kVec3) {
            const double scale = scales[r * lanes + l];
            const double steps =
                scale > 0.0 ? (double(rows[r]) - offsets[r * lanes + l]) / scale : 0.0;
            code = static_cast<std::uint16_t>(std::clamp(std::lround(steps), 0L, 65535L));
          } else {
            const double x = double(rows[r]) * 32767.0;
            long c = std::clamp(std::lround(x), -32767L, 32767L);
            if (flip && r == 3 && (c & 1) != (negate ? 1 : 0)) {
              // The nearest integer of the flag's parity, inside the range.
              c += (double(c) < x && c < 32767) || c == -32767 ? 1 : -1;
            }
            code = static_cast<std::uint16_t>(static_cast<std::int16_t>(c));
          }
          q[k * stride + r * lanes + l] = code;
        }
      }
    }
  }

  // Each lane's keys as records [time, rows…], lane after lane or key after key (layout.h);
  // padding lanes read lane 0's first key. The block gets its lane cursors and cached segments in
  // the context.
  void fill_free_block(PendingBlock& p, float* keys_out) {
    Block& b = p.block;
    const bool flip = flips_keys(b.kind, b.interpolation);
    const std::size_t record = std::size_t(1 + b.rows);
    std::size_t offset = 0;  // lane after lane: where the next lane's records start
    float rows[12];
    for (std::size_t l = 0; l < kLanes; ++l) {
      const bool valid = l < p.members.size();
      b.lane_base[l] = static_cast<std::int32_t>(!valid            ? 0
                                                 : b.key_shift > 0 ? l * record
                                                                   : offset);
      if (!valid) continue;
      const LaneSource& lane = lanes_[p.members[l]];
      const std::vector<bool> negated = flip ? hemisphere_flips(*lane.track) : std::vector<bool>{};
      const std::span<const float> lane_times = lane.track->times();
      for (std::size_t k = 0; k < lane_times.size(); ++k) {
        lane_key_rows(lane, k, flip, flip && negated[k], rows);
        float* const out = keys_out + ((k << b.key_shift) * record + std::size_t(b.lane_base[l]));
        out[0] = lane_times[k];
        std::copy_n(rows, b.rows, out + 1);
      }
      offset += lane_times.size() * record;
    }
    b.cursor_offset = static_cast<std::int32_t>(lane_cursors_);
    lane_cursors_ += kLanes;
    b.segment_offset = static_cast<std::int32_t>(segment_floats_);
    segment_floats_ += std::size_t(kLanes) * (3 + 2 * std::size_t(b.rows));
  }

  // Phase 8: the blocks in their final order, each knowing how many blocks from it on one kernel
  // call can sample (Block::run_length).
  void link_runs() {
    for (const PendingBlock& p : pending_) layout_->blocks.push_back(p.block);
    std::vector<Block>& blocks = layout_->blocks;
    for (std::size_t i = blocks.size(); i-- > 0;) {
      if (i + 1 < blocks.size()) {
        const Block& a = blocks[i];
        const Block& b = blocks[i + 1];
        // Grid kernels choose strided output block by block; per-track-cursor kernels per run.
        if (a.kind == b.kind && a.interpolation == b.interpolation &&
            a.time_source == b.time_source && a.grid == b.grid &&
            (a.strided == b.strided || a.time_source == TimeSource::kGrid)) {
          blocks[i].run_length = b.run_length + 1;
        }
      }
    }
  }

  // Phase 9: the rest pose's part of every run: exact runs of the floats no lane writes (at most
  // one Transform's floats each), and copy spans over the rest image that join runs less than
  // kSpanGap floats apart (the kernels overwrite the animated floats between them).
  void collect_rest() {
    for (std::size_t i = 0; i < animated_.size();) {
      if (animated_[i]) {
        ++i;
        continue;
      }
      RestRun run;
      run.offset = static_cast<std::int32_t>(i);
      while (i < animated_.size() && !animated_[i] && run.count < kTransformFloats) {
        run.values[run.count++] = rest_floats_[i++];
      }
      layout_->rest.push_back(run);
    }
    constexpr std::int32_t kSpanGap = 64;
    std::vector<RestSpan>& spans = layout_->rest_spans;
    for (const RestRun& run : layout_->rest) {
      if (!spans.empty() && run.offset - (spans.back().offset + spans.back().count) < kSpanGap) {
        spans.back().count = run.offset + run.count - spans.back().offset;
      } else {
        spans.push_back({run.offset, run.count});
      }
    }
    layout_->rest_image = rest_floats_;
  }

  // Phase 10: what the sampler reads, against the same keys as raw floats.
  void count_storage() {
    KeyStorage& storage = layout_->storage;
    for (const Channel& channel : clip_.channels()) {
      const Track& track = channel.track;
      const std::size_t per_value = track.interpolation() == Interpolation::kCubic ? 3 : 1;
      storage.track_keys += track.key_count();
      storage.raw_float_bytes +=
          track.key_count() * sizeof(float) * (1 + per_value * std::size_t(track.components()));
    }
    storage.bytes = (key_floats_ + constant_floats_) * sizeof(float);
    for (const Grid& grid : layout_->grids) storage.bytes += grid.times.size() * sizeof(float);
  }

  const Clip& clip_;
  const Skeleton& skeleton_;
  const CompileOptions& options_;
  std::unique_ptr<ClipLayout> layout_ = std::make_unique<ClipLayout>();
  std::size_t joints_ = 0;
  // The rest pose as floats (Transform layout), with the values of constant tracks in place.
  std::vector<float> rest_floats_;
  std::size_t constant_floats_ = 0;         // floats of constant tracks' values
  std::size_t key_floats_ = 0;              // the arena without its slack
  std::vector<std::size_t> block_offsets_;  // where each pending block's keys start in the arena

  std::map<std::vector<float>, int> time_ids_;  // key times → time id
  std::vector<LaneSource> lanes_;
  std::vector<bool> animated_;  // per Transform float: some channel writes it
  std::map<std::pair<LaneKind, Interpolation>, std::vector<std::size_t>> free_groups_;
  std::vector<std::pair<int, std::vector<std::size_t>>> grid_lane_lists_;  // (grid, lanes)
  std::vector<PendingBlock> pending_;
  std::size_t lane_cursors_ = 0;
  std::size_t segment_floats_ = 0;
};

}  // namespace

}  // namespace detail

CompiledClip::CompiledClip(std::unique_ptr<const detail::ClipLayout> layout)
    : layout_(std::move(layout)) {}
CompiledClip::~CompiledClip() = default;

Result<std::shared_ptr<const CompiledClip>> CompiledClip::compile(const Clip& clip,
                                                                  const Skeleton& skeleton,
                                                                  const CompileOptions& options) {
  Result<std::unique_ptr<detail::ClipLayout>> layout =
      detail::LayoutBuilder(clip, skeleton, options).build();
  if (!layout) return layout.error();
  return std::shared_ptr<const CompiledClip>(new CompiledClip(std::move(*layout)));
}

const std::string& CompiledClip::name() const { return layout_->name; }
std::size_t CompiledClip::joint_count() const { return layout_->joint_count; }
std::size_t CompiledClip::float_count() const { return layout_->float_count; }
// The time line holds the clip's floats as doubles, exactly.
float CompiledClip::start_time() const { return static_cast<float>(layout_->time_line.start_s); }
float CompiledClip::duration() const { return static_cast<float>(layout_->time_line.duration_s); }
KeyStorage CompiledClip::storage() const { return layout_->storage; }
std::uint64_t CompiledClip::id() const { return layout_->id; }

}  // namespace inbetween::batch
