// Independent references for the runtime core tests: quaternion arithmetic written out by hand in
// double precision (never through GLM's quaternion operators or the code under test), seeded
// random inputs, and small comparison helpers.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <numbers>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "inbetween/result.h"

namespace inbetween::test {

inline constexpr double kPi = std::numbers::pi;

// A quaternion w + xi + yj + zk in double precision, kept apart from glm::quat so that the
// reference arithmetic below cannot silently call the library being tested.
struct Q {
  double w = 1.0, x = 0.0, y = 0.0, z = 0.0;
};

inline Q from_glm(const glm::quat& q) { return {q.w, q.x, q.y, q.z}; }
inline glm::quat to_glm(const Q& q) {
  return glm::quat(float(q.w), float(q.x), float(q.y), float(q.z));
}
inline glm::dvec3 vec_of(const Q& q) { return {q.x, q.y, q.z}; }

// The Hamilton product from its definition: for a = [w1, v1] and b = [w2, v2],
// ab = [w1 w2 − v1·v2, w1 v2 + w2 v1 + v1 × v2].
inline Q hamilton(const Q& a, const Q& b) {
  const glm::dvec3 v1 = vec_of(a), v2 = vec_of(b);
  const double w = a.w * b.w - glm::dot(v1, v2);
  const glm::dvec3 v = a.w * v2 + b.w * v1 + glm::cross(v1, v2);
  return {w, v.x, v.y, v.z};
}
inline Q conj(const Q& q) { return {q.w, -q.x, -q.y, -q.z}; }
inline Q neg(const Q& q) { return {-q.w, -q.x, -q.y, -q.z}; }
inline double norm2(const Q& q) { return q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z; }
inline double dot4(const Q& a, const Q& b) { return a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z; }
inline Q scale(const Q& q, double s) { return {q.w * s, q.x * s, q.y * s, q.z * s}; }
inline Q normalized(const Q& q) { return scale(q, 1.0 / std::sqrt(norm2(q))); }

// The rotation about unit axis k by angle a: [cos(a/2), sin(a/2) k].
inline Q axis_angle(const glm::dvec3& axis, double angle) {
  const glm::dvec3 k = glm::normalize(axis);
  const double s = std::sin(angle / 2);
  return {std::cos(angle / 2), s * k.x, s * k.y, s * k.z};
}

// q [0, v] q⁻¹ with q⁻¹ = q* / |q|², so it holds for non-unit q as well.
inline glm::dvec3 sandwich(const Q& q, const glm::dvec3& v) {
  const Q r = hamilton(hamilton(q, Q{0.0, v.x, v.y, v.z}), conj(q));
  return vec_of(r) / norm2(q);
}

// Rodrigues' rotation matrix about unit axis k by angle a, built from the axis and angle alone:
// R = cos a · I + sin a · [k]× + (1 − cos a) k kᵀ. (GLM matrices are indexed [column][row].)
inline glm::dmat3 rodrigues(const glm::dvec3& axis, double angle) {
  const glm::dvec3 k = glm::normalize(axis);
  const double c = std::cos(angle), s = std::sin(angle);
  glm::dmat3 r(0.0);
  const double cross[3][3] = {{0, -k.z, k.y}, {k.z, 0, -k.x}, {-k.y, k.x, 0}};  // [row][col]
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) {
      r[col][row] = (row == col ? c : 0.0) + s * cross[row][col] + (1.0 - c) * k[row] * k[col];
    }
  }
  return r;
}

// The angle of the rotation taking a to b, in [0, π], for unit quaternions (q and −q alike).
// From the relative rotation a* b by atan2, which keeps its precision for tiny angles, where
// acos of the dot product would not.
inline double rotation_angle_between(const Q& a, const Q& b) {
  const Q r = hamilton(conj(a), b);
  return 2.0 * std::atan2(glm::length(vec_of(r)), std::abs(r.w));
}

// Shortest-arc geodesic interpolation by its closed form a (a* b)^s, where the power of a unit
// quaternion [cos(θ/2), sin(θ/2) k] is [cos(sθ/2), sin(sθ/2) k] (taken with w ≥ 0, the short
// way). This is SLERP's definition, computed without SLERP's sine weights.
inline Q geodesic(const Q& a, const Q& b, double s) {
  Q r = hamilton(conj(a), b);
  if (r.w < 0) r = neg(r);
  const double sin_half = glm::length(vec_of(r));
  if (sin_half == 0.0) return a;
  const double half = std::atan2(sin_half, r.w);
  const glm::dvec3 k = vec_of(r) / sin_half;
  const double sh = std::sin(s * half);
  return hamilton(a, Q{std::cos(s * half), sh * k.x, sh * k.y, sh * k.z});
}

// x, y, z, w as stored in tracks (glTF order) to Q and back.
inline Q from_xyzw(const double* v) { return {v[3], v[0], v[1], v[2]}; }
inline Q from_xyzw(const float* v) { return {v[3], v[0], v[1], v[2]}; }
inline std::vector<float> to_xyzw(const Q& q) {
  return {float(q.x), float(q.y), float(q.z), float(q.w)};
}

// Seeded random inputs. Every test makes its own generator so that tests stay independent.
class Random {
 public:
  explicit Random(unsigned seed) : engine_(seed) {}

  double uniform(double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(engine_);
  }
  float uniformf(float lo, float hi) { return static_cast<float>(uniform(lo, hi)); }
  int integer(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(engine_); }

  // Uniform on the unit sphere (a normalised Gaussian vector).
  glm::dvec3 unit_vector() {
    std::normal_distribution<double> g;
    for (;;) {
      const glm::dvec3 v(g(engine_), g(engine_), g(engine_));
      const double n = glm::length(v);
      if (n > 1e-3) return v / n;
    }
  }
  glm::dvec3 vector(double lo, double hi) {
    return {uniform(lo, hi), uniform(lo, hi), uniform(lo, hi)};
  }
  // A uniform random rotation (normalised Gaussian 4-vector), rounded to float and renormalised
  // in double so that tests see exactly the float quaternion the code under test gets.
  Q unit_quat() {
    std::normal_distribution<double> g;
    for (;;) {
      const Q q{g(engine_), g(engine_), g(engine_), g(engine_)};
      const double n = std::sqrt(norm2(q));
      if (n > 1e-3) return from_glm(to_glm(scale(q, 1.0 / n)));
    }
  }
  // A quaternion of random length in [0.1, 10] (for identities that hold for non-unit q too).
  Q any_quat() {
    return from_glm(to_glm(scale(unit_quat(), std::exp(uniform(std::log(0.1), std::log(10.0))))));
  }

 private:
  std::mt19937 engine_;
};

// |a − b| ≤ tol · max(1, |b|) per component.
inline ::testing::AssertionResult near_vec(const glm::dvec3& a, const glm::dvec3& b, double tol) {
  for (int i = 0; i < 3; ++i) {
    if (!(std::abs(a[i] - b[i]) <= tol * std::max(1.0, std::abs(b[i])))) {
      return ::testing::AssertionFailure()
             << "component " << i << ": (" << a.x << ", " << a.y << ", " << a.z << ") vs (" << b.x
             << ", " << b.y << ", " << b.z << "), tolerance " << tol;
    }
  }
  return ::testing::AssertionSuccess();
}

inline ::testing::AssertionResult near_quat(const Q& a, const Q& b, double tol) {
  const double d[4] = {a.w - b.w, a.x - b.x, a.y - b.y, a.z - b.z};
  const double scale_ref = std::max(1.0, std::sqrt(norm2(b)));
  for (double c : d) {
    if (!(std::abs(c) <= tol * scale_ref)) {
      return ::testing::AssertionFailure()
             << "[" << a.w << ", " << a.x << ", " << a.y << ", " << a.z << "] vs [" << b.w << ", "
             << b.x << ", " << b.y << ", " << b.z << "], tolerance " << tol;
    }
  }
  return ::testing::AssertionSuccess();
}

// Equal as rotations: a ≈ b or a ≈ −b.
inline ::testing::AssertionResult near_rotation(const Q& a, const Q& b, double tol) {
  if (near_quat(a, b, tol) || near_quat(a, neg(b), tol)) return ::testing::AssertionSuccess();
  return near_quat(a, b, tol) << " (also compared with the negated reference)";
}

inline ::testing::AssertionResult near_mat3(const glm::dmat3& a, const glm::dmat3& b, double tol) {
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) {
      if (!(std::abs(a[c][r] - b[c][r]) <= tol)) {
        return ::testing::AssertionFailure()
               << "element [col " << c << "][row " << r << "]: " << a[c][r] << " vs " << b[c][r];
      }
    }
  }
  return ::testing::AssertionSuccess();
}

// The error of a failed Result, or a failure when it unexpectedly succeeded.
template <class T>
::testing::AssertionResult fails_with(const Result<T>& result, const std::string& needle) {
  if (result.ok()) return ::testing::AssertionFailure() << "succeeded, expected '" << needle << "'";
  if (result.error().message.find(needle) == std::string::npos) {
    return ::testing::AssertionFailure()
           << "error '" << result.error().message << "' does not mention '" << needle << "'";
  }
  return ::testing::AssertionSuccess();
}

}  // namespace inbetween::test
