// The scalar reference evaluator against hand-computed values and closed forms: step, linear,
// SLERP (geodesic closed form, constant angular speed, shortest arc, 180° and tiny angles),
// nlerp, normalised cubic rotations, float arrays, and clip sampling into a pose.
#include "inbetween/reference_evaluator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "test_util.h"

namespace inbetween {
namespace {

using test::from_xyzw;
using test::hamilton;
using test::kPi;
using test::Q;
using test::Random;

double sample1(const Track& track, double t) {
  double out[1];
  reference::sample_track(track, t, out);
  return out[0];
}

Q sample_quat(const Track& track, double t) {
  double out[4];
  reference::sample_track(track, t, out);
  return from_xyzw(out);
}

Track quat_track(Interpolation mode, std::vector<float> times, const std::vector<Q>& keys) {
  std::vector<float> values;
  for (const Q& q : keys) {
    const std::vector<float> v = test::to_xyzw(q);
    values.insert(values.end(), v.begin(), v.end());
  }
  Result<Track> track = Track::make(ValueType::kQuat, mode, times, values);
  EXPECT_TRUE(track.ok()) << track.error().message;
  return std::move(track).value();
}

// The keys as the track stores them (rounded to float), normalised in double as the reference
// evaluator reads them.
Q stored_key(const Track& track, std::size_t k) {
  return test::normalized(from_xyzw(track.value(k).data()));
}

TEST(ReferenceStep, HoldsTheKeyAtOrBefore) {
  const std::vector<float> times = {0.0f, 1.0f, 2.5f};
  const std::vector<float> values = {10.0f, 20.0f, 30.0f};
  const Result<Track> track = Track::make(ValueType::kFloat, Interpolation::kStep, times, values);
  ASSERT_TRUE(track.ok());
  EXPECT_EQ(sample1(*track, -5.0), 10.0);                      // before the first key
  EXPECT_EQ(sample1(*track, 0.0), 10.0);                       // at the first key
  EXPECT_EQ(sample1(*track, std::nextafter(1.0, 0.0)), 10.0);  // just before key 1
  EXPECT_EQ(sample1(*track, 1.0), 20.0);                       // at key 1
  EXPECT_EQ(sample1(*track, std::nextafter(1.0, 2.0)), 20.0);  // just after key 1
  EXPECT_EQ(sample1(*track, 2.4999), 20.0);
  EXPECT_EQ(sample1(*track, 2.5), 30.0);  // at the last key
  EXPECT_EQ(sample1(*track, 1e9), 30.0);  // after the last key
}

TEST(ReferenceStep, WorksForVectorsAndQuaternions) {
  const std::vector<float> times = {0.0f, 1.0f};
  const std::vector<float> values = {1, 2, 3, 4, 5, 6};
  const Result<Track> track = Track::make(ValueType::kVec3, Interpolation::kStep, times, values);
  ASSERT_TRUE(track.ok());
  double v[3];
  reference::sample_track(*track, 0.999, v);
  EXPECT_EQ(v[0], 1.0);
  EXPECT_EQ(v[2], 3.0);
  reference::sample_track(*track, 1.0, v);
  EXPECT_EQ(v[0], 4.0);
  EXPECT_EQ(v[2], 6.0);
  const Track q = quat_track(Interpolation::kStep, {0.0f, 1.0f},
                             {Q{1, 0, 0, 0}, test::axis_angle({0, 1, 0}, 2.0)});
  EXPECT_TRUE(test::near_quat(sample_quat(q, 0.7), Q{1, 0, 0, 0}, 0.0));
  EXPECT_TRUE(test::near_quat(sample_quat(q, 1.2), stored_key(q, 1), 1e-15));
}

TEST(ReferenceLinear, MatchesHandLerpOnRandomTracks) {
  Random rng(200);
  for (int trial = 0; trial < 50; ++trial) {
    const int keys = rng.integer(1, 9);
    const int c = rng.integer(1, 4);
    std::vector<float> times;
    float t = rng.uniformf(-3, 3);
    for (int k = 0; k < keys; ++k) {
      times.push_back(t);
      t += rng.uniformf(0.01f, 1.0f);
    }
    std::vector<float> values(std::size_t(keys * c));
    for (float& v : values) v = rng.uniformf(-10, 10);
    const Result<Track> track =
        Track::make(ValueType::kFloat, Interpolation::kLinear, times, values, c);
    ASSERT_TRUE(track.ok());
    std::vector<double> got(static_cast<std::size_t>(c));
    for (int i = 0; i < 50; ++i) {
      const double at = rng.uniform(times.front() - 1.0, times.back() + 1.0);
      reference::sample_track(*track, at, got);
      // A linear scan for the segment, then the two-point formula.
      for (int j = 0; j < c; ++j) {
        double want;
        if (at <= times.front()) {
          want = values[j];
        } else if (at >= times.back()) {
          want = values[(keys - 1) * c + j];
        } else {
          int k = 0;
          while (!(at < times[k + 1])) ++k;
          const double u = (at - times[k]) / (double(times[k + 1]) - times[k]);
          want = values[k * c + j] + u * (double(values[(k + 1) * c + j]) - values[k * c + j]);
        }
        EXPECT_NEAR(got[j], want, 1e-9) << "trial " << trial << " t " << at;
      }
    }
    // Exact at every key.
    for (int k = 0; k < keys; ++k) {
      reference::sample_track(*track, times[k], got);
      for (int j = 0; j < c; ++j) EXPECT_EQ(got[j], double(values[k * c + j]));
    }
  }
}

TEST(ReferenceLinear, FloatOverloadRoundsTheDoubleResult) {
  const std::vector<float> times = {0.0f, 3.0f};
  const std::vector<float> values = {0.0f, 1.0f, 1.0f, 0.0f};
  const Result<Track> track = Track::make(ValueType::kVec2, Interpolation::kLinear, times, values);
  ASSERT_TRUE(track.ok());
  float f[2];
  reference::sample_track(*track, 1.0, f);
  EXPECT_EQ(f[0], float(1.0 / 3.0));
  EXPECT_EQ(f[1], float(2.0 / 3.0));
}

TEST(ReferenceSlerp, FixedAxisIsLinearlyInterpolatedAngle) {
  // The independent closed form: about one axis, SLERP turns by the linearly interpolated angle.
  Random rng(201);
  for (int trial = 0; trial < 200; ++trial) {
    const glm::dvec3 axis = rng.unit_vector();
    const double a0 = rng.uniform(-kPi, kPi);
    const double a1 = a0 + rng.uniform(-kPi + 1e-3, kPi - 1e-3);
    const Track track = quat_track(Interpolation::kLinear, {0.0f, 2.0f},
                                   {test::axis_angle(axis, a0), test::axis_angle(axis, a1)});
    for (int i = 0; i <= 20; ++i) {
      const double s = i / 20.0;
      const Q got = sample_quat(track, 2.0 * s);
      EXPECT_TRUE(test::near_rotation(got, test::axis_angle(axis, a0 + s * (a1 - a0)), 2e-6))
          << "trial " << trial << " s " << s;
    }
  }
}

TEST(ReferenceSlerp, IsUnitConstantSpeedAndEqualsTheGeodesic) {
  Random rng(202);
  for (int trial = 0; trial < 300; ++trial) {
    const Track track =
        quat_track(Interpolation::kLinear, {-1.0f, 0.5f}, {rng.unit_quat(), rng.unit_quat()});
    const Q a = stored_key(track, 0), b = stored_key(track, 1);
    const double theta = test::rotation_angle_between(a, b);
    for (int i = 0; i <= 16; ++i) {
      const double s = i / 16.0;
      const Q q = sample_quat(track, -1.0 + 1.5 * s);
      EXPECT_NEAR(test::norm2(q), 1.0, 1e-12);
      // Constant angular speed: the angle travelled is s·θ, the angle left is (1 − s)·θ.
      EXPECT_NEAR(test::rotation_angle_between(q, a), s * theta, 1e-9) << trial << " s " << s;
      EXPECT_NEAR(test::rotation_angle_between(q, b), (1 - s) * theta, 1e-9) << trial;
      EXPECT_TRUE(test::near_rotation(q, test::geodesic(a, b, s), 1e-9)) << trial << " s " << s;
    }
  }
}

TEST(ReferenceSlerp, NegativeDotTakesTheShortArc) {
  Random rng(203);
  for (int trial = 0; trial < 300; ++trial) {
    const Q a = rng.unit_quat();
    Q b = rng.unit_quat();
    if (test::dot4(a, b) > 0) b = test::neg(b);  // force the long way in 4D
    const Track track = quat_track(Interpolation::kLinear, {0.0f, 1.0f}, {a, b});
    const Track flipped = quat_track(Interpolation::kLinear, {0.0f, 1.0f}, {a, test::neg(b)});
    const double theta = test::rotation_angle_between(stored_key(track, 0), stored_key(track, 1));
    ASSERT_LE(theta, kPi);
    for (int i = 0; i <= 10; ++i) {
      const double s = i / 10.0;
      const Q q = sample_quat(track, s);
      EXPECT_TRUE(test::near_rotation(q, sample_quat(flipped, s), 1e-9));
      EXPECT_NEAR(test::rotation_angle_between(q, stored_key(track, 0)), s * theta, 1e-9);
    }
  }
  // A hand case: +30° and −330° (= +30° the long way round in 4D: the negated quaternion) about
  // Z, from 0°: the short way turns 30°, not 330°.
  const glm::dvec3 z(0, 0, 1);
  const Track track = quat_track(Interpolation::kLinear, {0.0f, 1.0f},
                                 {Q{1, 0, 0, 0}, test::axis_angle(z, -330.0 * kPi / 180)});
  EXPECT_TRUE(
      test::near_rotation(sample_quat(track, 0.5), test::axis_angle(z, 15 * kPi / 180), 1e-7));
}

TEST(ReferenceSlerp, KeysHalfATurnApart) {
  // Identity to 180° about X: the quaternions are orthogonal (dot 0) and exactly representable.
  const Track track =
      quat_track(Interpolation::kLinear, {0.0f, 1.0f}, {Q{1, 0, 0, 0}, Q{0, 1, 0, 0}});
  for (int i = 0; i <= 8; ++i) {
    const double s = i / 8.0;
    EXPECT_TRUE(test::near_quat(sample_quat(track, s),
                                Q{std::cos(s * kPi / 2), std::sin(s * kPi / 2), 0, 0}, 1e-12))
        << s;
  }
  // Random axes and starts, 180° apart (dot ≈ 0, either sign after rounding): whichever way it
  // turns, it turns about the key axis at constant speed.
  Random rng(204);
  for (int trial = 0; trial < 200; ++trial) {
    const glm::dvec3 axis = rng.unit_vector();
    const double a0 = rng.uniform(-kPi, kPi);
    const Track t = quat_track(Interpolation::kLinear, {0.0f, 1.0f},
                               {test::axis_angle(axis, a0), test::axis_angle(axis, a0 + kPi)});
    const Q a = stored_key(t, 0);
    for (int i = 0; i <= 8; ++i) {
      const double s = i / 8.0;
      const Q q = sample_quat(t, s);
      EXPECT_NEAR(test::norm2(q), 1.0, 1e-12);
      EXPECT_NEAR(test::rotation_angle_between(q, a), s * kPi, 1e-6) << trial << " s " << s;
      const bool forward = test::near_rotation(q, test::axis_angle(axis, a0 + s * kPi), 1e-6);
      const bool backward = test::near_rotation(q, test::axis_angle(axis, a0 - s * kPi), 1e-6);
      EXPECT_TRUE(forward || backward) << trial << " s " << s;
    }
  }
}

TEST(ReferenceSlerp, TinyAnglesAreStableAndAccurate) {
  Random rng(205);
  for (double angle : {1e-2, 1e-4, 1e-5, 1e-6, 1e-7, 0.0}) {
    for (int trial = 0; trial < 50; ++trial) {
      const Q a = rng.unit_quat();
      const Q b = hamilton(a, test::axis_angle(rng.unit_vector(), angle));
      const Track track = quat_track(Interpolation::kLinear, {0.0f, 1.0f}, {a, b});
      const Q ka = stored_key(track, 0), kb = stored_key(track, 1);
      for (int i = 0; i <= 10; ++i) {
        const double s = i / 10.0;
        const Q q = sample_quat(track, s);
        ASSERT_TRUE(std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) &&
                    std::isfinite(q.z))
            << "angle " << angle;
        EXPECT_NEAR(test::norm2(q), 1.0, 1e-12);
        EXPECT_TRUE(test::near_rotation(q, test::geodesic(ka, kb, s), 1e-12))
            << "angle " << angle << " s " << s;
      }
    }
  }
}

TEST(ReferenceSlerp, IdenticalAndAntipodalKeysHold) {
  Random rng(206);
  for (int trial = 0; trial < 50; ++trial) {
    const Q a = rng.unit_quat();
    for (const Q& b : {a, test::neg(a)}) {
      const Track track = quat_track(Interpolation::kLinear, {0.0f, 1.0f}, {a, b});
      for (double s : {0.0, 0.3, 0.5, 1.0}) {
        EXPECT_TRUE(test::near_rotation(sample_quat(track, s), stored_key(track, 0), 1e-12));
      }
    }
  }
}

TEST(ReferenceNlerp, IsUnitOnTheShortGreatArcAndEqualsNormalisedLerp) {
  Random rng(207);
  for (int trial = 0; trial < 300; ++trial) {
    const Track track =
        quat_track(Interpolation::kNlerp, {0.0f, 1.0f}, {rng.unit_quat(), rng.unit_quat()});
    const Q a = stored_key(track, 0), b0 = stored_key(track, 1);
    const Q b = test::dot4(a, b0) < 0 ? test::neg(b0) : b0;
    const double theta = test::rotation_angle_between(a, b);
    // An orthonormal basis {a, e} of the plane through a and b, for the great-arc test.
    Q e = {b.w - test::dot4(a, b) * a.w, b.x - test::dot4(a, b) * a.x, b.y - test::dot4(a, b) * a.y,
           b.z - test::dot4(a, b) * a.z};
    const double en = std::sqrt(test::norm2(e));
    if (en < 1e-6) continue;
    e = test::scale(e, 1.0 / en);
    for (int i = 0; i <= 10; ++i) {
      const double s = i / 10.0;
      const Q q = sample_quat(track, s);
      EXPECT_NEAR(test::norm2(q), 1.0, 1e-12);
      // On the great circle through a and b: no component outside their plane.
      const double pa = test::dot4(q, a), pe = test::dot4(q, e);
      EXPECT_NEAR(pa * pa + pe * pe, 1.0, 1e-12) << trial;
      // On the short arc between them: the two angles add up to the whole.
      EXPECT_NEAR(test::rotation_angle_between(q, a) + test::rotation_angle_between(q, b), theta,
                  1e-9)
          << trial;
      const Q lerped = {a.w + s * (b.w - a.w), a.x + s * (b.x - a.x), a.y + s * (b.y - a.y),
                        a.z + s * (b.z - a.z)};
      // Componentwise inside the segment; at the last key the stored key itself comes back,
      // which may be the negation of the aligned b (the same rotation).
      if (s < 1) {
        EXPECT_TRUE(test::near_quat(q, test::normalized(lerped), 1e-12)) << trial << " s " << s;
      } else {
        EXPECT_TRUE(test::near_rotation(q, test::normalized(lerped), 1e-12)) << trial;
      }
    }
  }
}

TEST(ReferenceNlerp, IsNotConstantSpeed) {
  // 120° about Y: nlerp at s = 1/4 has not yet turned 30° (it lags the geodesic at the start).
  const Track track = quat_track(Interpolation::kNlerp, {0.0f, 1.0f},
                                 {Q{1, 0, 0, 0}, test::axis_angle({0, 1, 0}, 2 * kPi / 3)});
  const double turned = test::rotation_angle_between(sample_quat(track, 0.25), Q{1, 0, 0, 0});
  // normalise(0.75·[1, 0] + 0.25·[cos 60°, sin 60°]) has half-angle atan(0.25 sin 60 /
  // (0.75 + 0.25 cos 60)).
  const double want = 2 * std::atan2(0.25 * std::sin(kPi / 3), 0.75 + 0.25 * std::cos(kPi / 3));
  EXPECT_NEAR(turned, want, 1e-7);
  EXPECT_LT(turned, kPi / 6 - 1e-3);
}

TEST(ReferenceNlerp, NegativeDotTakesTheShortArc) {
  const glm::dvec3 z(0, 0, 1);
  const Track track = quat_track(Interpolation::kNlerp, {0.0f, 1.0f},
                                 {Q{1, 0, 0, 0}, test::neg(test::axis_angle(z, 0.5))});
  EXPECT_TRUE(test::near_rotation(sample_quat(track, 0.5), test::axis_angle(z, 0.25), 1e-7));
}

TEST(ReferenceCubic, QuaternionResultIsNormalisedHermite) {
  Random rng(208);
  // De Casteljau on the Bézier form of the Hermite segment, written without the basis.
  auto casteljau = [](double b0, double b1, double b2, double b3, double s) {
    auto mix = [s](double x, double y) { return x + (y - x) * s; };
    return mix(mix(mix(b0, b1), mix(b1, b2)), mix(mix(b1, b2), mix(b2, b3)));
  };
  for (int trial = 0; trial < 100; ++trial) {
    const std::vector<float> times = {0.5f, 1.25f};
    const Q a = rng.unit_quat();
    const Q b = hamilton(test::axis_angle(rng.unit_vector(), 1.0), a);
    std::vector<float> values = test::to_xyzw(a);
    const std::vector<float> bv = test::to_xyzw(b);
    values.insert(values.end(), bv.begin(), bv.end());
    std::vector<float> in(8), out(8);
    for (float& x : in) x = rng.uniformf(-1, 1);
    for (float& x : out) x = rng.uniformf(-1, 1);
    const Result<Track> track = Track::make_hermite(ValueType::kQuat, times, values, in, out);
    ASSERT_TRUE(track.ok()) << track.error().message;
    const double dt = 0.75;
    for (int i = 0; i <= 10; ++i) {
      const double s = i / 10.0;
      double got[4];
      reference::sample_track(*track, 0.5 + dt * s, got);
      double want[4], n2 = 0;
      for (int c = 0; c < 4; ++c) {
        const double p0 = track->values()[c], p1 = track->values()[4 + c];
        want[c] = casteljau(p0, p0 + dt * out[c] / 3, p1 - dt * in[4 + c] / 3, p1, s);
        n2 += want[c] * want[c];
      }
      double got_n2 = 0;
      for (int c = 0; c < 4; ++c) {
        EXPECT_NEAR(got[c], want[c] / std::sqrt(n2), 1e-7) << trial << " s " << s;
        got_n2 += got[c] * got[c];
      }
      EXPECT_NEAR(got_n2, 1.0, 1e-12);
    }
  }
}

TEST(ReferenceFloatArrays, EveryWeightInterpolatesOnItsOwn) {
  const std::vector<float> times = {0.0f, 1.0f, 3.0f};
  const std::vector<float> weights = {0.0f, 1.0f, 0.5f,  // key 0
                                      1.0f, 0.0f, 0.5f,  // key 1
                                      0.0f, 0.0f, 1.0f};
  const Result<Track> track =
      Track::make(ValueType::kFloat, Interpolation::kLinear, times, weights, 3);
  ASSERT_TRUE(track.ok());
  double w[3];
  reference::sample_track(*track, 0.25, w);
  EXPECT_DOUBLE_EQ(w[0], 0.25);
  EXPECT_DOUBLE_EQ(w[1], 0.75);
  EXPECT_DOUBLE_EQ(w[2], 0.5);
  reference::sample_track(*track, 2.5, w);
  EXPECT_DOUBLE_EQ(w[0], 0.25);
  EXPECT_DOUBLE_EQ(w[1], 0.0);
  EXPECT_DOUBLE_EQ(w[2], 0.875);
  const Result<Track> step =
      Track::make(ValueType::kFloat, Interpolation::kStep, times, weights, 3);
  ASSERT_TRUE(step.ok());
  reference::sample_track(*step, 2.5, w);
  EXPECT_EQ(w[0], 1.0);
  EXPECT_EQ(w[1], 0.0);
  EXPECT_EQ(w[2], 0.5);
}

// A four-joint rig: root(0) ← spine(1) ← arm(2), and prop(3) under the root.
struct Rig {
  Skeleton skeleton;
  Clip clip;
};

Rig make_rig() {
  Random rng(209);
  std::vector<Transform> rest(4);
  for (Transform& t : rest) {
    t.translation = glm::vec3(rng.vector(-1, 1));
    t.rotation = test::to_glm(rng.unit_quat());
    t.scale = glm::vec3(rng.vector(0.5, 2));
  }
  Result<Skeleton> skeleton =
      Skeleton::make({"root", "spine", "arm", "prop"}, {kNoParent, 0, 1, 0}, rest);
  EXPECT_TRUE(skeleton.ok());

  std::vector<Channel> channels;
  auto add = [&](std::int32_t joint, TargetPath path, Result<Track> track,
                 std::string property = {}) {
    EXPECT_TRUE(track.ok()) << track.error().message;
    channels.push_back(Channel{{joint, path, std::move(property)}, std::move(track).value()});
  };
  const std::vector<float> t2 = {0.0f, 2.0f};
  const std::vector<float> t3 = {0.5f, 1.0f, 2.0f};
  add(3, TargetPath::kWeights,
      Track::make(ValueType::kFloat, Interpolation::kLinear, t2,
                  std::vector<float>{0, 1, 0.5f, 1, 0, 0.5f}, 3));
  add(1, TargetPath::kRotation,
      Track::make(ValueType::kQuat, Interpolation::kLinear, t2,
                  std::vector<float>{0, 0, 0, 1, 0, 0, 1, 0}));  // 0° to 180° about Z
  add(0, TargetPath::kProperty,
      Track::make(ValueType::kFloat, Interpolation::kLinear, t3, std::vector<float>{0, 4, 2}),
      "material.glow");
  add(2, TargetPath::kTranslation,
      Track::make(ValueType::kVec3, Interpolation::kLinear, t3,
                  std::vector<float>{0, 0, 0, 1, 2, 3, 3, 2, 1}));
  add(2, TargetPath::kScale,
      Track::make(ValueType::kVec3, Interpolation::kStep, t2,
                  std::vector<float>{1, 1, 1, 2, 2, 2}));
  add(1, TargetPath::kWeights,
      Track::make(ValueType::kFloat, Interpolation::kStep, t3, std::vector<float>{1, 2, 3, 4, 5, 6},
                  2));
  Result<Clip> clip = Clip::make("test", std::move(channels), 4);
  EXPECT_TRUE(clip.ok()) << clip.error().message;
  return {std::move(skeleton).value(), std::move(clip).value()};
}

void expect_transform_eq(const Transform& got, const Transform& want, const std::string& what) {
  EXPECT_EQ(got.translation, want.translation) << what;
  EXPECT_EQ(got.rotation, want.rotation) << what;
  EXPECT_EQ(got.scale, want.scale) << what;
}

TEST(ReferenceClip, FloatOffsetsFollowChannelOrder) {
  const Rig rig = make_rig();
  const std::span<const Channel> ch = rig.clip.channels();
  ASSERT_EQ(ch.size(), 6u);
  EXPECT_EQ(ch[0].float_offset, 0);   // 3 weights of the prop
  EXPECT_EQ(ch[1].float_offset, -1);  // rotation
  EXPECT_EQ(ch[2].float_offset, 3);   // the property
  EXPECT_EQ(ch[3].float_offset, -1);
  EXPECT_EQ(ch[4].float_offset, -1);
  EXPECT_EQ(ch[5].float_offset, 4);  // 2 weights of the spine
  EXPECT_EQ(rig.clip.float_count(), 6u);
}

TEST(ReferenceClip, SamplesChannelsOverTheRestPose) {
  const Rig rig = make_rig();
  const std::span<const Transform> rest = rig.skeleton.rest_pose();
  Pose pose;
  pose.local.resize(1);  // a stale, wrongly sized pose is resized
  pose.floats.assign(10, 99.0f);
  reference::sample_clip(rig.clip, rig.skeleton, 1.5, LoopMode::kClamp, pose);
  ASSERT_EQ(pose.local.size(), 4u);
  ASSERT_EQ(pose.floats.size(), 6u);

  // The root and the prop have no transform channel: their rest transforms, exactly.
  expect_transform_eq(pose.local[0], rest[0], "root");
  expect_transform_eq(pose.local[3], rest[3], "prop");
  // The spine's rotation at 1.5 s of 0 → 2 s, 0° → 180° about Z: 135°; the rest is rest.
  EXPECT_EQ(pose.local[1].translation, rest[1].translation);
  EXPECT_EQ(pose.local[1].scale, rest[1].scale);
  EXPECT_TRUE(test::near_rotation(test::from_glm(pose.local[1].rotation),
                                  test::axis_angle({0, 0, 1}, 0.75 * kPi), 1e-6));
  // The arm: translation halfway from (1, 2, 3) at 1 s to (3, 2, 1) at 2 s; stepped scale.
  EXPECT_TRUE(test::near_vec(glm::dvec3(pose.local[2].translation), {2, 2, 2}, 1e-6));
  EXPECT_EQ(pose.local[2].scale, glm::vec3(1, 1, 1));
  EXPECT_EQ(pose.local[2].rotation, rest[2].rotation);
  // Floats: prop weights at 0.75 of the way, the property halfway from 4 to 2, stepped spine.
  EXPECT_FLOAT_EQ(pose.floats[0], 0.75f);
  EXPECT_FLOAT_EQ(pose.floats[1], 0.25f);
  EXPECT_FLOAT_EQ(pose.floats[2], 0.5f);
  EXPECT_FLOAT_EQ(pose.floats[3], 3.0f);
  EXPECT_FLOAT_EQ(pose.floats[4], 3.0f);
  EXPECT_FLOAT_EQ(pose.floats[5], 4.0f);
}

TEST(ReferenceClip, ClampHoldsEachChannelsOwnEnds) {
  const Rig rig = make_rig();
  EXPECT_EQ(rig.clip.start_time(), 0.0f);
  EXPECT_EQ(rig.clip.end_time(), 2.0f);
  Pose pose;
  // At 0.2 s the property and translation tracks (first key 0.5 s) hold their first keys.
  reference::sample_clip(rig.clip, rig.skeleton, 0.2, LoopMode::kClamp, pose);
  EXPECT_FLOAT_EQ(pose.floats[3], 0.0f);
  EXPECT_EQ(pose.local[2].translation, glm::vec3(0, 0, 0));
  EXPECT_FLOAT_EQ(pose.floats[4], 1.0f);
  // Before the clip and after it: first and last keys.
  reference::sample_clip(rig.clip, rig.skeleton, -3.0, LoopMode::kClamp, pose);
  EXPECT_FLOAT_EQ(pose.floats[0], 0.0f);
  EXPECT_EQ(pose.local[2].scale, glm::vec3(1, 1, 1));
  reference::sample_clip(rig.clip, rig.skeleton, 7.0, LoopMode::kClamp, pose);
  EXPECT_FLOAT_EQ(pose.floats[0], 1.0f);
  EXPECT_FLOAT_EQ(pose.floats[3], 2.0f);
  EXPECT_EQ(pose.local[2].translation, glm::vec3(3, 2, 1));
  EXPECT_EQ(pose.local[2].scale, glm::vec3(2, 2, 2));
}

TEST(ReferenceClip, LoopAndPingPongMapTimeBeforeSampling) {
  const Rig rig = make_rig();
  Pose got, want;
  // Loop: 2.5 s plays like 0.5 s, −0.5 s like 1.5 s. Ping-pong: 2.5 s plays like 1.5 s.
  const struct {
    double time;
    LoopMode mode;
    double same_as;
  } cases[] = {{2.5, LoopMode::kLoop, 0.5},      {-0.5, LoopMode::kLoop, 1.5},
               {9.25, LoopMode::kLoop, 1.25},    {2.5, LoopMode::kPingPong, 1.5},
               {-0.5, LoopMode::kPingPong, 0.5}, {5.0, LoopMode::kPingPong, 1.0}};
  for (const auto& c : cases) {
    reference::sample_clip(rig.clip, rig.skeleton, c.time, c.mode, got);
    reference::sample_clip(rig.clip, rig.skeleton, c.same_as, LoopMode::kClamp, want);
    for (std::size_t j = 0; j < 4; ++j) {
      EXPECT_TRUE(test::near_vec(glm::dvec3(got.local[j].translation),
                                 glm::dvec3(want.local[j].translation), 1e-6))
          << c.time << " joint " << j;
      EXPECT_TRUE(test::near_rotation(test::from_glm(got.local[j].rotation),
                                      test::from_glm(want.local[j].rotation), 1e-6))
          << c.time << " joint " << j;
      EXPECT_EQ(got.local[j].scale, want.local[j].scale) << c.time << " joint " << j;
    }
    for (std::size_t i = 0; i < want.floats.size(); ++i) {
      EXPECT_NEAR(got.floats[i], want.floats[i], 1e-6) << c.time << " float " << i;
    }
  }
}

}  // namespace
}  // namespace inbetween
