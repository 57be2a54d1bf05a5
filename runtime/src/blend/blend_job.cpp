#include "inbetween/blend/blend_job.h"

#include <array>
#include <cassert>
#include <functional>

#include "blend_kernels.h"

namespace inbetween::blend {

namespace {

template <class T>
bool overlaps(std::span<T> a, std::span<const Transform> b) {
  if (a.empty() || b.empty()) return false;
  const auto* a_begin = reinterpret_cast<const std::byte*>(a.data());
  const auto* b_begin = reinterpret_cast<const std::byte*>(b.data());
  const std::less<const std::byte*> before;
  return before(a_begin, b_begin + b.size_bytes()) && before(b_begin, a_begin + a.size_bytes());
}

bool unit_weight(float w) { return w >= 0.0f && w <= 1.0f; }

// The kernel of the batch evaluator's active target (the portable one where a target has none).
detail::Blend active_blend() {
  static const std::array<detail::Blend, 5> kernels = [] {
    std::array<detail::Blend, 5> table{};
    const detail::Blend fallback = detail::blend_for(batch::SimdTarget::kScalar);
    for (std::size_t t = 0; t < table.size(); ++t) {
      table[t] = detail::blend_for(batch::SimdTarget(t));
      if (table[t] == nullptr) table[t] = fallback;
    }
    return table;
  }();
  return kernels[std::size_t(batch::active_simd_target())];
}

}  // namespace

Status BlendJob::validate() const {
  const std::size_t n = output.size();
  if (rest_pose.size() != n) {
    return make_error("blend: the rest pose has ", rest_pose.size(), " joints, the output ", n);
  }
  if (overlaps(output, rest_pose)) return make_error("blend: the output overlaps the rest pose");
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const BlendLayer& layer = layers[i];
    if (layer.local.size() < n) {
      return make_error("blend: layer ", i, " has ", layer.local.size(), " joints, fewer than ",
                        n);
    }
    if (!unit_weight(layer.weight)) {
      return make_error("blend: layer ", i, " has weight ", layer.weight, ", outside [0, 1]");
    }
    if (!layer.joint_weights.empty()) {
      if (layer.joint_weights.size() < n) {
        return make_error("blend: layer ", i, " has ", layer.joint_weights.size(),
                          " joint weights, fewer than ", n);
      }
      for (std::size_t j = 0; j < n; ++j) {
        if (!unit_weight(layer.joint_weights[j])) {
          return make_error("blend: layer ", i, " joint ", j, " has weight ",
                            layer.joint_weights[j], ", outside [0, 1]");
        }
      }
    }
    if (layer.mode == BlendMode::kAdditive && layer.reference.size() < n) {
      return make_error("blend: additive layer ", i, " has a reference pose of ",
                        layer.reference.size(), " joints, fewer than ", n);
    }
    if (overlaps(output, layer.local) || overlaps(output, layer.reference)) {
      return make_error("blend: the output overlaps layer ", i, "'s input");
    }
  }
  return {};
}

void BlendJob::run() const {
  assert(validate());
  active_blend()(layers.data(), layers.size(), rest_pose.data(), output.data(), output.size());
}

}  // namespace inbetween::blend
