// The override blend kernel, compiled once per SIMD target by Highway (as the batch evaluator's
// kernels.cpp is; see there for why Highway).
//
// A Transform is 10 floats: translation (0–2), rotation x y z w (3–6), scale (7–9). A joint is
// read as three overlapping 4-lane pieces inside its own 40 bytes — [t, qx] at 0, [q] at 3,
// [qw, s] at 6 — so no load reaches past the joint, and one vector holds 1, 2 or 4 joints (128-,
// 256-, 512-bit targets), one per 128-bit block. The lanes that belong to another piece are
// carried along and never stored: the stores go t, then s, then q, each overwriting the stray
// lane the one before wrote.
#ifndef HWY_COMPILE_ALL_ATTAINABLE
#define HWY_COMPILE_ALL_ATTAINABLE
#endif
#ifndef HWY_DISABLED_TARGETS
#define HWY_DISABLED_TARGETS (HWY_SSSE3 | HWY_SVE | HWY_SVE2 | HWY_SVE_256 | HWY_SVE2_128)
#endif

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "blend_kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "blend_kernels.h"

HWY_BEFORE_NAMESPACE();
namespace inbetween::blend::detail::HWY_NAMESPACE {
namespace {

namespace hn = hwy::HWY_NAMESPACE;

constexpr std::size_t kFloatsPerJoint = sizeof(Transform) / sizeof(float);
static_assert(kFloatsPerJoint == 10);
static_assert(offsetof(Transform, rotation) == 3 * sizeof(float));
static_assert(offsetof(Transform, scale) == 7 * sizeof(float));

float joint_weight(const BlendLayer& layer, std::size_t joint) {
  return layer.joint_weights.empty() ? layer.weight : layer.weight * layer.joint_weights[joint];
}

// One joint, in plain float: the portable fallback's whole kernel, and the vector kernel's last
// joints when the joint count is not a multiple of the joints per vector.
HWY_INLINE void BlendJoint(const BlendLayer* layers, std::size_t layer_count,
                           const Transform* rest_pose, Transform* out, std::size_t j) {
  float total = 0.0f;
  glm::vec3 t(0.0f), s(0.0f);
  glm::vec4 q(0.0f), first(0.0f);
  for (std::size_t i = 0; i < layer_count; ++i) {
    const BlendLayer& layer = layers[i];
    const float w = joint_weight(layer, j);
    if (layer.mode != BlendMode::kOverride || !(w > 0.0f)) continue;
    const Transform& x = layer.local[j];
    const glm::vec4 r(x.rotation.x, x.rotation.y, x.rotation.z, x.rotation.w);
    if (total == 0.0f) first = r;
    const float signed_w = std::signbit(glm::dot(first, r)) ? -w : w;
    t += w * x.translation;
    s += w * x.scale;
    q += signed_w * r;
    total += w;
  }
  if (total > 0.0f) {
    const float inverse = 1.0f / total;
    q /= std::sqrt(glm::dot(q, q));
    out[j] = {t * inverse, glm::quat(q.w, q.x, q.y, q.z), s * inverse};
  } else {
    out[j] = rest_pose[j];
  }
}

#if HWY_TARGET == HWY_SCALAR

void OverrideBlendImpl(const BlendLayer* layers, std::size_t layer_count,
                       const Transform* rest_pose, Transform* out, std::size_t joint_count) {
  for (std::size_t j = 0; j < joint_count; ++j) BlendJoint(layers, layer_count, rest_pose, out, j);
}

#else

using D = hn::CappedTag<float, 16>;
using V = hn::Vec<D>;
constexpr std::size_t kLanes = hn::MaxLanes(D());
constexpr std::size_t kJointsPerVector = kLanes / 4;
static_assert(kLanes % 4 == 0);

// The 4-lane piece at `offset` of joints p[0], p[1], …, one per 128-bit block.
template <class DD>
HWY_INLINE hn::Vec<DD> LoadPieces(DD d, const float* p, std::size_t offset) {
  if constexpr (hn::MaxLanes(DD()) == 4) {
    return hn::LoadU(d, p + offset);
  } else {
    const hn::Half<DD> dh;
    constexpr std::size_t half_joints = hn::MaxLanes(DD()) / 8;
    return hn::Combine(d, LoadPieces(dh, p + half_joints * kFloatsPerJoint, offset),
                       LoadPieces(dh, p, offset));
  }
}

// Stores each 128-bit block of v at `offset` of its joint.
template <class DD>
HWY_INLINE void StorePieces(DD d, hn::Vec<DD> v, float* p, std::size_t offset) {
  if constexpr (hn::MaxLanes(DD()) == 4) {
    hn::StoreU(v, d, p + offset);
  } else {
    const hn::Half<DD> dh;
    constexpr std::size_t half_joints = hn::MaxLanes(DD()) / 8;
    StorePieces(dh, hn::LowerHalf(dh, v), p, offset);
    StorePieces(dh, hn::UpperHalf(dh, v), p + half_joints * kFloatsPerJoint, offset);
  }
}

using Indices = decltype(hn::IndicesFromVec(D(), hn::Zero(hn::RebindToSigned<D>())));

// Lane indices that broadcast lane k of a vector to every lane of block k.
HWY_INLINE Indices BlockOfLaneIndices() {
  const hn::RebindToSigned<D> di;
  HWY_ALIGN std::int32_t lanes[kLanes];
  for (std::size_t k = 0; k < kLanes; ++k) lanes[k] = std::int32_t(k / 4);
  return hn::IndicesFromVec(D(), hn::Load(di, lanes));
}

// Each lane of block k: the weight of joint first_joint + k (layer weight × mask weight). Reads
// no joint weight past the group's own.
HWY_INLINE V JointWeights(const BlendLayer& layer, std::size_t first_joint,
                          const Indices& block_of_lane) {
  const D d;
  const V weight = hn::Set(d, layer.weight);
  if (layer.joint_weights.empty()) return weight;
  const float* mask = layer.joint_weights.data() + first_joint;
  if constexpr (kJointsPerVector == 1) {
    return hn::Mul(weight, hn::Set(d, mask[0]));
  } else if constexpr (kJointsPerVector == 4) {
    // The group's four weights, repeated in every block, then lane k spread over block k.
    return hn::Mul(weight, hn::TableLookupLanes(hn::LoadDup128(d, mask), block_of_lane));
  } else {
    HWY_ALIGN float lanes[kLanes];
    for (std::size_t k = 0; k < kLanes; ++k) lanes[k] = mask[k / 4];
    (void)block_of_lane;
    return hn::Mul(weight, hn::Load(d, lanes));
  }
}

// The 4-lane dot product of each block, in every lane of that block.
HWY_INLINE V BlockDot(V a, V b) {
  V p = hn::Mul(a, b);
  p = hn::Add(p, hn::Shuffle2301(p));
  return hn::Add(p, hn::Shuffle1032(p));
}

// 1 / x and 1 / √x for the group's normalisation. On x86 the hardware estimates (≤ 2⁻¹² relative,
// 2⁻¹⁴ on AVX-512) plus one Newton step are good to about 1e-7 at any magnitude, where a 16-lane
// division or square root costs ten or more cycles: with two layers that was half the kernel.
// NEON's estimates are coarser, so elsewhere the exact operations.
HWY_INLINE V Reciprocal(V x) {
  const D d;
#if HWY_ARCH_X86 && HWY_TARGET != HWY_EMU128
  const V r = hn::ApproximateReciprocal(x);
  return hn::Mul(r, hn::NegMulAdd(x, r, hn::Set(d, 2.0f)));
#else
  return hn::Div(hn::Set(d, 1.0f), x);
#endif
}

HWY_INLINE V ReciprocalSqrt(V x) {
  const D d;
#if HWY_ARCH_X86 && HWY_TARGET != HWY_EMU128
  const V r = hn::ApproximateReciprocalSqrt(x);
  return hn::Mul(r, hn::NegMulAdd(hn::Mul(x, hn::Set(d, 0.5f)), hn::Mul(r, r), hn::Set(d, 1.5f)));
#else
  return hn::Div(hn::Set(d, 1.0f), hn::Sqrt(x));
#endif
}

// w with the sign of the dot product of the hemisphere's rotation and q: flipped where the
// dot's sign bit is set.
HWY_INLINE V SignedWeight(V w, V hemisphere, V q) {
  return hn::Xor(w, hn::And(BlockDot(hemisphere, q), hn::SignBit(D())));
}

// Joints [first, first + kJointsPerVector). With kUniformFirst, layer `first_layer` is an
// unmasked override layer of weight > 0 and no layer before it contributes, so it is every
// joint's first contributor and sets every joint's hemisphere; otherwise each joint tracks its
// own first contributor.
template <bool kUniformFirst>
HWY_INLINE void BlendGroup(const BlendLayer* layers, std::size_t first_layer,
                           std::size_t layer_count, const Transform* rest_pose, Transform* out,
                           std::size_t first, const Indices& block_of_lane) {
  const D d;
  const V zero = hn::Zero(d);
  V t = zero, q = zero, s = zero, total = zero, first_q = zero;
  auto have_first = hn::FirstN(d, 0);
  std::size_t i = first_layer;
  if constexpr (kUniformFirst) {
    const BlendLayer& layer = layers[i++];
    const V w = hn::Set(d, layer.weight);
    const float* p = &layer.local[first].translation.x;
    first_q = LoadPieces(d, p, 3);
    t = hn::Mul(w, LoadPieces(d, p, 0));
    s = hn::Mul(w, LoadPieces(d, p, 6));
    q = hn::Mul(w, first_q);
    total = w;
  }
  for (; i < layer_count; ++i) {
    const BlendLayer& layer = layers[i];
    if (layer.mode != BlendMode::kOverride || !(layer.weight > 0.0f)) continue;
    const V w = JointWeights(layer, first, block_of_lane);
    const float* p = &layer.local[first].translation.x;
    const V lt = LoadPieces(d, p, 0), lq = LoadPieces(d, p, 3), ls = LoadPieces(d, p, 6);
    if constexpr (!kUniformFirst) {
      const auto contributes = hn::Gt(w, zero);
      first_q = hn::IfThenElse(hn::AndNot(have_first, contributes), lq, first_q);
      have_first = hn::Or(have_first, contributes);
    }
    t = hn::MulAdd(w, lt, t);
    s = hn::MulAdd(w, ls, s);
    q = hn::MulAdd(SignedWeight(w, first_q, lq), lq, q);
    total = hn::Add(total, w);
  }
  // Joints no override layer reaches take the rest pose (their lanes above are 0/0).
  const auto reached = hn::Gt(total, zero);
  const V inverse = Reciprocal(total);
  const float* r = &rest_pose[first].translation.x;
  const V out_t = hn::IfThenElse(reached, hn::Mul(t, inverse), LoadPieces(d, r, 0));
  const V out_s = hn::IfThenElse(reached, hn::Mul(s, inverse), LoadPieces(d, r, 6));
  const V out_q = hn::IfThenElse(reached, hn::Mul(q, ReciprocalSqrt(BlockDot(q, q))),
                                 LoadPieces(d, r, 3));
  float* o = &out[first].translation.x;
  StorePieces(d, out_t, o, 0);
  StorePieces(d, out_s, o, 6);
  StorePieces(d, out_q, o, 3);
}

void OverrideBlendImpl(const BlendLayer* layers, std::size_t layer_count,
                       const Transform* rest_pose, Transform* out, std::size_t joint_count) {
  // The first layer that contributes anywhere; unmasked, it is every joint's first contributor.
  std::size_t first_layer = 0;
  while (first_layer < layer_count && (layers[first_layer].mode != BlendMode::kOverride ||
                                       !(layers[first_layer].weight > 0.0f))) {
    ++first_layer;
  }
  const bool uniform_first =
      first_layer < layer_count && layers[first_layer].joint_weights.empty();
  const Indices block_of_lane = BlockOfLaneIndices();
  std::size_t j = 0;
  for (; j + kJointsPerVector <= joint_count; j += kJointsPerVector) {
    if (uniform_first) {
      BlendGroup<true>(layers, first_layer, layer_count, rest_pose, out, j, block_of_lane);
    } else {
      BlendGroup<false>(layers, first_layer, layer_count, rest_pose, out, j, block_of_lane);
    }
  }
  // Fewer joints left than a vector holds: a vector load would reach past the caller's arrays.
  for (; j < joint_count; ++j) BlendJoint(layers, layer_count, rest_pose, out, j);
}

#endif

}  // namespace

const OverrideBlend kOverrideBlend = &OverrideBlendImpl;

}  // namespace inbetween::blend::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace inbetween::blend::detail {

OverrideBlend override_blend_for(batch::SimdTarget target) {
  std::int64_t bit = 0;
  OverrideBlend kernel = nullptr;
  switch (target) {
    case batch::SimdTarget::kScalar:
#if HWY_TARGETS & HWY_EMU128
      bit = HWY_EMU128, kernel = N_EMU128::kOverrideBlend;
#elif HWY_TARGETS & HWY_SCALAR
      bit = HWY_SCALAR, kernel = N_SCALAR::kOverrideBlend;
#endif
      break;
    case batch::SimdTarget::kSse4:
#if HWY_TARGETS & HWY_SSE4
      bit = HWY_SSE4, kernel = N_SSE4::kOverrideBlend;
#endif
      break;
    case batch::SimdTarget::kAvx2:
#if HWY_TARGETS & HWY_AVX2
      bit = HWY_AVX2, kernel = N_AVX2::kOverrideBlend;
#endif
      break;
    case batch::SimdTarget::kAvx512:
#if HWY_TARGETS & HWY_AVX3
      bit = HWY_AVX3, kernel = N_AVX3::kOverrideBlend;
#endif
      break;
    case batch::SimdTarget::kNeon:
#if HWY_TARGETS & HWY_NEON
      bit = HWY_NEON, kernel = N_NEON::kOverrideBlend;
#endif
      break;
  }
  if (kernel == nullptr) return nullptr;
  if (bit != HWY_EMU128 && bit != HWY_SCALAR && (hwy::SupportedTargets() & bit) == 0) {
    return nullptr;
  }
  return kernel;
}

}  // namespace inbetween::blend::detail
#endif  // HWY_ONCE
