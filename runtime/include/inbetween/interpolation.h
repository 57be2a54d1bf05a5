// The in-betweening formulas, each derived from its defining property (tests check the property,
// not this text). Templates so the reference evaluator can run them in double precision.
#pragma once

#include <cmath>

namespace inbetween {

// Linear interpolation with exact end points: lerp(a, b, 0) = a and lerp(a, b, 1) = b.
template <class T, class S>
constexpr T lerp(const T& a, const T& b, S s) {
  return a * (S(1) - s) + b * s;
}

// Cubic Hermite basis: C(s) = h00 P0 + h10 T0 + h01 P1 + h11 T1 meets C(0) = P0, C(1) = P1,
// C'(0) = T0, C'(1) = T1 (tangents per unit parameter). Solving those four conditions for the
// coefficients of each basis cubic gives
//   h00 = 2s³ − 3s² + 1,  h10 = s³ − 2s² + s,  h01 = −2s³ + 3s²,  h11 = s³ − s².
template <class S>
struct HermiteBasis {
  S h00, h10, h01, h11;
};

template <class S>
constexpr HermiteBasis<S> hermite_basis(S s) {
  const S s2 = s * s;
  const S s3 = s2 * s;
  return {S(2) * s3 - S(3) * s2 + S(1), s3 - S(2) * s2 + s, S(-2) * s3 + S(3) * s2, s3 - s2};
}

template <class T, class S>
constexpr T hermite(const T& p0, const T& t0, const T& p1, const T& t1, S s) {
  const HermiteBasis<S> h = hermite_basis(s);
  return p0 * h.h00 + t0 * h.h10 + p1 * h.h01 + t1 * h.h11;
}

// A cubic Bézier B0..B3 equals the Hermite curve with P0 = B0, P1 = B3 and, from differentiating
// the Bernstein form at its ends, T0 = C'(0) = 3(B1 − B0), T1 = C'(1) = 3(B3 − B2).
template <class S>
constexpr S bezier_start_tangent(S b0, S b1) {
  return S(3) * (b1 - b0);
}
template <class S>
constexpr S bezier_end_tangent(S b2, S b3) {
  return S(3) * (b3 - b2);
}

}  // namespace inbetween
