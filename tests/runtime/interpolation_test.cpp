// The in-betweening formulas checked by their defining properties (Hermite end conditions,
// partition of unity, Bézier by de Casteljau), and the cubic track builders (Catmull-Rom, Bézier,
// glTF CUBICSPLINE) sampled through the reference evaluator and differentiated numerically.
#include "inbetween/interpolation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "inbetween/reference_evaluator.h"
#include "inbetween/track.h"
#include "test_util.h"

namespace inbetween {
namespace {

using test::Random;

// The analytic derivatives of the Hermite basis with respect to s, differentiated by hand from
// the polynomials that meet the four end conditions.
struct BasisDerivative {
  double d00, d10, d01, d11;
};
BasisDerivative hermite_basis_derivative(double s) {
  return {6 * s * s - 6 * s, 3 * s * s - 4 * s + 1, -6 * s * s + 6 * s, 3 * s * s - 2 * s};
}

// De Casteljau's construction of the cubic Bézier B0..B3 at s: repeated linear interpolation of
// the control polygon, with no reference to the Bernstein or Hermite polynomials.
double de_casteljau(double b0, double b1, double b2, double b3, double s) {
  auto mix = [s](double a, double b) { return a + (b - a) * s; };
  const double c0 = mix(b0, b1), c1 = mix(b1, b2), c2 = mix(b2, b3);
  const double d0 = mix(c0, c1), d1 = mix(c1, c2);
  return mix(d0, d1);
}

double sample1(const Track& track, double t) {
  double out[1];
  reference::sample_track(track, t, out);
  return out[0];
}

// dC/dt from the left and from the right of t, by second-order one-sided differences.
double left_derivative(const Track& track, double t, double eps) {
  return (3 * sample1(track, t) - 4 * sample1(track, t - eps) + sample1(track, t - 2 * eps)) /
         (2 * eps);
}
double right_derivative(const Track& track, double t, double eps) {
  return (-3 * sample1(track, t) + 4 * sample1(track, t + eps) - sample1(track, t + 2 * eps)) /
         (2 * eps);
}

std::vector<float> increasing_times(Random& rng, int n, float start, float min_gap, float max_gap) {
  std::vector<float> times;
  float t = start;
  for (int i = 0; i < n; ++i) {
    times.push_back(t);
    t += rng.uniformf(min_gap, max_gap);
  }
  return times;
}

std::vector<float> random_values(Random& rng, std::size_t n, float lo, float hi) {
  std::vector<float> v(n);
  for (float& x : v) x = rng.uniformf(lo, hi);
  return v;
}

TEST(Lerp, EndPointsAreExact) {
  Random rng(100);
  for (int i = 0; i < 10000; ++i) {
    const float a = rng.uniformf(-1e6f, 1e6f), b = rng.uniformf(-1e-3f, 1e-3f);
    EXPECT_EQ(lerp(a, b, 0.0f), a);
    EXPECT_EQ(lerp(a, b, 1.0f), b);
    EXPECT_EQ(lerp(b, a, 1.0f), a);
    EXPECT_EQ(lerp<double>(a, b, 0.0), double(a));
    EXPECT_EQ(lerp<double>(a, b, 1.0), double(b));
  }
  EXPECT_EQ(lerp(2.0, 6.0, 0.25), 3.0);
  EXPECT_EQ(lerp(glm::vec3(0, 2, 4), glm::vec3(4, 2, 0), 0.5f), glm::vec3(2, 2, 2));
}

// The four basis functions, or their slopes, in the order h00, h10, h01, h11.
std::array<double, 4> values_of(const HermiteBasis<double>& b) {
  return {b.h00, b.h10, b.h01, b.h11};
}
std::array<double, 4> slopes_of(const BasisDerivative& d) { return {d.d00, d.d10, d.d01, d.d11}; }

TEST(HermiteBasis, MeetsEndConditions) {
  // C(0) = P0 and C(1) = P1: at each end only the matching point's function is 1.
  EXPECT_EQ(values_of(hermite_basis(0.0)), (std::array<double, 4>{1, 0, 0, 0}));
  EXPECT_EQ(values_of(hermite_basis(1.0)), (std::array<double, 4>{0, 0, 1, 0}));
  // C'(0) = T0 and C'(1) = T1: only h10 has slope 1 at 0, only h11 slope 1 at 1.
  EXPECT_EQ(slopes_of(hermite_basis_derivative(0.0)), (std::array<double, 4>{0, 1, 0, 0}));
  EXPECT_EQ(slopes_of(hermite_basis_derivative(1.0)), (std::array<double, 4>{0, 0, 0, 1}));
}

TEST(HermiteBasis, AnalyticDerivativeMatchesFiniteDifferences) {
  // Ties the hand derivative above to the library's basis, so the end-slope conditions checked
  // on the derivative are conditions on the library's polynomials.
  const double h = 1e-5;
  for (int i = 0; i <= 100; ++i) {
    const double s = i / 100.0;
    const std::array<double, 4> p = values_of(hermite_basis(s + h));
    const std::array<double, 4> m = values_of(hermite_basis(s - h));
    const std::array<double, 4> d = slopes_of(hermite_basis_derivative(s));
    for (std::size_t k = 0; k < 4; ++k) {
      EXPECT_NEAR((p[k] - m[k]) / (2 * h), d[k], 1e-8) << "function " << k << " at " << s;
    }
  }
}

TEST(HermiteBasis, PartitionOfUnity) {
  for (int i = 0; i <= 1000; ++i) {
    const double s = i / 1000.0;
    const HermiteBasis<double> b = hermite_basis(s);
    EXPECT_NEAR(b.h00 + b.h01, 1.0, 1e-15) << s;
    const HermiteBasis<float> f = hermite_basis(float(s));
    EXPECT_NEAR(f.h00 + f.h01, 1.0f, 1e-6f) << s;
  }
}

TEST(Hermite, DefiningPropertyOnRandomCurves) {
  Random rng(101);
  const double h = 1e-5;
  for (int i = 0; i < 1000; ++i) {
    const double p0 = rng.uniform(-10, 10), t0 = rng.uniform(-10, 10), p1 = rng.uniform(-10, 10),
                 t1 = rng.uniform(-10, 10);
    auto c = [&](double s) { return hermite(p0, t0, p1, t1, s); };
    EXPECT_EQ(c(0.0), p0);
    EXPECT_EQ(c(1.0), p1);
    // C'(0) = T0 and C'(1) = T1: analytically through the basis derivative...
    auto dc = [&](double s) {
      const BasisDerivative d = hermite_basis_derivative(s);
      return d.d00 * p0 + d.d10 * t0 + d.d01 * p1 + d.d11 * t1;
    };
    EXPECT_NEAR(dc(0.0), t0, 1e-12);
    EXPECT_NEAR(dc(1.0), t1, 1e-12);
    // ...and by central finite differences of the curve itself (a cubic is defined beyond
    // [0, 1], so the difference may straddle the end).
    EXPECT_NEAR((c(h) - c(-h)) / (2 * h), t0, 1e-7);
    EXPECT_NEAR((c(1 + h) - c(1 - h)) / (2 * h), t1, 1e-7);
    const double s = rng.uniform(0, 1);
    EXPECT_NEAR((c(s + h) - c(s - h)) / (2 * h), dc(s), 1e-7);
  }
}

TEST(Hermite, ReproducesStraightLines) {
  // With both tangents equal to the chord, the Hermite cubic is the line itself.
  Random rng(102);
  for (int i = 0; i < 1000; ++i) {
    const double a = rng.uniform(-10, 10), m = rng.uniform(-10, 10), s = rng.uniform(0, 1);
    EXPECT_NEAR(hermite(a, m, a + m, m, s), a + m * s, 1e-12);
  }
}

TEST(Hermite, EqualsBezierWithThirdTangentHandles) {
  // The Hermite curve (P0, T0, P1, T1) is the Bézier (P0, P0 + T0/3, P1 − T1/3, P1).
  Random rng(103);
  for (int i = 0; i < 1000; ++i) {
    const double p0 = rng.uniform(-10, 10), t0 = rng.uniform(-10, 10), p1 = rng.uniform(-10, 10),
                 t1 = rng.uniform(-10, 10), s = rng.uniform(0, 1);
    EXPECT_NEAR(hermite(p0, t0, p1, t1, s), de_casteljau(p0, p0 + t0 / 3, p1 - t1 / 3, p1, s),
                1e-12);
  }
}

TEST(Hermite, WorksOnVectorsInFloat) {
  const glm::vec3 p0(0, 1, 2), t0(1, 0, 0), p1(2, 3, 4), t1(0, 1, 0);
  const glm::vec3 mid = hermite(p0, t0, p1, t1, 0.5f);
  for (int c = 0; c < 3; ++c) {
    EXPECT_FLOAT_EQ(mid[c], 0.5f * p0[c] + 0.125f * t0[c] + 0.5f * p1[c] - 0.125f * t1[c]);
  }
}

TEST(BezierTangents, AreEndDerivativesOfDeCasteljau) {
  Random rng(104);
  const double h = 1e-6;
  for (int i = 0; i < 1000; ++i) {
    const double b0 = rng.uniform(-10, 10), b1 = rng.uniform(-10, 10), b2 = rng.uniform(-10, 10),
                 b3 = rng.uniform(-10, 10);
    const double d0 = (-3 * de_casteljau(b0, b1, b2, b3, 0) + 4 * de_casteljau(b0, b1, b2, b3, h) -
                       de_casteljau(b0, b1, b2, b3, 2 * h)) /
                      (2 * h);
    const double d1 =
        (3 * de_casteljau(b0, b1, b2, b3, 1) - 4 * de_casteljau(b0, b1, b2, b3, 1 - h) +
         de_casteljau(b0, b1, b2, b3, 1 - 2 * h)) /
        (2 * h);
    EXPECT_NEAR(bezier_start_tangent(b0, b1), d0, 1e-6);
    EXPECT_NEAR(bezier_end_tangent(b2, b3), d1, 1e-6);
  }
}

TEST(BezierTrack, EqualsDeCasteljauOnEverySegment) {
  Random rng(105);
  for (int trial = 0; trial < 20; ++trial) {
    const int keys = rng.integer(2, 7);
    const int c = rng.integer(1, 3);
    const std::vector<float> times = increasing_times(rng, keys, rng.uniformf(-2, 2), 0.05f, 2.0f);
    const std::vector<float> values = random_values(rng, std::size_t(keys * c), -5, 5);
    const std::vector<float> in = random_values(rng, values.size(), -5, 5);
    const std::vector<float> out = random_values(rng, values.size(), -5, 5);
    const Result<Track> track = Track::make_bezier(ValueType::kFloat, times, values, in, out, c);
    ASSERT_TRUE(track.ok()) << track.error().message;
    EXPECT_EQ(track->interpolation(), Interpolation::kCubic);
    std::vector<double> got(static_cast<std::size_t>(c));
    for (int k = 0; k + 1 < keys; ++k) {
      for (int step = 0; step <= 40; ++step) {
        const double s = step / 40.0;
        const double t = times[k] + s * (double(times[k + 1]) - times[k]);
        reference::sample_track(*track, t, got);
        for (int i = 0; i < c; ++i) {
          const double want = de_casteljau(values[k * c + i], out[k * c + i], in[(k + 1) * c + i],
                                           values[(k + 1) * c + i], s);
          EXPECT_NEAR(got[i], want, 2e-5) << "trial " << trial << " segment " << k << " s " << s;
        }
      }
    }
  }
}

TEST(CatmullRom, UniformKeysGiveHalfTheNeighbourDifferencePerInterval) {
  Random rng(106);
  const float h = 0.4f;
  std::vector<float> times;
  for (int k = 0; k < 8; ++k) times.push_back(0.25f + h * float(k));
  const std::vector<float> values = random_values(rng, times.size(), -3, 3);
  const Result<Track> track =
      Track::make_catmull_rom(ValueType::kFloat, times, values, EndTangents::kZero);
  ASSERT_TRUE(track.ok());
  for (std::size_t k = 1; k + 1 < times.size(); ++k) {
    const double want = (double(values[k + 1]) - values[k - 1]) / 2;  // per key interval
    // The stored tangent is per second; times the interval it is per unit parameter.
    EXPECT_NEAR(track->out_tangents()[k] * (double(times[k + 1]) - times[k]), want, 1e-5) << k;
    EXPECT_NEAR(track->in_tangents()[k] * (double(times[k]) - times[k - 1]), want, 1e-5) << k;
    // The sampled curve has that slope per unit parameter on both sides of the key.
    const double dt = double(times[k + 1]) - times[k];
    EXPECT_NEAR(right_derivative(*track, times[k], 1e-4) * dt, want, 1e-5) << k;
    EXPECT_NEAR(left_derivative(*track, times[k], 1e-4) * dt, want, 1e-5) << k;
  }
}

TEST(CatmullRom, NonUniformKeysUseCentralDifferencePerSecondAndAreC1) {
  Random rng(107);
  for (int trial = 0; trial < 20; ++trial) {
    const std::vector<float> times = increasing_times(rng, 9, rng.uniformf(-1, 1), 0.1f, 1.5f);
    const std::vector<float> values = random_values(rng, times.size(), -3, 3);
    for (EndTangents ends : {EndTangents::kZero, EndTangents::kOneSided}) {
      const Result<Track> track = Track::make_catmull_rom(ValueType::kFloat, times, values, ends);
      ASSERT_TRUE(track.ok());
      // Values are interpolated exactly.
      for (std::size_t k = 0; k < times.size(); ++k) {
        EXPECT_NEAR(sample1(*track, times[k]), values[k], 1e-6);
      }
      for (std::size_t k = 1; k + 1 < times.size(); ++k) {
        const double want =
            (double(values[k + 1]) - values[k - 1]) / (double(times[k + 1]) - times[k - 1]);
        const double left = left_derivative(*track, times[k], 1e-4);
        const double right = right_derivative(*track, times[k], 1e-4);
        EXPECT_NEAR(left, want, 1e-4 * std::max(1.0, std::abs(want))) << trial << " key " << k;
        EXPECT_NEAR(right, want, 1e-4 * std::max(1.0, std::abs(want))) << trial << " key " << k;
        EXPECT_NEAR(left, right, 1e-4 * std::max(1.0, std::abs(want))) << trial << " key " << k;
      }
    }
  }
}

TEST(CatmullRom, ZeroEndTangentsGiveSlowInAndOut) {
  Random rng(108);
  const std::vector<float> times = increasing_times(rng, 5, 0.0f, 0.2f, 1.0f);
  const std::vector<float> values = {0.0f, 2.0f, -1.0f, 3.0f, 5.0f};
  const Result<Track> track =
      Track::make_catmull_rom(ValueType::kFloat, times, values, EndTangents::kZero);
  ASSERT_TRUE(track.ok());
  EXPECT_NEAR(right_derivative(*track, times.front(), 1e-4), 0.0, 1e-6);
  EXPECT_NEAR(left_derivative(*track, times.back(), 1e-4), 0.0, 1e-6);
  // Slow in: the curve leaves the first key quadratically, much slower than the chord.
  const double dt = double(times[1]) - times[0];
  const double early = sample1(*track, times[0] + 0.01 * dt) - values[0];
  EXPECT_LT(std::abs(early), 0.01 * std::abs(values[1] - values[0]) * 0.1);
}

TEST(CatmullRom, OneSidedEndTangentsKeepTheSegmentSlope) {
  Random rng(109);
  const std::vector<float> times = increasing_times(rng, 5, 0.0f, 0.2f, 1.0f);
  const std::vector<float> values = {0.0f, 2.0f, -1.0f, 3.0f, 5.0f};
  const Result<Track> track =
      Track::make_catmull_rom(ValueType::kFloat, times, values, EndTangents::kOneSided);
  ASSERT_TRUE(track.ok());
  const double first = (double(values[1]) - values[0]) / (double(times[1]) - times[0]);
  const double last = (double(values[4]) - values[3]) / (double(times[4]) - times[3]);
  EXPECT_NEAR(right_derivative(*track, times.front(), 1e-4), first, 1e-5 * std::abs(first));
  EXPECT_NEAR(left_derivative(*track, times.back(), 1e-4), last, 1e-5 * std::abs(last));
}

TEST(CatmullRom, TwoKeysWithOneSidedEndsIsTheStraightLine) {
  const std::vector<float> times = {1.0f, 3.0f};
  const std::vector<float> values = {2.0f, 6.0f};
  const Result<Track> track =
      Track::make_catmull_rom(ValueType::kFloat, times, values, EndTangents::kOneSided);
  ASSERT_TRUE(track.ok());
  for (double t = 1.0; t <= 3.0; t += 0.125) EXPECT_NEAR(sample1(*track, t), 2 * t, 1e-6) << t;
}

TEST(CatmullRom, VectorComponentsAreIndependent) {
  Random rng(110);
  const std::vector<float> times = increasing_times(rng, 6, 0.0f, 0.1f, 1.0f);
  const std::vector<float> values = random_values(rng, times.size() * 3, -3, 3);
  const Result<Track> vec =
      Track::make_catmull_rom(ValueType::kVec3, times, values, EndTangents::kOneSided);
  ASSERT_TRUE(vec.ok());
  for (int c = 0; c < 3; ++c) {
    std::vector<float> scalar;
    for (std::size_t k = 0; k < times.size(); ++k) scalar.push_back(values[k * 3 + c]);
    const Result<Track> one =
        Track::make_catmull_rom(ValueType::kFloat, times, scalar, EndTangents::kOneSided);
    ASSERT_TRUE(one.ok());
    for (double t = times.front(); t <= times.back(); t += 0.01) {
      double v[3];
      reference::sample_track(*vec, t, v);
      EXPECT_DOUBLE_EQ(v[c], sample1(*one, t));
    }
  }
}

TEST(CatmullRom, QuaternionKeysOnOppositeHemispheresGiveTheSameRotations) {
  Random rng(111);
  std::vector<float> times = {0.0f, 0.3f, 0.9f, 1.2f, 2.0f};
  std::vector<test::Q> keys;
  test::Q q = rng.unit_quat();
  for (std::size_t k = 0; k < times.size(); ++k) {
    keys.push_back(q);
    q = test::hamilton(test::axis_angle(rng.unit_vector(), 0.6), q);
  }
  std::vector<float> same, flipped;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    const test::Q a = keys[k], b = k % 2 ? test::neg(keys[k]) : keys[k];
    same.insert(same.end(), {float(a.x), float(a.y), float(a.z), float(a.w)});
    flipped.insert(flipped.end(), {float(b.x), float(b.y), float(b.z), float(b.w)});
  }
  const Result<Track> ta =
      Track::make_catmull_rom(ValueType::kQuat, times, same, EndTangents::kZero);
  const Result<Track> tb =
      Track::make_catmull_rom(ValueType::kQuat, times, flipped, EndTangents::kZero);
  ASSERT_TRUE(ta.ok() && tb.ok());
  for (double t = 0.0; t <= 2.0; t += 0.01) {
    double a[4], b[4];
    reference::sample_track(*ta, t, a);
    reference::sample_track(*tb, t, b);
    EXPECT_TRUE(test::near_rotation({a[3], a[0], a[1], a[2]}, {b[3], b[0], b[1], b[2]}, 1e-6)) << t;
  }
}

// glTF CUBICSPLINE: per key [in-tangent a, value v, out-tangent b], tangents per second, and
// p(t) = h00 v_k + h10 td b_k + h01 v_k+1 + h11 td a_k+1 with td = t_k+1 − t_k.
TEST(GltfCubicSpline, HandComputedSegment) {
  const std::vector<float> times = {1.0f, 3.0f};
  const std::vector<float> values = {1.0f, 2.0f};
  const std::vector<float> in = {9.0f, -1.0f};  // a_0 is never used
  const std::vector<float> out = {0.5f, 7.0f};  // b_1 is never used
  const Result<Track> track = Track::make_hermite(ValueType::kFloat, times, values, in, out);
  ASSERT_TRUE(track.ok());
  // s = 0.5: h = (1/2, 1/8, 1/2, −1/8); 0.5 + 0.125·2·0.5 + 0.5·2 − 0.125·2·(−1) = 1.875.
  EXPECT_NEAR(sample1(*track, 2.0), 1.875, 1e-12);
  // s = 0.25: h = (27/32, 9/64, 5/32, −3/64); 27/32 + 9/64 + 10/32 + 6/64 = 1.390625.
  EXPECT_NEAR(sample1(*track, 1.5), 1.390625, 1e-12);
  // The tangents are slopes per second at the keys.
  EXPECT_NEAR(right_derivative(*track, 1.0, 1e-5), 0.5, 1e-6);
  EXPECT_NEAR(left_derivative(*track, 3.0, 1e-5), -1.0, 1e-6);
  EXPECT_EQ(sample1(*track, 1.0), 1.0);
  EXPECT_EQ(sample1(*track, 3.0), 2.0);
}

TEST(GltfCubicSpline, TangentsScaleWithEachKeyInterval) {
  const std::vector<float> times = {0.0f, 1.0f, 4.0f};
  const std::vector<float> values = {0.0f, 1.0f, 1.0f};
  const std::vector<float> in = {0.0f, 1.0f, 0.0f};
  const std::vector<float> out = {1.0f, 1.0f, 0.0f};
  const Result<Track> track = Track::make_hermite(ValueType::kFloat, times, values, in, out);
  ASSERT_TRUE(track.ok());
  // Segment 0 (td = 1) has tangents equal to the chord: the straight line t.
  EXPECT_NEAR(sample1(*track, 0.3), 0.3, 1e-12);
  // Segment 1 (td = 3), s = 1/2: 0.5·1 + 0.125·3·1 + 0.5·1 − 0.125·3·0 = 1.375.
  EXPECT_NEAR(sample1(*track, 2.5), 1.375, 1e-12);
  // The slope per second leaving key 1 is b_1 = 1, whatever the interval.
  EXPECT_NEAR(right_derivative(*track, 1.0, 1e-5), 1.0, 1e-6);
  EXPECT_NEAR(left_derivative(*track, 1.0, 1e-5), 1.0, 1e-6);
}

}  // namespace
}  // namespace inbetween
