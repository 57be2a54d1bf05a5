// The blend kernel, compiled once per SIMD target by Highway (as the batch evaluator's
// kernels.cpp is; see there for why Highway).
//
// A Transform is 10 floats: translation (0–2), rotation x y z w (3–6), scale (7–9). The kernel
// works on blocks of kLanes / 2 joints, which are exactly five vectors of floats (8 joints on
// AVX-512, 4 on AVX2, 2 on SSE4 and NEON), and holds each block two ways:
// - flat: the five vectors as they lie in memory, plain loads and stores. Translations and scales
//   are blended here with a per-lane weight (a table lookup spreads each joint's weight over its
//   lanes); the rotation lanes come along and are overwritten on the way out.
// - in pieces: each joint's rotation in a 128-bit block of its own (two vectors per block), where
//   a quaternion's dot products, products and normalisation are a few in-block shuffles.
// Blocks hold the whole blend, override and additive, in registers: the output is written once.
// The joints after the last whole block take the same blend in plain float, one at a time.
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

#include <hwy/contrib/math/math-inl.h>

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

// slerp(identity, d, w) on the shortest arc for a unit quaternion d.
glm::quat partial_rotation(glm::quat d, float w) {
  if (d.w < 0.0f) d = -d;
  const float sin_half = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
  if (sin_half == 0.0f) return glm::quat(1.0f, 0.0f, 0.0f, 0.0f);
  const float half = std::atan2(sin_half, d.w);
  const float k = std::sin(w * half) / sin_half;
  return glm::quat(std::cos(w * half), k * d.x, k * d.y, k * d.z);
}

// One joint, in plain float: the portable fallback's whole kernel, and the vector kernel's last
// joints when the joint count is not a multiple of a block.
void BlendJoint(const BlendLayer* layers, std::size_t layer_count, const Transform* rest_pose,
                Transform* out, std::size_t j) {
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
  Transform o = rest_pose[j];
  if (total > 0.0f) {
    const float inverse = 1.0f / total;
    q /= std::sqrt(glm::dot(q, q));
    o = {t * inverse, glm::quat(q.w, q.x, q.y, q.z), s * inverse};
  }
  for (std::size_t i = 0; i < layer_count; ++i) {
    const BlendLayer& layer = layers[i];
    const float w = joint_weight(layer, j);
    if (layer.mode != BlendMode::kAdditive || !(w > 0.0f)) continue;
    const Transform& x = layer.local[j];
    const Transform& r = layer.reference[j];
    const glm::quat delta = glm::normalize(quat_mul(quat_conjugate(r.rotation), x.rotation));
    o.rotation = glm::normalize(quat_mul(o.rotation, partial_rotation(delta, w)));
    o.translation += w * (x.translation - r.translation);
    for (int k = 0; k < 3; ++k) {
      const float ratio = r.scale[k] == 0.0f ? 1.0f : x.scale[k] / r.scale[k];
      o.scale[k] *= 1.0f + w * (ratio - 1.0f);
    }
  }
  out[j] = o;
}

#if HWY_TARGET == HWY_SCALAR

void BlendImpl(const BlendLayer* layers, std::size_t layer_count, const Transform* rest_pose,
               Transform* out, std::size_t joint_count) {
  for (std::size_t j = 0; j < joint_count; ++j) BlendJoint(layers, layer_count, rest_pose, out, j);
}

#else

using D = hn::CappedTag<float, 16>;
using V = hn::Vec<D>;
using DI = hn::RebindToSigned<D>;
using M = hn::Mask<D>;
using Indices = decltype(hn::IndicesFromVec(D(), hn::Zero(DI())));
constexpr std::size_t kLanes = hn::MaxLanes(D());
static_assert(kLanes % 4 == 0);
// A block: kBlockJoints joints, kFlatVectors vectors of their floats, kPieceVectors vectors of
// their rotations (kPieceJoints each).
constexpr std::size_t kBlockJoints = kLanes / 2;
constexpr std::size_t kFlatVectors = kBlockJoints * kFloatsPerJoint / kLanes;
constexpr std::size_t kPieceJoints = kLanes / 4;
constexpr std::size_t kPieceVectors = 2;
static_assert(kFlatVectors == 5 && kPieceJoints * kPieceVectors == kBlockJoints);

// Which joint of its block each lane belongs to, and which lanes are scales, as tables to load.
struct LaneTables {
  alignas(64) std::int32_t flat_joint[kFlatVectors][kLanes];
  alignas(64) std::int32_t flat_is_scale[kFlatVectors][kLanes];
  alignas(64) std::int32_t piece_joint[kPieceVectors][kLanes];
  // Signs (as −0.0f) of the quaternion product's terms in ax, ay, az, and of a conjugate.
  alignas(64) float sign_x[kLanes], sign_y[kLanes], sign_z[kLanes], sign_conjugate[kLanes];
  alignas(64) std::int32_t is_w[kLanes];
};

constexpr LaneTables MakeLaneTables() {
  LaneTables t{};
  for (std::size_t v = 0; v < kFlatVectors; ++v) {
    for (std::size_t l = 0; l < kLanes; ++l) {
      const std::size_t f = v * kLanes + l;
      t.flat_joint[v][l] = std::int32_t(f / kFloatsPerJoint);
      t.flat_is_scale[v][l] = f % kFloatsPerJoint >= 7 ? -1 : 0;
    }
  }
  for (std::size_t p = 0; p < kPieceVectors; ++p) {
    for (std::size_t l = 0; l < kLanes; ++l) {
      t.piece_joint[p][l] = std::int32_t(p * kPieceJoints + l / 4);
    }
  }
  constexpr float kSignX[4] = {0.0f, -0.0f, 0.0f, -0.0f};
  constexpr float kSignY[4] = {0.0f, 0.0f, -0.0f, -0.0f};
  constexpr float kSignZ[4] = {-0.0f, 0.0f, 0.0f, -0.0f};
  constexpr float kSignConjugate[4] = {-0.0f, -0.0f, -0.0f, 0.0f};
  for (std::size_t l = 0; l < kLanes; ++l) {
    t.sign_x[l] = kSignX[l % 4];
    t.sign_y[l] = kSignY[l % 4];
    t.sign_z[l] = kSignZ[l % 4];
    t.sign_conjugate[l] = kSignConjugate[l % 4];
    t.is_w[l] = l % 4 == 3 ? -1 : 0;
  }
  return t;
}

constexpr LaneTables kTables = MakeLaneTables();

HWY_INLINE Indices FlatJoint(std::size_t v) { return hn::SetTableIndices(D(), kTables.flat_joint[v]); }
HWY_INLINE Indices PieceJoint(std::size_t p) {
  return hn::SetTableIndices(D(), kTables.piece_joint[p]);
}
HWY_INLINE M MaskOf(const std::int32_t* lanes) {
  return hn::RebindMask(D(), hn::Ne(hn::Load(DI(), lanes), hn::Zero(DI())));
}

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

// A block of joints as the kernel holds it (see the top of the file).
struct Block {
  V flat[kFlatVectors];
  V rotation[kPieceVectors];
};

HWY_INLINE void LoadBlock(const Transform* pose, std::size_t first, Block& b) {
  const D d;
  const float* p = &pose[first].translation.x;
  for (std::size_t v = 0; v < kFlatVectors; ++v) b.flat[v] = hn::LoadU(d, p + v * kLanes);
  for (std::size_t k = 0; k < kPieceVectors; ++k) {
    b.rotation[k] = LoadPieces(d, p + k * kPieceJoints * kFloatsPerJoint, 3);
  }
}

HWY_INLINE void StoreBlock(const Block& b, Transform* pose, std::size_t first) {
  const D d;
  float* p = &pose[first].translation.x;
  for (std::size_t v = 0; v < kFlatVectors; ++v) hn::StoreU(b.flat[v], d, p + v * kLanes);
  // Over the stray rotation lanes the flat stores wrote.
  for (std::size_t k = 0; k < kPieceVectors; ++k) {
    StorePieces(d, b.rotation[k], p + k * kPieceJoints * kFloatsPerJoint, 3);
  }
}

// The block's joint weights of a layer (layer weight × mask weight) in lanes [0, kBlockJoints).
HWY_INLINE V BlockWeights(const BlendLayer& layer, std::size_t first) {
  const D d;
  const hn::Half<D> dh;
  const V mask = hn::ZeroExtendVector(d, hn::LoadU(dh, layer.joint_weights.data() + first));
  return hn::Mul(hn::Set(d, layer.weight), mask);
}

// The 4-lane dot product of each block, in every lane of that block.
HWY_INLINE V BlockDot(V a, V b) {
  V p = hn::Mul(a, b);
  p = hn::Add(p, hn::Shuffle2301(p));
  return hn::Add(p, hn::Shuffle1032(p));
}

// 1 / x and 1 / √x. On x86 the hardware estimates (≤ 2⁻¹² relative, 2⁻¹⁴ on AVX-512) plus one
// Newton step are good to about 1e-7 at any magnitude, where a 16-lane division or square root
// costs ten or more cycles. NEON's estimates are coarser, so elsewhere the exact operations.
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

HWY_INLINE V Normalized(V q) { return hn::Mul(q, ReciprocalSqrt(BlockDot(q, q))); }

// w with the sign of the dot product of the hemisphere's rotation and q: flipped where the
// dot's sign bit is set.
HWY_INLINE V SignedWeight(V w, V hemisphere, V q) {
  return hn::Xor(w, hn::And(BlockDot(hemisphere, q), hn::SignBit(D())));
}

// a · b for the quaternion of each 128-bit block (x, y, z, w).
HWY_INLINE V QuatMul(V a, V b) {
  const D d;
  V r = hn::Mul(hn::Broadcast<3>(a), b);
  r = hn::MulAdd(hn::Broadcast<0>(a), hn::Xor(hn::Shuffle0123(b), hn::Load(d, kTables.sign_x)), r);
  r = hn::MulAdd(hn::Broadcast<1>(a), hn::Xor(hn::Shuffle1032(b), hn::Load(d, kTables.sign_y)), r);
  return hn::MulAdd(hn::Broadcast<2>(a), hn::Xor(hn::Shuffle2301(b), hn::Load(d, kTables.sign_z)),
                    r);
}

// slerp(identity, d, w) for the unit quaternion d of each block and w in [0, 1]: the vector
// form of partial_rotation. The half angle θ = atan2(|d.xyz|, d.w) is in [0, π/2] once d is on
// the positive hemisphere, so wθ is too, where a Taylor series to the 11th (sin) and 12th (cos)
// power is good to 6e-8.
HWY_INLINE V PartialRotation(V delta, V w) {
  const D d;
  const V zero = hn::Zero(d), one = hn::Set(d, 1.0f);
  delta = hn::Xor(delta, hn::And(hn::Broadcast<3>(delta), hn::SignBit(d)));
  const M is_w = MaskOf(kTables.is_w);
  const V cos_half = hn::Broadcast<3>(delta);
  const V sin_half = hn::Sqrt(BlockDot(hn::IfThenZeroElse(is_w, delta), delta));
  // atan2(s, c) for s, c ≥ 0 from atan of a ratio in [0, 1].
  const V small = hn::Min(sin_half, cos_half), large = hn::Max(sin_half, cos_half);
  const V atan_ratio = hn::Atan(d, hn::Div(small, large));
  const V half = hn::IfThenElse(hn::Gt(sin_half, cos_half),
                                hn::Sub(hn::Set(d, 1.57079632679489662f), atan_ratio), atan_ratio);
  const V a = hn::Mul(w, half), a2 = hn::Mul(a, a);
  V sin_poly = hn::Set(d, -1.0f / 39916800.0f);
  sin_poly = hn::MulAdd(sin_poly, a2, hn::Set(d, 1.0f / 362880.0f));
  sin_poly = hn::MulAdd(sin_poly, a2, hn::Set(d, -1.0f / 5040.0f));
  sin_poly = hn::MulAdd(sin_poly, a2, hn::Set(d, 1.0f / 120.0f));
  sin_poly = hn::MulAdd(sin_poly, a2, hn::Set(d, -1.0f / 6.0f));
  sin_poly = hn::MulAdd(sin_poly, a2, one);
  const V sin_a = hn::Mul(sin_poly, a);
  V cos_a = hn::Set(d, 1.0f / 479001600.0f);
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, -1.0f / 3628800.0f));
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, 1.0f / 40320.0f));
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, -1.0f / 720.0f));
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, 1.0f / 24.0f));
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, -0.5f));
  cos_a = hn::MulAdd(cos_a, a2, one);
  // sin(wθ) / sin θ; where sin θ is 0 the axis is 0 too and any finite factor will do.
  const auto no_axis = hn::Eq(sin_half, zero);
  const V k = hn::IfThenZeroElse(no_axis, hn::Div(sin_a, hn::IfThenElse(no_axis, one, sin_half)));
  return hn::IfThenElse(is_w, cos_a, hn::Mul(k, delta));
}

// Applies additive layer `layer` to the block's blended pose (joints from `first`).
HWY_INLINE void ApplyAdditive(const BlendLayer& layer, std::size_t first, Block& b) {
  const D d;
  Block x, r;
  LoadBlock(layer.local.data(), first, x);
  LoadBlock(layer.reference.data(), first, r);
  const bool masked = !layer.joint_weights.empty();
  const V weights = masked ? BlockWeights(layer, first) : hn::Set(d, layer.weight);
  const V zero = hn::Zero(d), one = hn::Set(d, 1.0f);
  // Translations: t + w (x − r). Scales: s · (1 + w (x / r − 1)) = s + w · s (x / r − 1), with
  // x / r taken as 1 where r is 0.
  for (std::size_t v = 0; v < kFlatVectors; ++v) {
    const V w = masked ? hn::TableLookupLanes(weights, FlatJoint(v)) : weights;
    const auto zero_reference = hn::Eq(r.flat[v], zero);
    const V ratio = hn::Div(x.flat[v], hn::IfThenElse(zero_reference, one, r.flat[v]));
    const V scale_step = hn::Mul(b.flat[v], hn::IfThenZeroElse(zero_reference, hn::Sub(ratio, one)));
    const V step = hn::IfThenElse(MaskOf(kTables.flat_is_scale[v]), scale_step,
                                  hn::Sub(x.flat[v], r.flat[v]));
    b.flat[v] = hn::MulAdd(w, step, b.flat[v]);
  }
  const V conjugate = hn::Load(d, kTables.sign_conjugate);
  for (std::size_t k = 0; k < kPieceVectors; ++k) {
    const V w = masked ? hn::TableLookupLanes(weights, PieceJoint(k)) : weights;
    const V delta = Normalized(QuatMul(hn::Xor(r.rotation[k], conjugate), x.rotation[k]));
    const V rotated = Normalized(QuatMul(b.rotation[k], PartialRotation(delta, w)));
    // Joints the layer does not reach keep their rotation exactly, as the reference's do.
    b.rotation[k] = hn::IfThenElse(hn::Gt(w, zero), rotated, b.rotation[k]);
  }
}

// Joints [first, first + kBlockJoints). With kUniformFirst, layer `first_layer` is an unmasked
// override layer of weight > 0 and no layer before it contributes, so it is every joint's first
// contributor (it sets every joint's hemisphere) and every joint is reached; otherwise each
// joint tracks its own first contributor, and joints no override layer reaches take the rest
// pose.
template <bool kUniformFirst>
HWY_INLINE void BlendBlock(const BlendLayer* layers, std::size_t first_layer,
                           std::size_t layer_count, bool has_additive, const Transform* rest_pose,
                           Transform* out, std::size_t first) {
  const D d;
  const V zero = hn::Zero(d);
  Block acc, x;
  V hemisphere[kPieceVectors];
  hn::Mask<D> have_first[kPieceVectors];
  V total = zero;  // per joint, lanes [0, kBlockJoints)
  std::size_t i = first_layer;
  if constexpr (kUniformFirst) {
    const BlendLayer& layer = layers[i++];
    const V w = hn::Set(d, layer.weight);
    LoadBlock(layer.local.data(), first, x);
    for (std::size_t v = 0; v < kFlatVectors; ++v) acc.flat[v] = hn::Mul(w, x.flat[v]);
    for (std::size_t k = 0; k < kPieceVectors; ++k) {
      hemisphere[k] = x.rotation[k];
      acc.rotation[k] = hn::Mul(w, x.rotation[k]);
    }
    total = w;
  } else {
    for (std::size_t v = 0; v < kFlatVectors; ++v) acc.flat[v] = zero;
    for (std::size_t k = 0; k < kPieceVectors; ++k) {
      acc.rotation[k] = hemisphere[k] = zero;
      have_first[k] = hn::FirstN(d, 0);
    }
  }
  for (; i < layer_count; ++i) {
    const BlendLayer& layer = layers[i];
    if (layer.mode != BlendMode::kOverride || !(layer.weight > 0.0f)) continue;
    LoadBlock(layer.local.data(), first, x);
    if (layer.joint_weights.empty()) {
      const V w = hn::Set(d, layer.weight);
      for (std::size_t v = 0; v < kFlatVectors; ++v) acc.flat[v] = hn::MulAdd(w, x.flat[v], acc.flat[v]);
      for (std::size_t k = 0; k < kPieceVectors; ++k) {
        if constexpr (!kUniformFirst) {
          hemisphere[k] = hn::IfThenElse(have_first[k], hemisphere[k], x.rotation[k]);
          have_first[k] = hn::Not(hn::FirstN(d, 0));
        }
        acc.rotation[k] =
            hn::MulAdd(SignedWeight(w, hemisphere[k], x.rotation[k]), x.rotation[k], acc.rotation[k]);
      }
      total = hn::Add(total, w);
    } else {
      const V weights = BlockWeights(layer, first);
      for (std::size_t v = 0; v < kFlatVectors; ++v) {
        acc.flat[v] = hn::MulAdd(hn::TableLookupLanes(weights, FlatJoint(v)), x.flat[v], acc.flat[v]);
      }
      for (std::size_t k = 0; k < kPieceVectors; ++k) {
        const V w = hn::TableLookupLanes(weights, PieceJoint(k));
        if constexpr (!kUniformFirst) {
          const auto contributes = hn::Gt(w, zero);
          hemisphere[k] =
              hn::IfThenElse(hn::AndNot(have_first[k], contributes), x.rotation[k], hemisphere[k]);
          have_first[k] = hn::Or(have_first[k], contributes);
        }
        acc.rotation[k] =
            hn::MulAdd(SignedWeight(w, hemisphere[k], x.rotation[k]), x.rotation[k], acc.rotation[k]);
      }
      total = hn::Add(total, weights);
    }
  }
  // Normalise: translations and scales by the total weight, rotations to unit length.
  const V inverse = Reciprocal(total);
  for (std::size_t v = 0; v < kFlatVectors; ++v) {
    acc.flat[v] = hn::Mul(acc.flat[v], hn::TableLookupLanes(inverse, FlatJoint(v)));
  }
  for (std::size_t k = 0; k < kPieceVectors; ++k) acc.rotation[k] = Normalized(acc.rotation[k]);
  if constexpr (!kUniformFirst) {
    // Joints no override layer reaches: their lanes above are 0 / 0.
    Block rest;
    LoadBlock(rest_pose, first, rest);
    for (std::size_t v = 0; v < kFlatVectors; ++v) {
      const auto reached = hn::Gt(hn::TableLookupLanes(total, FlatJoint(v)), zero);
      acc.flat[v] = hn::IfThenElse(reached, acc.flat[v], rest.flat[v]);
    }
    for (std::size_t k = 0; k < kPieceVectors; ++k) {
      const auto reached = hn::Gt(hn::TableLookupLanes(total, PieceJoint(k)), zero);
      acc.rotation[k] = hn::IfThenElse(reached, acc.rotation[k], rest.rotation[k]);
    }
  }
  if (has_additive) {
    for (std::size_t l = 0; l < layer_count; ++l) {
      if (layers[l].mode == BlendMode::kAdditive && layers[l].weight > 0.0f) {
        ApplyAdditive(layers[l], first, acc);
      }
    }
  }
  StoreBlock(acc, out, first);
}

void BlendImpl(const BlendLayer* layers, std::size_t layer_count, const Transform* rest_pose,
               Transform* out, std::size_t joint_count) {
  // The first layer that contributes anywhere; unmasked, it is every joint's first contributor.
  std::size_t first_layer = 0;
  while (first_layer < layer_count && (layers[first_layer].mode != BlendMode::kOverride ||
                                       !(layers[first_layer].weight > 0.0f))) {
    ++first_layer;
  }
  const bool uniform_first =
      first_layer < layer_count && layers[first_layer].joint_weights.empty();
  bool has_additive = false;
  for (std::size_t i = 0; i < layer_count; ++i) {
    has_additive = has_additive || (layers[i].mode == BlendMode::kAdditive && layers[i].weight > 0.0f);
  }
  std::size_t j = 0;
  for (; j + kBlockJoints <= joint_count; j += kBlockJoints) {
    if (uniform_first) {
      BlendBlock<true>(layers, first_layer, layer_count, has_additive, rest_pose, out, j);
    } else {
      BlendBlock<false>(layers, first_layer, layer_count, has_additive, rest_pose, out, j);
    }
  }
  // Fewer joints left than a block: a vector load would reach past the caller's arrays.
  for (; j < joint_count; ++j) BlendJoint(layers, layer_count, rest_pose, out, j);
}

#endif

}  // namespace

const Blend kBlend = &BlendImpl;

}  // namespace inbetween::blend::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace inbetween::blend::detail {

Blend blend_for(batch::SimdTarget target) {
  std::int64_t bit = 0;
  Blend kernel = nullptr;
  switch (target) {
    case batch::SimdTarget::kScalar:
#if HWY_TARGETS & HWY_EMU128
      bit = HWY_EMU128, kernel = N_EMU128::kBlend;
#elif HWY_TARGETS & HWY_SCALAR
      bit = HWY_SCALAR, kernel = N_SCALAR::kBlend;
#endif
      break;
    case batch::SimdTarget::kSse4:
#if HWY_TARGETS & HWY_SSE4
      bit = HWY_SSE4, kernel = N_SSE4::kBlend;
#endif
      break;
    case batch::SimdTarget::kAvx2:
#if HWY_TARGETS & HWY_AVX2
      bit = HWY_AVX2, kernel = N_AVX2::kBlend;
#endif
      break;
    case batch::SimdTarget::kAvx512:
#if HWY_TARGETS & HWY_AVX3
      bit = HWY_AVX3, kernel = N_AVX3::kBlend;
#endif
      break;
    case batch::SimdTarget::kNeon:
#if HWY_TARGETS & HWY_NEON
      bit = HWY_NEON, kernel = N_NEON::kBlend;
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
