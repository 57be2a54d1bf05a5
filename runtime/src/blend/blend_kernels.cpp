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
// Additive layers' rotations on AVX-512 go through structure of arrays ([x | y], [z | w] of the
// block's 8 joints, a permute each way), so their partial slerp runs 8 joints a vector instead of
// 4 lanes per joint. The override blend stays in pieces there too: on the AMD EPYC it was
// measured on, lane-crossing permutes cost more than the 128-bit inserts and stores they would
// replace, and masked loads, stores and broadcasts more still (each tried, each slower; see
// bench/RESULTS.md). A masked layer is skipped over a block its mask leaves out entirely.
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
  // The layout of PairDot: block k holds joint k (of piece 0) in lanes 0 and 2, joint
  // kPieceJoints + k (of piece 1) in lanes 1 and 3.
  alignas(64) std::int32_t pair_joint[kLanes];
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
      const std::size_t component = f % kFloatsPerJoint;
      t.flat_is_scale[v][l] = component >= 7 ? -1 : 0;
    }
  }
  for (std::size_t p = 0; p < kPieceVectors; ++p) {
    for (std::size_t l = 0; l < kLanes; ++l) {
      t.piece_joint[p][l] = std::int32_t(p * kPieceJoints + l / 4);
    }
  }
  for (std::size_t l = 0; l < kLanes; ++l) {
    t.pair_joint[l] = std::int32_t(l % 2 == 0 ? l / 4 : kPieceJoints + l / 4);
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

// AVX-512 and its later variants, where the kernel uses a few intrinsics Highway 1.0 lacks.
#undef INBETWEEN_AVX512
#if HWY_ARCH_X86 && HWY_TARGET <= HWY_AVX3
#define INBETWEEN_AVX512 1
#else
#define INBETWEEN_AVX512 0
#endif

HWY_INLINE Indices FlatJoint(std::size_t v) {
  return hn::SetTableIndices(D(), kTables.flat_joint[v]);
}
HWY_INLINE Indices PieceJoint(std::size_t p) {
  return hn::SetTableIndices(D(), kTables.piece_joint[p]);
}
HWY_INLINE M MaskOf(const std::int32_t* lanes) {
  return hn::RebindMask(D(), hn::Ne(hn::Load(DI(), lanes), hn::Zero(DI())));
}

// 1 / x and 1 / √x. On x86 the hardware estimates (≤ 2⁻¹² relative, 2⁻¹⁴ on AVX-512) plus one
// Newton step are good to about 1e-7 at any magnitude, where a 16-lane division or square root
// costs ten or more cycles. NEON's estimates are coarser, so elsewhere the exact operations.
template <class VV>
HWY_INLINE VV Reciprocal(VV x) {
  const hn::DFromV<VV> d;
#if HWY_ARCH_X86 && HWY_TARGET != HWY_EMU128
  const VV r = hn::ApproximateReciprocal(x);
  return hn::Mul(r, hn::NegMulAdd(x, r, hn::Set(d, 2.0f)));
#else
  return hn::Div(hn::Set(d, 1.0f), x);
#endif
}

template <class VV>
HWY_INLINE VV ReciprocalSqrt(VV x) {
  const hn::DFromV<VV> d;
#if HWY_ARCH_X86 && HWY_TARGET != HWY_EMU128
  const VV r = hn::ApproximateReciprocalSqrt(x);
  return hn::Mul(r, hn::NegMulAdd(hn::Mul(x, hn::Set(d, 0.5f)), hn::Mul(r, r), hn::Set(d, 1.5f)));
#else
  return hn::Div(hn::Set(d, 1.0f), hn::Sqrt(x));
#endif
}

// For a partial slerp slerp(identity, d, w) = (k · d.xyz, cos_a) of a unit quaternion d on the
// positive hemisphere (cos_half = d.w ≥ 0, sin_half = |d.xyz|) and w in [0, 1]. The half angle
// θ = atan2(sin_half, cos_half) is in [0, π/2], so wθ is too, where a Taylor series to the 11th
// (sin) and 12th (cos) power is good to 6e-8.
template <class VV>
HWY_INLINE void PartialRotationFactors(VV cos_half, VV sin_half, VV w, VV& k, VV& cos_a) {
  const hn::DFromV<VV> d;
  const VV zero = hn::Zero(d), one = hn::Set(d, 1.0f);
  // atan2(s, c) for s, c ≥ 0 from atan of a ratio in [0, 1].
  const VV small = hn::Min(sin_half, cos_half), large = hn::Max(sin_half, cos_half);
  const VV atan_ratio = hn::Atan(d, hn::Div(small, large));
  const VV half = hn::IfThenElse(hn::Gt(sin_half, cos_half),
                                 hn::Sub(hn::Set(d, 1.57079632679489662f), atan_ratio),
                                 atan_ratio);
  const VV a = hn::Mul(w, half), a2 = hn::Mul(a, a);
  VV sin_poly = hn::Set(d, -1.0f / 39916800.0f);
  sin_poly = hn::MulAdd(sin_poly, a2, hn::Set(d, 1.0f / 362880.0f));
  sin_poly = hn::MulAdd(sin_poly, a2, hn::Set(d, -1.0f / 5040.0f));
  sin_poly = hn::MulAdd(sin_poly, a2, hn::Set(d, 1.0f / 120.0f));
  sin_poly = hn::MulAdd(sin_poly, a2, hn::Set(d, -1.0f / 6.0f));
  sin_poly = hn::MulAdd(sin_poly, a2, one);
  const VV sin_a = hn::Mul(sin_poly, a);
  cos_a = hn::Set(d, 1.0f / 479001600.0f);
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, -1.0f / 3628800.0f));
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, 1.0f / 40320.0f));
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, -1.0f / 720.0f));
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, 1.0f / 24.0f));
  cos_a = hn::MulAdd(cos_a, a2, hn::Set(d, -0.5f));
  cos_a = hn::MulAdd(cos_a, a2, one);
  // sin(wθ) / sin θ; where sin θ is 0 the axis is 0 too and any finite factor will do.
  const auto no_axis = hn::Eq(sin_half, zero);
  k = hn::IfThenZeroElse(no_axis, hn::Div(sin_a, hn::IfThenElse(no_axis, one, sin_half)));
}

// The block's joint weights of a masked layer (layer weight × mask weight) in lanes
// [0, kBlockJoints), and on AVX-512 again in [8, 16) (the layout of the additive math's halves).
HWY_INLINE V BlockWeights(const BlendLayer& layer, std::size_t first) {
  const D d;
  const float* mask = layer.joint_weights.data() + first;
#if INBETWEEN_AVX512
  const V weights{_mm512_broadcast_f32x8(_mm256_loadu_ps(mask))};
#else
  const hn::Half<D> dh;
  const V weights = hn::ZeroExtendVector(d, hn::LoadU(dh, mask));
#endif
  return hn::Mul(hn::Set(d, layer.weight), weights);
}

// The block's rotations, kPieceJoints to a vector, one per 128-bit block.
struct Rotations {
  V piece[kPieceVectors];
};
// Per-joint values spread over each joint's 128-bit block.
struct RotationWeights {
  V piece[kPieceVectors];
};

HWY_INLINE RotationWeights SpreadWeights(V weights) {
  RotationWeights w;
  for (std::size_t k = 0; k < kPieceVectors; ++k) {
    w.piece[k] = hn::TableLookupLanes(weights, PieceJoint(k));
  }
  return w;
}

HWY_INLINE RotationWeights UniformWeights(V weight) { return {{weight, weight}}; }
HWY_INLINE Rotations ZeroRotations() { return {{hn::Zero(D()), hn::Zero(D())}}; }

// The 4 floats at p[0], p[10], p[20], … (one joint's rotation each), one per 128-bit block.
template <class DD>
HWY_INLINE hn::Vec<DD> LoadPieces(DD d, const float* p) {
  if constexpr (hn::MaxLanes(DD()) == 4) {
    return hn::LoadU(d, p);
  } else {
    const hn::Half<DD> dh;
    constexpr std::size_t half_joints = hn::MaxLanes(DD()) / 8;
    return hn::Combine(d, LoadPieces(dh, p + half_joints * kFloatsPerJoint), LoadPieces(dh, p));
  }
}

// Stores each 128-bit block of v at p[0], p[10], p[20], ….
template <class DD>
HWY_INLINE void StorePieces(DD d, hn::Vec<DD> v, float* p) {
  if constexpr (hn::MaxLanes(DD()) == 4) {
    hn::StoreU(v, d, p);
  } else {
    const hn::Half<DD> dh;
    constexpr std::size_t half_joints = hn::MaxLanes(DD()) / 8;
    StorePieces(dh, hn::LowerHalf(dh, v), p);
    StorePieces(dh, hn::UpperHalf(dh, v), p + half_joints * kFloatsPerJoint);
  }
}


HWY_INLINE Rotations LoadRotations(const float* p) {
  Rotations r;
  for (std::size_t k = 0; k < kPieceVectors; ++k) {
    r.piece[k] = LoadPieces(D(), p + k * kPieceJoints * kFloatsPerJoint + 3);
  }
  return r;
}

// The 4-lane dot product of each block, in every lane of that block.
HWY_INLINE V BlockDot(V a, V b) {
  V p = hn::Mul(a, b);
  p = hn::Add(p, hn::Shuffle2301(p));
  return hn::Add(p, hn::Shuffle1032(p));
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

HWY_INLINE V NormalizedPieces(V q) { return hn::Mul(q, ReciprocalSqrt(BlockDot(q, q))); }

// The dot products of both piece vectors' quaternions in one vector: block k holds those of a
// and b's block k as [a · b of piece 0, of piece 1, piece 0, piece 1]. One reduction for the two
// (interleave, add, shuffle, add) rather than two shuffles and two adds each.
HWY_INLINE V PairDot(const Rotations& a, const Rotations& b) {
  const V p0 = hn::Mul(a.piece[0], b.piece[0]), p1 = hn::Mul(a.piece[1], b.piece[1]);
  const V q = hn::Add(hn::InterleaveLower(p0, p1), hn::InterleaveUpper(D(), p0, p1));
  return hn::Add(q, hn::Shuffle1032(q));
}

// A block of joints as the kernel holds it (see the top of the file).
struct Block {
  V flat[kFlatVectors];
  Rotations rotation;
};

HWY_INLINE void LoadBlock(const Transform* pose, std::size_t first, Block& b) {
  const D d;
  const float* p = &pose[first].translation.x;
  for (std::size_t v = 0; v < kFlatVectors; ++v) b.flat[v] = hn::LoadU(d, p + v * kLanes);
  b.rotation = LoadRotations(p);
}

HWY_INLINE void StoreBlock(Block& b, Transform* pose, std::size_t first) {
  const D d;
  float* p = &pose[first].translation.x;
  for (std::size_t v = 0; v < kFlatVectors; ++v) hn::StoreU(b.flat[v], d, p + v * kLanes);
  // Over the stray rotation lanes the flat stores wrote.
  for (std::size_t k = 0; k < kPieceVectors; ++k) {
    StorePieces(d, b.rotation.piece[k], p + k * kPieceJoints * kFloatsPerJoint + 3);
  }
}

// acc += w x, w with the sign of the dot product of the joint's hemisphere rotation and x
// (flipped where the dot's sign bit is set); the weights come in PairDot's layout, so that one
// sign operation serves both piece vectors. With kTrackFirst, joints that had no contributor yet
// and have one in x (w > 0) take x as their hemisphere; have_first holds lanes of 0 or all ones
// (a mask kept as a vector).
template <bool kTrackFirst>
HWY_INLINE void AccumulateRotations(V pair_weights, const Rotations& x, Rotations& hemisphere,
                                    Rotations& have_first, Rotations& acc) {
  if constexpr (kTrackFirst) {
    const V w[kPieceVectors] = {hn::Broadcast<0>(pair_weights), hn::Broadcast<1>(pair_weights)};
    for (std::size_t k = 0; k < kPieceVectors; ++k) {
      const auto take =
          hn::AndNot(hn::MaskFromVec(have_first.piece[k]), hn::Gt(w[k], hn::Zero(D())));
      hemisphere.piece[k] = hn::IfThenElse(take, x.piece[k], hemisphere.piece[k]);
      have_first.piece[k] = hn::Or(have_first.piece[k], hn::VecFromMask(D(), take));
    }
  }
  const V signed_w =
      hn::Xor(pair_weights, hn::And(PairDot(hemisphere, x), hn::SignBit(D())));
  acc.piece[0] = hn::MulAdd(hn::Broadcast<0>(signed_w), x.piece[0], acc.piece[0]);
  acc.piece[1] = hn::MulAdd(hn::Broadcast<1>(signed_w), x.piece[1], acc.piece[1]);
}

HWY_INLINE Rotations MulRotations(const RotationWeights& w, const Rotations& x) {
  Rotations r;
  for (std::size_t k = 0; k < kPieceVectors; ++k) r.piece[k] = hn::Mul(w.piece[k], x.piece[k]);
  return r;
}

HWY_INLINE void Normalize(Rotations& q) {
  const V inverse = ReciprocalSqrt(PairDot(q, q));
  q.piece[0] = hn::Mul(q.piece[0], hn::Broadcast<0>(inverse));
  q.piece[1] = hn::Mul(q.piece[1], hn::Broadcast<1>(inverse));
}

// a where the joint's `select` value is > 0, else b.
HWY_INLINE void SelectWherePositive(const RotationWeights& select, const Rotations& a,
                                    Rotations& b) {
  const V zero = hn::Zero(D());
  for (std::size_t k = 0; k < kPieceVectors; ++k) {
    b.piece[k] = hn::IfThenElse(hn::Gt(select.piece[k], zero), a.piece[k], b.piece[k]);
  }
}

// out · slerp(identity, r⁻¹ x, w), normalised: an additive layer's rotations. `weights` are the
// joints' weights as BlockWeights gives them, `w` the same spread over the pieces.
HWY_INLINE Rotations AdditiveRotations(V weights, const RotationWeights& w, const Rotations& x,
                                       const Rotations& r, const Rotations& out) {
#if INBETWEEN_AVX512
  // As structure of arrays, 8 joints a vector rather than 4 lanes per joint: the partial slerp's
  // atan, sin and cos are most of the work. [x | y] and [z | w] of the 8 joints to and from the
  // pieces are a permute each.
  (void)w;
  using D8 = hn::Half<D>;
  using V8 = hn::Vec<D8>;
  const D8 d8;
  struct Quat {
    V8 x, y, z, w;
  };
  auto split = [&](const Rotations& q) {
    const __m512i xy_of_pieces =
        _mm512_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28, 1, 5, 9, 13, 17, 21, 25, 29);
    const __m512i zw_of_pieces =
        _mm512_setr_epi32(2, 6, 10, 14, 18, 22, 26, 30, 3, 7, 11, 15, 19, 23, 27, 31);
    const V xy{_mm512_permutex2var_ps(q.piece[0].raw, xy_of_pieces, q.piece[1].raw)};
    const V zw{_mm512_permutex2var_ps(q.piece[0].raw, zw_of_pieces, q.piece[1].raw)};
    return Quat{hn::LowerHalf(d8, xy), hn::UpperHalf(d8, xy), hn::LowerHalf(d8, zw),
                hn::UpperHalf(d8, zw)};
  };
  // a · b.
  auto mul = [](const Quat& a, const Quat& b) {
    return Quat{
        hn::MulAdd(a.w, b.x, hn::MulAdd(a.x, b.w, hn::NegMulAdd(a.z, b.y, hn::Mul(a.y, b.z)))),
        hn::MulAdd(a.w, b.y, hn::MulAdd(a.y, b.w, hn::NegMulAdd(a.x, b.z, hn::Mul(a.z, b.x)))),
        hn::MulAdd(a.w, b.z, hn::MulAdd(a.z, b.w, hn::NegMulAdd(a.y, b.x, hn::Mul(a.x, b.y)))),
        hn::NegMulAdd(a.x, b.x,
                      hn::NegMulAdd(a.y, b.y, hn::NegMulAdd(a.z, b.z, hn::Mul(a.w, b.w))))};
  };
  auto normalized = [](const Quat& q) {
    const V8 n = ReciprocalSqrt(
        hn::MulAdd(q.x, q.x, hn::MulAdd(q.y, q.y, hn::MulAdd(q.z, q.z, hn::Mul(q.w, q.w)))));
    return Quat{hn::Mul(q.x, n), hn::Mul(q.y, n), hn::Mul(q.z, n), hn::Mul(q.w, n)};
  };
  Quat conjugate = split(r);
  conjugate.x = hn::Neg(conjugate.x);
  conjugate.y = hn::Neg(conjugate.y);
  conjugate.z = hn::Neg(conjugate.z);
  Quat delta = normalized(mul(conjugate, split(x)));
  // Onto the positive hemisphere: the shortest arc.
  const V8 flip = hn::And(delta.w, hn::SignBit(d8));
  delta = {hn::Xor(delta.x, flip), hn::Xor(delta.y, flip), hn::Xor(delta.z, flip),
           hn::Xor(delta.w, flip)};
  const V8 sin_half = hn::Sqrt(
      hn::MulAdd(delta.x, delta.x, hn::MulAdd(delta.y, delta.y, hn::Mul(delta.z, delta.z))));
  V8 factor, cos_a;
  PartialRotationFactors(delta.w, sin_half, hn::LowerHalf(d8, weights), factor, cos_a);
  const Quat partial{hn::Mul(factor, delta.x), hn::Mul(factor, delta.y),
                     hn::Mul(factor, delta.z), cos_a};
  const Quat q = normalized(mul(split(out), partial));
  const V xy = hn::Combine(D(), q.y, q.x), zw = hn::Combine(D(), q.w, q.z);
  // Joint m's x, y, z, w in block m % 4 of piece m / 4.
  const __m512i piece0 =
      _mm512_setr_epi32(0, 8, 16, 24, 1, 9, 17, 25, 2, 10, 18, 26, 3, 11, 19, 27);
  const __m512i piece1 =
      _mm512_setr_epi32(4, 12, 20, 28, 5, 13, 21, 29, 6, 14, 22, 30, 7, 15, 23, 31);
  return {{V{_mm512_permutex2var_ps(xy.raw, piece0, zw.raw)},
           V{_mm512_permutex2var_ps(xy.raw, piece1, zw.raw)}}};
#else
  (void)weights;
  const D d;
  const V conjugate_sign = hn::Load(d, kTables.sign_conjugate);
  const M is_w = MaskOf(kTables.is_w);
  Rotations result;
  for (std::size_t k = 0; k < kPieceVectors; ++k) {
    V delta = NormalizedPieces(QuatMul(hn::Xor(r.piece[k], conjugate_sign), x.piece[k]));
    delta = hn::Xor(delta, hn::And(hn::Broadcast<3>(delta), hn::SignBit(d)));
    const V sin_half = hn::Sqrt(BlockDot(hn::IfThenZeroElse(is_w, delta), delta));
    V factor, cos_a;
    PartialRotationFactors(hn::Broadcast<3>(delta), sin_half, w.piece[k], factor, cos_a);
    const V partial = hn::IfThenElse(is_w, cos_a, hn::Mul(factor, delta));
    result.piece[k] = NormalizedPieces(QuatMul(out.piece[k], partial));
  }
  return result;
#endif
}

// Applies additive layer `layer` to the block's blended pose (joints from `first`).
HWY_INLINE void ApplyAdditive(const BlendLayer& layer, std::size_t first, Block& b) {
  const D d;
  const V zero = hn::Zero(d), one = hn::Set(d, 1.0f);
  const bool masked = !layer.joint_weights.empty();
  const V weights = masked ? BlockWeights(layer, first) : hn::Set(d, layer.weight);
  // A mask that leaves out the whole block changes nothing in it.
  if (masked && hn::AllFalse(d, hn::Gt(weights, zero))) return;
  Block x, r;
  LoadBlock(layer.local.data(), first, x);
  LoadBlock(layer.reference.data(), first, r);
  // Translations: t + w (x − r). Scales: s · (1 + w (x / r − 1)) = s + w · s (x / r − 1), with
  // x / r taken as 1 where r is 0.
  for (std::size_t v = 0; v < kFlatVectors; ++v) {
    const V w = masked ? hn::TableLookupLanes(weights, FlatJoint(v)) : weights;
    const auto zero_reference = hn::Eq(r.flat[v], zero);
    const V ratio = hn::Div(x.flat[v], hn::IfThenElse(zero_reference, one, r.flat[v]));
    const V scale_step =
        hn::Mul(b.flat[v], hn::IfThenZeroElse(zero_reference, hn::Sub(ratio, one)));
    const V step = hn::IfThenElse(MaskOf(kTables.flat_is_scale[v]), scale_step,
                                  hn::Sub(x.flat[v], r.flat[v]));
    b.flat[v] = hn::MulAdd(w, step, b.flat[v]);
  }
  const RotationWeights w = masked ? SpreadWeights(weights) : UniformWeights(weights);
  // Joints the layer does not reach keep their rotation exactly, as the reference's do.
  SelectWherePositive(w, AdditiveRotations(weights, w, x.rotation, r.rotation, b.rotation),
                      b.rotation);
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
  Rotations hemisphere, have_first;
  V total = zero;  // per joint, lanes [0, kBlockJoints)
  std::size_t i = first_layer;
  if constexpr (kUniformFirst) {
    const BlendLayer& layer = layers[i++];
    const V w = hn::Set(d, layer.weight);
    LoadBlock(layer.local.data(), first, x);
    for (std::size_t v = 0; v < kFlatVectors; ++v) acc.flat[v] = hn::Mul(w, x.flat[v]);
    hemisphere = x.rotation;
    acc.rotation = MulRotations(UniformWeights(w), x.rotation);
    total = w;
  } else {
    for (std::size_t v = 0; v < kFlatVectors; ++v) acc.flat[v] = zero;
    acc.rotation = hemisphere = have_first = ZeroRotations();
  }
  for (; i < layer_count; ++i) {
    const BlendLayer& layer = layers[i];
    if (layer.mode != BlendMode::kOverride || !(layer.weight > 0.0f)) continue;
    if (layer.joint_weights.empty()) {
      LoadBlock(layer.local.data(), first, x);
      const V w = hn::Set(d, layer.weight);
      for (std::size_t v = 0; v < kFlatVectors; ++v) {
        acc.flat[v] = hn::MulAdd(w, x.flat[v], acc.flat[v]);
      }
      AccumulateRotations<!kUniformFirst>(w, x.rotation, hemisphere, have_first, acc.rotation);
      total = hn::Add(total, w);
    } else {
      const V weights = BlockWeights(layer, first);
      // A mask that leaves out the whole block (a lower-body joint under an upper-body mask)
      // contributes nothing, as the reference skips a joint of weight 0.
      if (hn::AllFalse(d, hn::Gt(weights, zero))) continue;
      LoadBlock(layer.local.data(), first, x);
      for (std::size_t v = 0; v < kFlatVectors; ++v) {
        acc.flat[v] =
            hn::MulAdd(hn::TableLookupLanes(weights, FlatJoint(v)), x.flat[v], acc.flat[v]);
      }
      AccumulateRotations<!kUniformFirst>(
          hn::TableLookupLanes(weights, hn::SetTableIndices(d, kTables.pair_joint)), x.rotation,
          hemisphere, have_first, acc.rotation);
      total = hn::Add(total, weights);
    }
  }
  // Normalise: translations and scales by the total weight, rotations to unit length.
  const V inverse = Reciprocal(total);
  for (std::size_t v = 0; v < kFlatVectors; ++v) {
    acc.flat[v] = hn::Mul(acc.flat[v], hn::TableLookupLanes(inverse, FlatJoint(v)));
  }
  Normalize(acc.rotation);
  if constexpr (!kUniformFirst) {
    // Joints no override layer reaches: their lanes above are 0 / 0.
    Block rest;
    LoadBlock(rest_pose, first, rest);
    for (std::size_t v = 0; v < kFlatVectors; ++v) {
      const auto reached = hn::Gt(hn::TableLookupLanes(total, FlatJoint(v)), zero);
      acc.flat[v] = hn::IfThenElse(reached, acc.flat[v], rest.flat[v]);
    }
    SelectWherePositive(SpreadWeights(total), acc.rotation, rest.rotation);
    acc.rotation = rest.rotation;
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
    has_additive =
        has_additive || (layers[i].mode == BlendMode::kAdditive && layers[i].weight > 0.0f);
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
