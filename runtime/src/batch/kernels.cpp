// The SIMD kernels of the batch evaluator, compiled once per instruction set by Highway.
//
// Why Highway (1.0.3, a Debian package we already depend on) and not a dispatch of our own:
// it detects what the CPU *and the OS* support (AVX-512 needs the OS to save its registers,
// which __builtin_cpu_supports does not check), compiles this one file for SSE4, AVX2, AVX-512,
// NEON and a portable fallback with the right per-function target attributes, and its ops map
// one to one onto the intrinsics we would write by hand, so the kernels read as plain vector math
// and run unchanged on an ARM64 machine. We use its targets but not its global dispatch state:
// the table at the end maps each compiled target to its kernels, so a test can force any target
// without touching Highway's process-wide choice.
//
// Only the output stores use raw intrinsics (extracting one 128-bit block straight to memory,
// which Highway 1.0.3 has no op for); every other target takes the portable path.

// Every target Highway can reach here, the portable fallback included (our scalar fallback:
// HWY_SCALAR, one lane per vector, when the compiler is older than GCC 12.3, for which Highway
// 1.0.3 marks its 128-bit emulation EMU128 broken; EMU128 otherwise), except SSSE3 (SSE4 supersedes
// it on every x86-64 that has either) and SVE, whose sizeless vectors cannot live in the arrays
// this file uses.
#ifndef HWY_COMPILE_ALL_ATTAINABLE
#define HWY_COMPILE_ALL_ATTAINABLE
#endif
#ifndef HWY_DISABLED_TARGETS
#define HWY_DISABLED_TARGETS (HWY_SSSE3 | HWY_SVE | HWY_SVE2 | HWY_SVE_256 | HWY_SVE2_128)
#endif

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "kernels.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include <cstring>

#include "layout.h"
#include "sampling_steps.h"

HWY_BEFORE_NAMESPACE();
namespace inbetween::batch::detail::HWY_NAMESPACE {
namespace {

namespace hn = hwy::HWY_NAMESPACE;

// At most one block (16 lanes) per vector; AVX2 runs a block as 2 groups, 128-bit targets as 4.
using D = hn::CappedTag<float, kLanes>;
using V = hn::Vec<D>;
using DI = hn::RebindToSigned<D>;
using VI = hn::Vec<DI>;
using DU = hn::RebindToUnsigned<D>;
using VU = hn::Vec<DU>;
using M = hn::Mask<D>;
using MI = hn::Mask<DI>;

// ---------------------------------------------------------------------------------------------
// Math

// 1 / √x for x near 1 (squared norms of blended unit quaternions, ≥ 0.5). On x86 the hardware
// estimate (relative error ≤ 2⁻¹² for SSE/AVX, 2⁻¹⁴ for AVX-512) plus one Newton step is good to
// about 1e-7; elsewhere the estimate may be coarser, so take the exact quotient.
HWY_INLINE V InvSqrt(D d, V x) {
#if HWY_ARCH_X86 && HWY_TARGET != HWY_EMU128 && HWY_TARGET != HWY_SCALAR
  const V r = hn::ApproximateReciprocalSqrt(x);
  const V half_x = hn::Mul(x, hn::Set(d, 0.5f));
  return hn::Mul(r, hn::NegMulAdd(half_x, hn::Mul(r, r), hn::Set(d, 1.5f)));
#else
  return hn::Div(hn::Set(d, 1.0f), hn::Sqrt(x));
#endif
}

// out = ±q / |q| (norm2 = |q|², the sign bits from sign_bits). On x86 the hardware estimate of
// 1/√x plus one Newton step r(3 − x r²)/2. (Multiplying q by r beside the refinement shortens the
// chain by one step but costs four more products; with many instances or joints a pose is bound by
// instructions, not latency, and the shorter chain measured slower there.)
HWY_INLINE void Normalize(D d, const V* q, V norm2, VU sign_bits, V* out) {
  const V scale = hn::Xor(InvSqrt(d, norm2), hn::BitCast(d, sign_bits));
  for (int i = 0; i < 4; ++i) out[i] = hn::Mul(q[i], scale);
}

// 1 / x for key intervals x > 0. On x86 the hardware estimate (≤ 2⁻¹² or 2⁻¹⁴ relative) plus one
// Newton step is good to about 1e-7 and costs a few cycles, where a division of 16 floats costs
// ten or more; elsewhere the exact quotient.
HWY_INLINE V Reciprocal(D d, V x) {
#if HWY_ARCH_X86 && HWY_TARGET != HWY_EMU128 && HWY_TARGET != HWY_SCALAR
  const V r = hn::ApproximateReciprocal(x);
  return hn::Mul(r, hn::NegMulAdd(x, r, hn::Set(d, 2.0f)));
#else
  return hn::Div(hn::Set(d, 1.0f), x);
#endif
}

// S(w) = sin(√w) / √w for w ∈ [0, (π/2)²], to 4.3e-9 (mpmath.chebyfit, near-minimax), by
// Estrin's scheme.
HWY_INLINE V Sinc(D d, V w) {
  const V w2 = hn::Mul(w, w);
  const V p01 = hn::MulAdd(hn::Set(d, -1.666665794e-01f), w, hn::Set(d, 9.999999957e-01f));
  const V p23 = hn::MulAdd(hn::Set(d, -1.980901107e-04f), w, hn::Set(d, 8.333050087e-03f));
  const V p24 = hn::MulAdd(hn::Set(d, 2.605092958e-06f), w2, p23);
  return hn::MulAdd(p24, w2, p01);
}

// SLERP weights without trigonometric calls or a division.
//
// For unit quaternions a, b with d = a·b ∈ [0, 1] (the build put consecutive keys on one
// hemisphere) and θ = acos d ∈ [0, π/2], SLERP is (sin((1−s)θ) a + sin(sθ) b) / sin θ. The result
// is normalised afterwards anyway, so only the ratio of the two weights matters, and dividing both
// by θ gives weights (1−s)·S((1−s)²θ²) and s·S(s²θ²) with S(w) = sin(√w)/√w, which is smooth in w.
// θ² comes from the half-angle identity acos d = 2 asin √((1−d)/2): with y = 2 − 2d ∈ [0, 2],
// θ² = y · A(y)² where A(y) = asin(√(y/4)) / √(y/4). A and S are polynomials fitted with
// mpmath.chebyfit (near-minimax): A to 1.4e-7 on y ∈ [0, 2], S to 4.3e-9 on w ∈ [0, (π/2)²].
// Both errors change the weight ratio by less than float rounding does, so the result is SLERP
// to float precision for any angle up to keys 180° apart (θ = π/2), and exactly lerp at θ = 0.
HWY_INLINE void SlerpWeights(D d, V dot, V s, V one_minus_s, V& wa, V& wb) {
  // Few joints mean few lane groups, and then this chain's latency, not the number of
  // instructions, is what a pose costs: the polynomials are evaluated by Estrin's scheme (powers
  // beside partial sums) rather than Horner's, and s² y, (1 − s)² y are formed beside A(y).
  const V y = hn::Max(hn::NegMulAdd(hn::Set(d, 2.0f), dot, hn::Set(d, 2.0f)), hn::Zero(d));
  const V y2 = hn::Mul(y, y);
  const V y4 = hn::Mul(y2, y2);
  const V a01 = hn::MulAdd(hn::Set(d, 4.166273817e-02f), y, hn::Set(d, 1.000000081e+00f));
  const V a23 = hn::MulAdd(hn::Set(d, 6.094810114e-04f), y, hn::Set(d, 4.718215974e-03f));
  const V a45 = hn::MulAdd(hn::Set(d, -5.234688665e-05f), y, hn::Set(d, 2.349799324e-04f));
  const V a03 = hn::MulAdd(a23, y2, a01);
  const V a46 = hn::MulAdd(hn::Set(d, 2.440230559e-05f), y2, a45);
  const V a = hn::MulAdd(a46, y4, a03);
  const V a2 = hn::Mul(a, a);
  // θ² = y · A(y)²; u = s² θ², v = (1 − s)² θ².
  const V u = hn::Mul(hn::Mul(hn::Mul(s, s), y), a2);
  const V v = hn::Mul(hn::Mul(hn::Mul(one_minus_s, one_minus_s), y), a2);
  wa = hn::Mul(one_minus_s, Sinc(d, v));
  wb = hn::Mul(s, Sinc(d, u));
}

// ---------------------------------------------------------------------------------------------
// Key access: rows of the two keys around the time, for one group of lanes.

// Grid blocks (and the segments cached for free blocks): every lane's row at one place, so a row
// is one load. Unaligned loads: a narrow block's rows (Block::lane_stride 4 or 8) are 16 or 32
// bytes apart. SignBits: the hemisphere flag of each lane's key k0 as a sign bit (layout.h).
// kStride: the row stride when known at compile time (full blocks and cached segments: kLanes,
// whose rows are then constant offsets), 0 to read it from `stride`.
template <std::size_t kStride = 0, bool kAngles = false>
struct GridRows {
  // θ² of the segment, stored with the keys (Block::angles).
  static constexpr bool kAngleRow = kAngles;
  const float* a;                // key k0, row 0, first lane of the group
  const float* b;                // key k1
  std::size_t stride;            // floats from one row to the next
  const float* angle = nullptr;  // kAngles: the segment's θ², first lane of the group
  HWY_INLINE std::size_t Stride() const { return kStride != 0 ? kStride : stride; }
  HWY_INLINE V Theta2(D d) const { return hn::LoadU(d, angle); }
  HWY_INLINE V A(D d, int row) const { return hn::LoadU(d, a + std::size_t(row) * Stride()); }
  HWY_INLINE V B(D d, int row) const { return hn::LoadU(d, b + std::size_t(row) * Stride()); }
  HWY_INLINE VU SignBits(D d) const { return hn::ShiftLeft<31>(hn::BitCast(DU(), A(d, 3))); }
  static constexpr float kRawScale = 1.0f;
  HWY_INLINE V RawA(D d, int row) const { return A(d, row); }
  HWY_INLINE V RawB(D d, int row) const { return B(d, row); }
};

// Quantized vec3 rows: uint16 codes decoded as offset + code · scale (per row and lane).
struct QuantizedVec3Rows {
  const std::uint16_t* a;
  const std::uint16_t* b;
  const float* offset;  // row 0, first lane of the group; scale rows follow the offset rows
  const float* scale;
  std::size_t stride;
  HWY_INLINE V Decode(D d, const std::uint16_t* q, int row) const {
    const hn::Rebind<std::uint16_t, D> d16;
    const std::size_t at = std::size_t(row) * stride;
    const V code = hn::ConvertTo(d, hn::BitCast(DI(), hn::PromoteTo(DU(), hn::LoadU(d16, q + at))));
    return hn::MulAdd(code, hn::LoadU(d, scale + at), hn::LoadU(d, offset + at));
  }
  HWY_INLINE V A(D d, int row) const { return Decode(d, a, row); }
  HWY_INLINE V B(D d, int row) const { return Decode(d, b, row); }
};

// Quantized rotation rows: int16 codes of components, c = code / 32767; the lowest bit of w's code
// is the hemisphere flag.
struct QuantizedQuatRows {
  static constexpr bool kAngleRow = false;
  const std::uint16_t* a;
  const std::uint16_t* b;
  std::size_t stride;
  HWY_INLINE VI Code(const std::uint16_t* q, int row) const {
    const hn::Rebind<std::int16_t, D> d16;
    const auto* codes = reinterpret_cast<const std::int16_t*>(q + std::size_t(row) * stride);
    return hn::PromoteTo(DI(), hn::LoadU(d16, codes));
  }
  static constexpr float kRawScale = 1.0f / 32767.0f;
  HWY_INLINE V RawA(D d, int row) const { return hn::ConvertTo(d, Code(a, row)); }
  HWY_INLINE V RawB(D d, int row) const { return hn::ConvertTo(d, Code(b, row)); }
  HWY_INLINE V Decode(D d, const std::uint16_t* q, int row) const {
    return hn::Mul(hn::ConvertTo(d, Code(q, row)), hn::Set(d, kRawScale));
  }
  HWY_INLINE V A(D d, int row) const { return Decode(d, a, row); }
  HWY_INLINE V B(D d, int row) const { return Decode(d, b, row); }
  HWY_INLINE VU SignBits(D) const { return hn::ShiftLeft<31>(hn::BitCast(DU(), Code(a, 3))); }
};

// Where in the segment each lane is: s, 1 − s and the Hermite basis (cubic blocks only).
// The constructor is spelled out: GCC 12 for aarch64 compiles an implicit one without the
// target's attributes and then refuses to inline Highway's vector constructors into it.
struct Param {
  HWY_INLINE explicit Param(D d)
      : s(hn::Zero(d)),
        one_minus_s(hn::Zero(d)),
        h00(hn::Zero(d)),
        h10(hn::Zero(d)),
        h01(hn::Zero(d)),
        h11(hn::Zero(d)),
        s2(hn::Zero(d)),
        one_minus_s2(hn::Zero(d)) {}
  V s, one_minus_s;
  V h00, h10, h01, h11;
  V s2, one_minus_s2;  // s², (1 − s)²: SLERP on grid keys that store their segment's angle
};

// ---------------------------------------------------------------------------------------------
// What one block kernel is specialised on, so that no per-lane-group branch is left in it.

template <LaneKind K, Interpolation I, bool kSlerp, bool kStrided, bool kQuant = false>
struct Traits {
  // Quantized keys (Block::quantized; grid blocks only).
  static constexpr bool kQuantized = kQuant;
  static constexpr LaneKind kKind = K;
  static constexpr int kComponents = K == LaneKind::kVec3 ? 3 : K == LaneKind::kQuat ? 4 : 1;
  // kStep, kLinear (kNlerp tracks too: they blend with lerp weights) or kCubic.
  static constexpr Interpolation kInterpolation = I;
  // Rotations: SLERP weights (else nlerp).
  static constexpr bool kSlerpWeights = kSlerp;
  // Lane l writes at out_index[0] + l · stride (Block::strided): no per-lane index load.
  static constexpr bool kStridedOut = kStrided;
  static constexpr int kStride = K == LaneKind::kScalar ? 1 : kTransformFloats;
};

// ---------------------------------------------------------------------------------------------
// Stores: lane l of a group writes its C floats to base + index[l], for lanes [0, count).

// Where lane l writes. `first` is base + index[0], read once up front: the intrinsic stores may
// alias anything, so an index read between them would be reloaded after every store.
template <int kStride, bool kStrided>
HWY_INLINE float* Destination(float* first, float* base, const std::int32_t* index, std::size_t l) {
  return kStrided ? first + kStride * l : base + index[l];
}

#if HWY_TARGET != HWY_SCALAR
// Transposes 4×4 within every 128-bit block: row vectors x, y, z, w in, and c[i] holds, in block g,
// the four rows of lane 4g + i.
HWY_INLINE void Transpose4(D d, V x, V y, V z, V w, V* c) {
  const hn::Repartition<double, D> d64;
  const V t0 = hn::InterleaveLower(d, x, y);  // x0 y0 x1 y1
  const V t1 = hn::InterleaveLower(d, z, w);  // z0 w0 z1 w1
  const V t2 = hn::InterleaveUpper(d, x, y);  // x2 y2 x3 y3
  const V t3 = hn::InterleaveUpper(d, z, w);  // z2 w2 z3 w3
  c[0] = hn::BitCast(d, hn::InterleaveLower(d64, hn::BitCast(d64, t0), hn::BitCast(d64, t1)));
  c[1] = hn::BitCast(d, hn::InterleaveUpper(d64, hn::BitCast(d64, t0), hn::BitCast(d64, t1)));
  c[2] = hn::BitCast(d, hn::InterleaveLower(d64, hn::BitCast(d64, t2), hn::BitCast(d64, t3)));
  c[3] = hn::BitCast(d, hn::InterleaveUpper(d64, hn::BitCast(d64, t2), hn::BitCast(d64, t3)));
}
#endif

#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL || HWY_TARGET == HWY_AVX2 || \
    HWY_TARGET == HWY_SSE4
template <int C>
HWY_INLINE void StoreQuad(float* dst, __m128 q) {
  if constexpr (C == 4) {
    _mm_storeu_ps(dst, q);
  } else {
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
    _mm_mask_storeu_ps(dst, 0x7, q);
#else
    _mm_storel_pi(reinterpret_cast<__m64*>(dst), q);
    _mm_store_ss(dst + 2, _mm_movehl_ps(q, q));
#endif
  }
}
#endif

// c from Transpose4; lanes 4g + i of the group get block g of c[i].
template <int C, int kStride, bool kStrided, bool kFull>
HWY_INLINE void StoreTransposed(D d, const V* c, const std::int32_t* index, std::size_t count,
                                float* base) {
  float* const first = base + index[0];
  auto dst = [&](std::size_t l) { return Destination<kStride, kStrided>(first, base, index, l); };
  auto valid = [&](std::size_t l) { return kFull || l < count; };
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
  (void)d;
  for (std::size_t i = 0; i < 4; ++i) {
    const __m512 r = c[i].raw;
    if (valid(i)) StoreQuad<C>(dst(i), _mm512_castps512_ps128(r));
    if (valid(i + 4)) StoreQuad<C>(dst(i + 4), _mm512_extractf32x4_ps(r, 1));
    if (valid(i + 8)) StoreQuad<C>(dst(i + 8), _mm512_extractf32x4_ps(r, 2));
    if (valid(i + 12)) StoreQuad<C>(dst(i + 12), _mm512_extractf32x4_ps(r, 3));
  }
#elif HWY_TARGET == HWY_AVX2
  (void)d;
  for (std::size_t i = 0; i < 4; ++i) {
    const __m256 r = c[i].raw;
    if (valid(i)) StoreQuad<C>(dst(i), _mm256_castps256_ps128(r));
    if (valid(i + 4)) StoreQuad<C>(dst(i + 4), _mm256_extractf128_ps(r, 1));
  }
#elif HWY_TARGET == HWY_SSE4
  (void)d;
  for (std::size_t i = 0; i < 4; ++i) {
    if (valid(i)) StoreQuad<C>(dst(i), c[i].raw);
  }
#elif HWY_TARGET != HWY_SCALAR
  alignas(64) float tmp[kLanes] = {};  // zeroed: GCC cannot see Store fill it
  const std::size_t n = hn::Lanes(d);
  for (std::size_t i = 0; i < 4; ++i) {
    hn::Store(c[i], d, tmp);
    for (std::size_t g = 0; 4 * g + i < n; ++g) {
      if (valid(4 * g + i)) std::memcpy(dst(4 * g + i), tmp + 4 * g, C * sizeof(float));
    }
  }
#else
  (void)d, (void)c, (void)count, (void)dst, (void)valid;
#endif
}

template <class T, bool kFull>
HWY_INLINE void StoreLanes(D d, const V* v, const std::int32_t* index, std::size_t count,
                           float* base) {
  constexpr int C = T::kComponents;
#if HWY_TARGET == HWY_SCALAR
  (void)d, (void)count;  // one lane, always valid
  for (int r = 0; r < C; ++r) base[index[0] + r] = hn::GetLane(v[r]);
#else
  if constexpr (C == 1) {
    if constexpr (T::kStridedOut && kFull) {
      hn::StoreU(v[0], d, base + index[0]);  // contiguous floats
    } else {
      alignas(64) float tmp[kLanes] = {};  // zeroed: GCC cannot see Store fill it
      hn::Store(v[0], d, tmp);
      float* const first = base + index[0];
      for (std::size_t l = 0; l < count; ++l) {
        *Destination<T::kStride, T::kStridedOut>(first, base, index, l) = tmp[l];
      }
    }
  } else {
    V c[4];
    Transpose4(d, v[0], v[1], v[2], C == 4 ? v[3] : v[2], c);
    StoreTransposed<C, T::kStride, T::kStridedOut, kFull>(d, c, index, count, base);
  }
#endif
}

// ---------------------------------------------------------------------------------------------
// Interpolation of one group of lanes: rows in, C result rows out.

template <int C, Interpolation I, class Rows>
HWY_INLINE void Interpolate(D d, const Rows& rows, const Param& p, V* out) {
  if constexpr (I == Interpolation::kStep) {
    for (int r = 0; r < C; ++r) out[r] = rows.A(d, r);
  } else if constexpr (I == Interpolation::kCubic) {
    for (int r = 0; r < C; ++r) {
      const V p0 = rows.A(d, r);
      const V m0 = rows.A(d, C + r);
      const V p1 = rows.B(d, r);
      const V m1 = rows.B(d, 2 * C + r);
      out[r] =
          hn::MulAdd(p.h00, p0, hn::MulAdd(p.h10, m0, hn::MulAdd(p.h01, p1, hn::Mul(p.h11, m1))));
    }
  } else {
    for (int r = 0; r < C; ++r) {
      out[r] = hn::MulAdd(rows.A(d, r), p.one_minus_s, hn::Mul(rows.B(d, r), p.s));
    }
  }
}

// Rotations. SLERP and nlerp keys were put on one hemisphere at build time; the result is then
// negated where the segment's first key was, so it equals the reference's component for
// component. That flag is the lowest mantissa bit of the key's w (see layout.h), so shifting
// w's bits left by 31 gives the sign bit to apply.
template <Interpolation I, bool kSlerp, class Rows>
HWY_INLINE void InterpolateQuat(D d, const Rows& rows, const Param& p, V* out) {
  if constexpr (I == Interpolation::kStep) {
    for (int r = 0; r < 4; ++r) out[r] = rows.A(d, r);
    return;
  } else {
    if constexpr (kSlerp && Rows::kAngleRow) {
      // θ² came with the keys, so the weights sin((1 − s)θ) / sin θ = (1 − s)·S((1 − s)²θ²) /
      // S(θ²) and sin(sθ) / sin θ = s·S(s²θ²) / S(θ²) are three polynomials side by side, and
      // SLERP of unit keys is unit: no normalisation follows (the result is unit to float
      // rounding, as the keys are: Track normalises every rotation key when it is built). Half
      // the dependency chain of the path below, which a pose of a few joints waits on. The keys
      // are read after the weights (AVX2 has 16 registers).
      const V theta2 = rows.Theta2(d);
      const V wa = hn::Mul(p.one_minus_s, Sinc(d, hn::Mul(p.one_minus_s2, theta2)));
      const V wb = hn::Mul(p.s, Sinc(d, hn::Mul(p.s2, theta2)));
      const V scale = hn::Xor(Reciprocal(d, Sinc(d, theta2)), hn::BitCast(d, rows.SignBits(d)));
      // The scale last: its reciprocal is the longest chain here.
      for (int r = 0; r < 4; ++r) {
        out[r] = hn::Mul(hn::MulAdd(rows.A(d, r), wa, hn::Mul(rows.B(d, r), wb)), scale);
      }
      return;
    }
    const DU du;
    V q[4];
    VU sign_bits = hn::Zero(du);
    if constexpr (I == Interpolation::kCubic) {
      Interpolate<4, I>(d, rows, p, q);
    } else {
      // Raw rows: quantized rows skip their decoding scale here, since the result is normalised
      // anyway; only the dot product, which the weights read, needs it (Rows::kRawScale²).
      V a[4], b[4];
      for (int r = 0; r < 4; ++r) a[r] = rows.RawA(d, r), b[r] = rows.RawB(d, r);
      sign_bits = rows.SignBits(d);
      V wa = p.one_minus_s, wb = p.s;
      if constexpr (kSlerp) {
        // Summed as a tree: two short chains rather than one long one.
        const V dot01 = hn::MulAdd(a[1], b[1], hn::Mul(a[0], b[0]));
        const V dot23 = hn::MulAdd(a[3], b[3], hn::Mul(a[2], b[2]));
        V dot = hn::Add(dot01, dot23);
        if constexpr (Rows::kRawScale != 1.0f) {
          dot = hn::Mul(dot, hn::Set(d, Rows::kRawScale * Rows::kRawScale));
        }
        SlerpWeights(d, dot, p.s, p.one_minus_s, wa, wb);
      }
      for (int r = 0; r < 4; ++r) q[r] = hn::MulAdd(a[r], wa, hn::Mul(b[r], wb));
    }
    const V norm2 = hn::Add(hn::MulAdd(q[1], q[1], hn::Mul(q[0], q[0])),
                            hn::MulAdd(q[3], q[3], hn::Mul(q[2], q[2])));
    Normalize(d, q, norm2, sign_bits, out);
  }
}

// count: valid lanes of the group, 1..Lanes(d). The interpolation is emitted once; only the
// stores differ for the last, partial group of a block.
template <class T, class Rows>
HWY_INLINE void EvaluateGroup(D d, const std::int32_t* out_index, std::size_t count,
                              const Rows& rows, const Param& p, float* base) {
  V out[4];
  if constexpr (T::kKind == LaneKind::kQuat) {
    InterpolateQuat<T::kInterpolation, T::kSlerpWeights>(d, rows, p, out);
  } else {
    Interpolate<T::kComponents, T::kInterpolation>(d, rows, p, out);
  }
  if (count == hn::Lanes(d)) {
    StoreLanes<T, true>(d, out, out_index, count, base);
  } else {
    StoreLanes<T, false>(d, out, out_index, count, base);
  }
}

template <class T>
HWY_INLINE float* OutputOf(const InstanceRun& run) {
  return T::kKind == LaneKind::kScalar ? run.floats : run.local;
}

// ---------------------------------------------------------------------------------------------
// Blocks. Each kernel samples a run of consecutive blocks with the same traits (and grid), so
// that its constants are set up once for all of them.

template <class T>
HWY_INLINE void GridBlock(D d, const Block& b, const GridSample& g, const Param& p, float* base) {
  const std::size_t n = hn::Lanes(d);
  const std::size_t stride = std::size_t(b.lane_stride);
  const std::size_t key_values = std::size_t(b.rows) * stride;
  const std::size_t a_at = std::size_t(g.k0) * key_values;
  const std::size_t b_at = std::size_t(g.k1) * key_values;
  const std::size_t lanes = b.lane_count;
  for (std::size_t h = 0; h < lanes; h += n) {
    const std::size_t valid = std::min(n, lanes - h);
    if constexpr (!T::kQuantized) {
      // Float SLERP blocks store each segment's angle (Block::angles).
      constexpr bool kAngles = T::kKind == LaneKind::kQuat &&
                               T::kInterpolation == Interpolation::kLinear && T::kSlerpWeights;
      const float* const angle = kAngles ? b.angles + std::size_t(g.segment) * stride + h : nullptr;
      if (stride == kLanes) {
        const GridRows<kLanes, kAngles> rows{b.keys + a_at + h, b.keys + b_at + h, stride, angle};
        EvaluateGroup<T>(d, b.out_index + h, valid, rows, p, base);
      } else {
        const GridRows<0, kAngles> rows{b.keys + a_at + h, b.keys + b_at + h, stride, angle};
        EvaluateGroup<T>(d, b.out_index + h, valid, rows, p, base);
      }
    } else if constexpr (T::kKind == LaneKind::kQuat) {
      const QuantizedQuatRows rows{b.qkeys + a_at + h, b.qkeys + b_at + h, stride};
      EvaluateGroup<T>(d, b.out_index + h, valid, rows, p, base);
    } else {
      const float* const offset = b.keys + h;
      const float* const scale = offset + std::size_t(b.rows) * stride;
      const QuantizedVec3Rows rows{b.qkeys + a_at + h, b.qkeys + b_at + h, offset, scale, stride};
      EvaluateGroup<T>(d, b.out_index + h, valid, rows, p, base);
    }
  }
}

template <class T, bool kStrided>
using WithStridedOut =
    Traits<T::kKind, T::kInterpolation, T::kSlerpWeights, kStrided, T::kQuantized>;

template <class T>
void GridBlocks(const Block* blocks, std::size_t count, const GridSample& g,
                const InstanceRun& run) {
  const D d;
  float* const base = OutputOf<T>(run);
  Param p(d);
  p.s = hn::Set(d, g.s);
  p.one_minus_s = hn::Set(d, 1.0f - g.s);
  if constexpr (T::kSlerpWeights) {
    p.s2 = hn::Set(d, g.s * g.s);
    p.one_minus_s2 = hn::Set(d, (1.0f - g.s) * (1.0f - g.s));
  }
  if constexpr (T::kInterpolation == Interpolation::kCubic) {
    p.h00 = hn::Set(d, g.h00);
    p.h10 = hn::Set(d, g.h10);
    p.h01 = hn::Set(d, g.h01);
    p.h11 = hn::Set(d, g.h11);
  }
  for (std::size_t i = 0; i < count; ++i) {
    // Strided output is a block's own property, not its run's: a clip's translations of
    // consecutive joints and of scattered ones share one kernel call.
    if constexpr (T::kKind == LaneKind::kScalar) {
      GridBlock<T>(d, blocks[i], g, p, base);
    } else if (blocks[i].strided) {
      GridBlock<WithStridedOut<T, true>>(d, blocks[i], g, p, base);
    } else {
      GridBlock<WithStridedOut<T, false>>(d, blocks[i], g, p, base);
    }
  }
}

// key · N for a small constant N ≥ 1, by shifts and adds.
template <int N>
HWY_INLINE VI MulConst(VI key) {
  if constexpr (N == 1) {
    return key;
  } else if constexpr (N % 2 == 0) {
    return hn::ShiftLeft<1>(MulConst<N / 2>(key));
  } else {
    return hn::Add(hn::ShiftLeft<1>(MulConst<N / 2>(key)), key);
  }
}

// Per-track-cursor blocks. For lanes [h, h + N) the context holds each lane's key k (−1: nothing
// cached yet), the times of k, of the next key kn and of the key after it (each clamped to the
// last key), and both keys' rows, laid out [t0][t1][t2][rows of k][rows of kn], each row kLanes
// floats. A frame whose time is still in every lane's cached segment reads nothing from the clip;
// otherwise lanes step forward over the one or two keys they crossed or, on a seek, search, and
// only the new keys and key times are gathered.
template <class T>
HWY_INLINE void FreeGroup(D d, const Block& b, const InstanceRun& run, std::size_t h, float* base) {
  const DI di;
  constexpr int kRows =
      T::kInterpolation == Interpolation::kCubic ? 3 * T::kComponents : T::kComponents;
  const V t_hi = hn::Set(d, run.time_hi);
  const V t_lo = hn::Set(d, run.time_lo);
  // Whether the instance time is at or after key time tk, exactly: t_hi − tk is exact when the
  // two are close (Sterbenz), so the sign of (t_hi − tk) + t_lo is the sign of t − tk.
  auto at_or_after = [&](V tk) { return hn::Ge(hn::Add(hn::Sub(t_hi, tk), t_lo), hn::Zero(d)); };
  const VI one = hn::Set(di, 1);
  const VI zero = hn::Zero(di);
  std::int32_t* const cursors = run.lane_cursors + b.cursor_offset + h;
  float* const segment = run.segments + b.segment_offset + h;
  float* const cached_t0 = segment;
  float* const cached_t1 = segment + kLanes;
  float* const cached_t2 = segment + 2 * kLanes;
  float* const cached_a = segment + 3 * kLanes;
  float* const cached_b = cached_a + kRows * kLanes;
  const VI lane_base = hn::LoadU(di, b.lane_base + h);
  const VI last = hn::Sub(hn::LoadU(di, b.lane_keys + h), one);
  // (key << key_shift) · (1 + kRows) by shifts and adds: a 32-bit vector multiply is two slow
  // uops on x86.
  const int key_shift = b.key_shift;
  auto record_of = [&](VI key) {
    return hn::Add(MulConst<1 + kRows>(hn::ShiftLeftSame(key, key_shift)), lane_base);
  };
  auto time_at = [&](VI key) { return hn::GatherIndex(d, b.keys, record_of(key)); };
  // The time of the key after next (clamped to the last key): the context's t2.
  auto time_after_next = [&](VI key) {
    return time_at(hn::Min(hn::Add(key, hn::Set(di, 2)), last));
  };

  const VI k0 = hn::LoadU(di, cursors);
  V t0 = hn::Load(d, cached_t0);
  V t1 = hn::Load(d, cached_t1);
  V t2 = hn::Load(d, cached_t2);
  const MI cached = hn::Gt(k0, hn::Set(di, -1));
  VI k = hn::Max(k0, zero);
  auto in_segment = [&](VI key, V tk, V tn) {
    const M after_k = hn::Or(at_or_after(tk), hn::RebindMask(d, hn::Eq(key, zero)));
    const M before_n = hn::Or(hn::Not(at_or_after(tn)), hn::RebindMask(d, hn::Eq(key, last)));
    return hn::And(after_k, before_n);
  };
  const M valid = hn::And(hn::RebindMask(d, cached), in_segment(k, t0, t1));
  if (!hn::AllTrue(d, valid)) {
    // Forward playback: at 60 Hz a lane crosses zero, one or (rarely) two keys. The context keeps
    // the time of the key after next (t2), so how far each lane steps is known without waiting
    // for a gather. The key time that refills the cache is gathered beside the new keys,
    // unconditionally: a branch on whether any lane of 16 took two steps mispredicts often. Lanes
    // that did take two (they reload both keys below) gather one more time there.
    const MI step1 = hn::And(hn::Lt(k, last), hn::RebindMask(di, at_or_after(t1)));
    const MI step2 =
        hn::And(step1, hn::And(hn::Lt(hn::Add(k, one), last), hn::RebindMask(di, at_or_after(t2))));
    const M step1f = hn::RebindMask(d, step1);
    const M step2f = hn::RebindMask(d, step2);
    const V t3 = time_at(hn::Min(hn::Add(k, hn::Set(di, 3)), last));
    k = hn::Add(k, hn::Add(hn::IfThenElseZero(step1, one), hn::IfThenElseZero(step2, one)));
    const V n0 = hn::IfThenElse(step2f, t2, hn::IfThenElse(step1f, t1, t0));
    const V n1 = hn::IfThenElse(step2f, t3, hn::IfThenElse(step1f, t2, t1));
    const V n2 = hn::IfThenElse(step1f, t3, t2);  // two steps: below
    t0 = n0, t1 = n1, t2 = n2;
    M two_steps = step2f;
    VI kn = hn::Min(hn::Add(k, one), last);
    if (!hn::AllTrue(d, hn::And(hn::RebindMask(d, cached), in_segment(k, t0, t1)))) {
      // A seek (or nothing cached yet, or more than two keys crossed): per lane, the last key at
      // or before the time (key 0 before the first key), by a branch-free binary search.
      k = zero;
      for (std::int32_t step = b.search_step; step > 0; step >>= 1) {
        const VI candidate = hn::Add(k, hn::Set(di, step));
        const MI fits = hn::Not(hn::Gt(candidate, last));
        const V tc = time_at(hn::Min(candidate, last));
        k = hn::IfThenElse(hn::And(fits, hn::RebindMask(di, at_or_after(tc))), candidate, k);
      }
      kn = hn::Min(hn::Add(k, one), last);
      t0 = time_at(k);
      t1 = time_at(kn);
      t2 = time_after_next(k);
      two_steps = hn::FirstN(d, 0);
    }
    // New keys for the lanes that moved: the next key from the clip, the current one from the
    // cache when a lane moved by exactly one key.
    const M moved = hn::Not(valid);
    const M shifted =
        hn::And(moved, hn::RebindMask(d, hn::And(cached, hn::Eq(k, hn::Add(k0, one)))));
    const M reload_a = hn::AndNot(shifted, moved);
    const bool any_reload_a = !hn::AllFalse(d, reload_a);
    const VI ia = record_of(k);
    const VI ib = record_of(kn);
    if (any_reload_a) {
      t2 = hn::IfThenElse(two_steps, time_after_next(k), t2);
    }
    for (int r = 0; r < kRows; ++r) {
      const V old_a = hn::Load(d, cached_a + r * kLanes);
      const V old_b = hn::Load(d, cached_b + r * kLanes);
      V a = hn::IfThenElse(shifted, old_b, old_a);
      if (any_reload_a) {
        a = hn::IfThenElse(reload_a, hn::GatherIndex(d, b.keys + 1 + r, ia), a);
      }
      const V nb = hn::IfThenElse(moved, hn::GatherIndex(d, b.keys + 1 + r, ib), old_b);
      hn::Store(a, d, cached_a + r * kLanes);
      hn::Store(nb, d, cached_b + r * kLanes);
    }
    hn::Store(t0, d, cached_t0);
    hn::Store(t1, d, cached_t1);
    hn::Store(t2, d, cached_t2);
    hn::StoreU(k, di, cursors);
  }

  // s = (t − t0) / (t1 − t0); 0 before the first key and at the last key (where t1 = t0).
  Param p(d);
  const M at_end = hn::RebindMask(d, hn::Eq(k, last));
  const V dt = hn::IfThenElse(at_end, hn::Set(d, 1.0f), hn::Sub(t1, t0));
  const V delta = hn::Add(hn::Sub(t_hi, t0), t_lo);
  p.s = hn::IfThenZeroElse(at_end, hn::Max(hn::Mul(delta, Reciprocal(d, dt)), hn::Zero(d)));
  p.one_minus_s = hn::Sub(hn::Set(d, 1.0f), p.s);
  if constexpr (T::kInterpolation == Interpolation::kCubic) {
    const V s2 = hn::Mul(p.s, p.s);
    const V s3 = hn::Mul(s2, p.s);
    p.h01 = hn::Mul(s2, hn::NegMulAdd(hn::Set(d, 2.0f), p.s, hn::Set(d, 3.0f)));  // 3s² − 2s³
    p.h00 = hn::Sub(hn::Set(d, 1.0f), p.h01);  // 2s³ − 3s² + 1
    p.h11 = hn::Sub(s3, s2);                   // s³ − s²
    p.h10 = hn::Add(hn::Sub(p.h11, s2), p.s);  // s³ − 2s² + s
  }
  const std::size_t count = std::min(hn::Lanes(d), std::size_t(b.lane_count) - h);
  EvaluateGroup<T>(d, b.out_index + h, count, GridRows<kLanes>{cached_a, cached_b, kLanes}, p,
                   base);
}

template <class T>
void FreeBlocks(const Block* blocks, std::size_t count, const InstanceRun& run) {
  const D d;
  const std::size_t n = hn::Lanes(d);
  float* const base = OutputOf<T>(run);
  for (std::size_t i = 0; i < count; ++i) {
    const Block& b = blocks[i];
    for (std::size_t h = 0; h < b.lane_count; h += n) FreeGroup<T>(d, b, run, h, base);
  }
}

// Calls F::Run<Traits<…>>(b, args…) for the block's kind, interpolation, output layout and key
// coding (quantized keys: grid kernels only, never cubic or float blocks).
template <class F, LaneKind K, Interpolation I, bool S, bool kStrided, class... Args>
HWY_INLINE void DispatchQuantized(const Block& b, const Args&... args) {
  if constexpr (F::kQuantizable && K != LaneKind::kScalar && I != Interpolation::kCubic) {
    if (b.quantized) return F::template Run<Traits<K, I, S, kStrided, true>>(args...);
  }
  F::template Run<Traits<K, I, S, kStrided>>(args...);
}

template <class F, LaneKind K, Interpolation I, bool S, class... Args>
HWY_INLINE void DispatchStride(const Block& b, const Args&... args) {
  // Float blocks (morph weights, properties) are rare: one general kernel serves them. Grid
  // kernels choose the output's stride block by block.
  if constexpr (K == LaneKind::kScalar) {
    F::template Run<Traits<K, I, S, false>>(args...);
  } else if constexpr (F::kStridePerBlock) {
    DispatchQuantized<F, K, I, S, false>(b, args...);
  } else if (b.strided) {
    DispatchQuantized<F, K, I, S, true>(b, args...);
  } else {
    DispatchQuantized<F, K, I, S, false>(b, args...);
  }
}

template <class F, LaneKind K, class... Args>
HWY_INLINE void DispatchInterpolation(const Block& b, bool slerp, const Args&... args) {
  switch (b.interpolation) {
    case Interpolation::kStep:
      return DispatchStride<F, K, Interpolation::kStep, false>(b, args...);
    case Interpolation::kCubic:
      return DispatchStride<F, K, Interpolation::kCubic, false>(b, args...);
    case Interpolation::kLinear:
    case Interpolation::kNlerp:
      if constexpr (K == LaneKind::kQuat) {
        if (slerp) return DispatchStride<F, K, Interpolation::kLinear, true>(b, args...);
      }
      return DispatchStride<F, K, Interpolation::kLinear, false>(b, args...);
  }
}

template <class F, class... Args>
HWY_INLINE void Dispatch(const Block& b, const InstanceRun& run, const Args&... args) {
  const bool slerp =
      b.interpolation == Interpolation::kLinear && run.rotation_blend == RotationBlend::kSlerp;
  switch (b.kind) {
    case LaneKind::kVec3:
      return DispatchInterpolation<F, LaneKind::kVec3>(b, false, args..., run);
    case LaneKind::kQuat:
      return DispatchInterpolation<F, LaneKind::kQuat>(b, slerp, args..., run);
    case LaneKind::kScalar:
      return DispatchInterpolation<F, LaneKind::kScalar>(b, false, args..., run);
  }
}

struct GridKernel {
  static constexpr bool kQuantizable = true;
  static constexpr bool kStridePerBlock = true;
  template <class T>
  static void Run(const Block* b, std::size_t count, const GridSample& g, const InstanceRun& run) {
    GridBlocks<T>(b, count, g, run);
  }
};
struct FreeKernel {
  static constexpr bool kQuantizable = false;
  static constexpr bool kStridePerBlock = false;
  template <class T>
  static void Run(const Block* b, std::size_t count, const InstanceRun& run) {
    FreeBlocks<T>(b, count, run);
  }
};

// A grid block of one step or linear float vec3 lane (nearly every clip's root translation), when
// it is a run of its own: its three components are adjacent in each key (lane_stride 1), so one
// 4-float vector interpolates them all, with the operations the block kernel applies per row,
// and no kernel call, transposes or lane loop. (A pose of a few joints is bound by such fixed
// costs: this lane cost CesiumMan 8 % of its pose through the kernel.) The fourth float is the
// next key's, or the arena's slack, and is not stored.
HWY_INLINE bool SampledAsSingleVec3(const Block& b, const GridSample& g, const InstanceRun& run) {
#if HWY_TARGET == HWY_SCALAR
  (void)b, (void)g, (void)run;
  return false;
#else
  if (b.lane_count != 1 || b.kind != LaneKind::kVec3 || b.quantized ||
      b.interpolation == Interpolation::kCubic) {
    return false;
  }
  const hn::FixedTag<float, 4> d4;
  hn::Vec<decltype(d4)> v = hn::LoadU(d4, b.keys + std::size_t(g.k0) * 3);
  if (b.interpolation == Interpolation::kLinear) {
    const hn::Vec<decltype(d4)> next = hn::LoadU(d4, b.keys + std::size_t(g.k1) * 3);
    v = hn::MulAdd(v, hn::Set(d4, 1.0f - g.s), hn::Mul(next, hn::Set(d4, g.s)));
  }
  float* const out = run.local + b.out_index[0];
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL || HWY_TARGET == HWY_AVX2 || \
    HWY_TARGET == HWY_SSE4
  StoreQuad<3>(out, v.raw);
#else
  alignas(16) float tmp[4];
  hn::Store(v, d4, tmp);
  std::memcpy(out, tmp, 3 * sizeof(float));
#endif
  return true;
#endif
}

// Blocks [first, last) of an instance; `sample` is grid `sampled_grid`'s segment when that is
// not −1.
HWY_INLINE void SampleRuns(const ClipLayout& layout, std::size_t first, std::size_t last,
                           const InstanceRun& run, std::int32_t sampled_grid, GridSample sample) {
  for (std::size_t i = first; i < last;) {
    const Block& b = layout.blocks[i];
    const std::size_t count = std::min(std::size_t(b.run_length), last - i);
    if (b.time_source == TimeSource::kGrid) {
      if (b.grid != sampled_grid) {
        sample =
            sample_grid(layout.grids[std::size_t(b.grid)], run.grid_cursors[b.grid], run.time_s);
        sampled_grid = b.grid;
      }
      if (count != 1 || !SampledAsSingleVec3(b, sample, run)) {
        Dispatch<GridKernel>(b, run, &b, count, sample);
      }
    } else {
      Dispatch<FreeKernel>(b, run, &b, count);
    }
    i += count;
  }
}

void SampleBlocks(const ClipLayout& layout, std::size_t first, std::size_t last,
                  const InstanceRun& run) {
  SampleRuns(layout, first, last, run, -1, GridSample{});
}

// The rest spans (layout.h: RestSpan), a vector at a time; the last vector of a span overlaps the
// one before rather than going past the span.
HWY_INLINE void CopyRest(const ClipLayout& layout, float* local) {
  const D d;
  const std::size_t n = hn::Lanes(d);
  const float* const image = layout.rest_image.data();
  for (const RestSpan& span : layout.rest_spans) {
    const float* const from = image + span.offset;
    float* const to = local + span.offset;
    const std::size_t count = std::size_t(span.count);
    if (count < n) {
      std::memcpy(to, from, count * sizeof(float));
      continue;
    }
    for (std::size_t i = 0; i + n <= count; i += n) hn::StoreU(hn::LoadU(d, from + i), d, to + i);
    hn::StoreU(hn::LoadU(d, from + count - n), d, to + count - n);
  }
}

void SampleWhole(const SampleInstance& instance, RotationBlend blend, Outputs outputs) {
  const ClipLayout& layout = instance.clip->layout();
  bind_context(*instance.context, layout);
  const InstanceRun run = begin_instance(layout, instance, blend, true);
  // The first grid's segment before the rest copy, which does not depend on it: the division in
  // it then runs beside the copy.
  GridSample sample;
  std::int32_t sampled_grid = -1;
  if (!layout.grids.empty()) {
    sample = sample_grid(layout.grids.front(), run.grid_cursors[0], run.time_s);
    sampled_grid = 0;
  }
  if (claim_rest(outputs, instance.context->cursors().rest_written, run.local)) {
    CopyRest(layout, run.local);
  }
  SampleRuns(layout, 0, layout.blocks.size(), run, sampled_grid, sample);
}

// ---------------------------------------------------------------------------------------------
// Local to model, one joint at a time (each needs its parent's result), four floats per column.

#if HWY_TARGET == HWY_SCALAR
// One lane per vector: the plain product, as pose.cpp computes it.
void LocalToModel(const Skeleton& skeleton, const Transform* local, glm::mat4* model) {
  const std::span<const std::int32_t> parents = skeleton.parents();
  for (const std::int32_t j : skeleton.evaluation_order()) {
    const glm::mat4 m = to_matrix(local[j]);
    const std::int32_t parent = parents[std::size_t(j)];
    model[j] = parent == kNoParent ? m : model[parent] * m;
  }
}
#else
void LocalToModel(const Skeleton& skeleton, const Transform* local, glm::mat4* model) {
  const hn::FixedTag<float, 4> d4;
  const std::span<const std::int32_t> parents = skeleton.parents();
  for (const std::int32_t j : skeleton.evaluation_order()) {
    const Transform& t = local[j];
    const float x = t.rotation.x, y = t.rotation.y, z = t.rotation.z, w = t.rotation.w;
    // The rotation matrix of a unit quaternion (as glm::mat3_cast), columns scaled by the scale.
    const float xx = x * x, yy = y * y, zz = z * z;
    const float xy = x * y, xz = x * z, yz = y * z;
    const float wx = w * x, wy = w * y, wz = w * z;
    alignas(16)
        const float c0[4] = {(1.0f - 2.0f * (yy + zz)) * t.scale.x, 2.0f * (xy + wz) * t.scale.x,
                             2.0f * (xz - wy) * t.scale.x, 0.0f};
    alignas(16)
        const float c1[4] = {2.0f * (xy - wz) * t.scale.y, (1.0f - 2.0f * (xx + zz)) * t.scale.y,
                             2.0f * (yz + wx) * t.scale.y, 0.0f};
    alignas(16) const float c2[4] = {2.0f * (xz + wy) * t.scale.z, 2.0f * (yz - wx) * t.scale.z,
                                     (1.0f - 2.0f * (xx + yy)) * t.scale.z, 0.0f};
    float* out = &model[j][0][0];
    const std::int32_t parent = parents[std::size_t(j)];
    if (parent == kNoParent) {
      hn::StoreU(hn::Load(d4, c0), d4, out);
      hn::StoreU(hn::Load(d4, c1), d4, out + 4);
      hn::StoreU(hn::Load(d4, c2), d4, out + 8);
      out[12] = t.translation.x, out[13] = t.translation.y, out[14] = t.translation.z;
      out[15] = 1.0f;
      continue;
    }
    const float* pm = &model[parent][0][0];
    const auto p0 = hn::LoadU(d4, pm), p1 = hn::LoadU(d4, pm + 4), p2 = hn::LoadU(d4, pm + 8),
               p3 = hn::LoadU(d4, pm + 12);
    auto column = [&](const float* c) {
      return hn::MulAdd(p0, hn::Set(d4, c[0]),
                        hn::MulAdd(p1, hn::Set(d4, c[1]), hn::Mul(p2, hn::Set(d4, c[2]))));
    };
    hn::StoreU(column(c0), d4, out);
    hn::StoreU(column(c1), d4, out + 4);
    hn::StoreU(column(c2), d4, out + 8);
    const auto c3 = hn::MulAdd(p0, hn::Set(d4, t.translation.x),
                               hn::MulAdd(p1, hn::Set(d4, t.translation.y),
                                          hn::MulAdd(p2, hn::Set(d4, t.translation.z), p3)));
    hn::StoreU(c3, d4, out + 12);
  }
}
#endif

}  // namespace

extern const KernelTable kKernels;
const KernelTable kKernels = {&SampleWhole, &SampleBlocks, &LocalToModel};

}  // namespace inbetween::batch::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace inbetween::batch::detail {

const KernelTable* kernels_for(SimdTarget target) {
  std::int64_t bit = 0;
  const KernelTable* table = nullptr;
  switch (target) {
    case SimdTarget::kScalar:
#if HWY_TARGETS & HWY_EMU128
      bit = HWY_EMU128, table = &N_EMU128::kKernels;
#elif HWY_TARGETS & HWY_SCALAR
      bit = HWY_SCALAR, table = &N_SCALAR::kKernels;
#endif
      break;
    case SimdTarget::kSse4:
#if HWY_TARGETS & HWY_SSE4
      bit = HWY_SSE4, table = &N_SSE4::kKernels;
#endif
      break;
    case SimdTarget::kAvx2:
#if HWY_TARGETS & HWY_AVX2
      bit = HWY_AVX2, table = &N_AVX2::kKernels;
#endif
      break;
    case SimdTarget::kAvx512:
#if HWY_TARGETS & HWY_AVX3
      bit = HWY_AVX3, table = &N_AVX3::kKernels;
#endif
      break;
    case SimdTarget::kNeon:
#if HWY_TARGETS & HWY_NEON
      bit = HWY_NEON, table = &N_NEON::kKernels;
#endif
      break;
  }
  if (table == nullptr) return nullptr;
  // The portable fallback runs anywhere; the others need the CPU (and OS) to support them.
  if (bit != HWY_EMU128 && bit != HWY_SCALAR && (hwy::SupportedTargets() & bit) == 0) {
    return nullptr;
  }
  return table;
}

}  // namespace inbetween::batch::detail
#endif  // HWY_ONCE
