// Track building and validation: every malformed input is refused with a message that names the
// problem (and the caller's context), and well-formed input is stored exactly as given.
#include "inbetween/track.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "test_util.h"

namespace inbetween {
namespace {

using test::fails_with;

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

TrackOptions with_context(std::string context) {
  TrackOptions options;
  options.context = std::move(context);
  return options;
}

Result<Track> float_track(std::vector<float> times, std::vector<float> values,
                          Interpolation mode = Interpolation::kLinear) {
  return Track::make(ValueType::kFloat, mode, times, values, 0, with_context("joint 'hip' x"));
}

TEST(TrackValidation, EmptyTrackIsRefused) {
  const Result<Track> t = float_track({}, {});
  EXPECT_TRUE(fails_with(t, "at least one key"));
  EXPECT_TRUE(fails_with(t, "joint 'hip' x"));
  EXPECT_TRUE(
      fails_with(Track::make_hermite(ValueType::kVec3, {}, {}, {}, {}), "at least one key"));
  EXPECT_TRUE(fails_with(Track::make_catmull_rom(ValueType::kVec3, {}, {}, EndTangents::kZero),
                         "at least one key"));
  EXPECT_TRUE(fails_with(Track::make_bezier(ValueType::kVec3, {}, {}, {}, {}), "at least one key"));
}

TEST(TrackValidation, UnsortedTimesAreRefusedNamingTheKeys) {
  const Result<Track> t = float_track({0.0f, 1.0f, 0.5f}, {1, 2, 3});
  EXPECT_TRUE(fails_with(t, "strictly increasing"));
  EXPECT_TRUE(fails_with(t, "key 2 (0.5 s)"));
  EXPECT_TRUE(fails_with(t, "key 1 (1 s)"));
  EXPECT_TRUE(fails_with(t, "joint 'hip' x"));
}

TEST(TrackValidation, DuplicateTimesAreRefusedAsDuplicates) {
  const Result<Track> t = float_track({0.0f, 0.25f, 0.25f}, {1, 2, 3});
  EXPECT_TRUE(fails_with(t, "duplicate"));
  EXPECT_TRUE(fails_with(t, "strictly increasing"));
  EXPECT_TRUE(fails_with(t, "keys 1 and 2"));
  EXPECT_TRUE(fails_with(t, "0.25 s"));
  // Every builder validates times the same way.
  const std::vector<float> times = {1.0f, 1.0f}, v = {0, 0, 0, 0, 0, 0};
  EXPECT_TRUE(fails_with(Track::make_hermite(ValueType::kVec3, times, v, v, v), "duplicate"));
  EXPECT_TRUE(fails_with(Track::make_catmull_rom(ValueType::kVec3, times, v, EndTangents::kZero),
                         "duplicate"));
  EXPECT_TRUE(fails_with(Track::make_bezier(ValueType::kVec3, times, v, v, v), "duplicate"));
}

TEST(TrackValidation, NonFiniteTimesAreRefused) {
  for (float bad : {kNan, kInf, -kInf}) {
    const Result<Track> t = float_track({0.0f, bad, 2.0f}, {1, 2, 3});
    EXPECT_TRUE(fails_with(t, "key 1 has a non-finite time")) << bad;
    // A NaN must not slip through the ordering test (NaN compares false with everything).
    const Result<Track> first = float_track({bad}, {1});
    EXPECT_TRUE(fails_with(first, "non-finite time")) << bad;
  }
}

TEST(TrackValidation, NonFiniteValuesAreRefusedNamingKeyAndComponent) {
  for (float bad : {kNan, kInf, -kInf}) {
    const std::vector<float> times = {0.0f, 1.0f};
    const std::vector<float> values = {0, 0, 0, 1, bad, 2};
    const Result<Track> t =
        Track::make(ValueType::kVec3, Interpolation::kLinear, times, values, 0, with_context("c"));
    EXPECT_TRUE(fails_with(t, "value of key 1 component 1 is not finite")) << bad;
    const std::vector<float> zeros(6, 0.0f);
    EXPECT_TRUE(fails_with(Track::make_hermite(ValueType::kVec3, times, zeros, values, zeros),
                           "in-tangents of key 1 component 1 is not finite"));
    EXPECT_TRUE(fails_with(Track::make_hermite(ValueType::kVec3, times, zeros, zeros, values),
                           "out-tangents of key 1 component 1"));
    EXPECT_TRUE(fails_with(Track::make_bezier(ValueType::kVec3, times, zeros, values, zeros),
                           "in-handles of key 1 component 1"));
    EXPECT_TRUE(
        fails_with(Track::make_catmull_rom(ValueType::kVec3, times, values, EndTangents::kOneSided),
                   "value of key 1 component 1"));
  }
}

TEST(TrackValidation, WrongValueCountIsRefused) {
  const std::vector<float> times = {0.0f, 1.0f, 2.0f};
  const std::vector<float> values(8, 0.0f);  // 3 vec3 keys need 9
  const Result<Track> t = Track::make(ValueType::kVec3, Interpolation::kLinear, times, values);
  EXPECT_TRUE(fails_with(t, "expected 9 floats of values for 3 keys of 3 components, got 8"));
  const std::vector<float> nine(9, 0.0f);
  EXPECT_TRUE(fails_with(Track::make_hermite(ValueType::kVec3, times, nine, values, nine),
                         "expected 9 floats of in-tangents"));
  EXPECT_TRUE(fails_with(Track::make_hermite(ValueType::kVec3, times, nine, nine, values),
                         "expected 9 floats of out-tangents"));
  EXPECT_TRUE(fails_with(Track::make_bezier(ValueType::kVec3, times, nine, nine, values),
                         "expected 9 floats of out-handles"));
  // A float array of 2 weights per key: 3 keys need 6 floats.
  EXPECT_TRUE(fails_with(Track::make(ValueType::kFloat, Interpolation::kLinear, times, nine, 2),
                         "expected 6 floats"));
}

TEST(TrackValidation, WrongComponentCountIsRefused) {
  const std::vector<float> times = {0.0f};
  const std::vector<float> values = {0, 0};
  EXPECT_TRUE(fails_with(Track::make(ValueType::kVec3, Interpolation::kLinear, times, values, 2),
                         "vec3 values cannot have 2 components"));
  EXPECT_TRUE(fails_with(Track::make(ValueType::kQuat, Interpolation::kLinear, times, values, 3),
                         "quat values cannot have 3 components"));
  EXPECT_TRUE(fails_with(Track::make(ValueType::kFloat, Interpolation::kLinear, times, values, -1),
                         "float values cannot have -1 components"));
  // The matching explicit count is fine.
  EXPECT_TRUE(Track::make(ValueType::kVec2, Interpolation::kLinear, times, values, 2).ok());
}

TEST(TrackValidation, ZeroQuaternionIsAlwaysRefused) {
  const std::vector<float> times = {0.0f, 1.0f};
  const std::vector<float> values = {0, 0, 0, 1, 0, 0, 0, 0};
  for (NonUnitQuatPolicy policy :
       {NonUnitQuatPolicy::kNormalizeWithWarning, NonUnitQuatPolicy::kRefuse}) {
    TrackOptions options = with_context("rot");
    options.non_unit_quat = policy;
    const Result<Track> t =
        Track::make(ValueType::kQuat, Interpolation::kLinear, times, values, 0, options);
    EXPECT_TRUE(fails_with(t, "rotation key 1 is a zero quaternion"));
    EXPECT_TRUE(fails_with(t, "rot"));
  }
  const std::vector<float> t4(8, 0.0f);
  EXPECT_TRUE(
      fails_with(Track::make_hermite(ValueType::kQuat, times, values, t4, t4), "zero quaternion"));
}

TEST(TrackValidation, NonUnitQuaternionIsNormalisedWithWarning) {
  const std::vector<float> times = {0.0f, 1.0f};
  const std::vector<float> values = {0, 0, 0, 2, 0, 3, 0, 4};  // norms 2 and 5
  std::vector<std::string> warnings;
  TrackOptions options = with_context("anim 'Walk' channel 3");
  options.warnings = &warnings;
  const Result<Track> t =
      Track::make(ValueType::kQuat, Interpolation::kLinear, times, values, 0, options);
  ASSERT_TRUE(t.ok()) << t.error().message;
  const std::vector<float> want = {0, 0, 0, 1, 0, 0.6f, 0, 0.8f};
  ASSERT_EQ(t->values().size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_FLOAT_EQ(t->values()[i], want[i]) << i;
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_NE(warnings[0].find("anim 'Walk' channel 3"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("rotation key 0 normalised"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[0].find("norm was 2"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[1].find("rotation key 1"), std::string::npos) << warnings[1];
  EXPECT_NE(warnings[1].find("norm was 5"), std::string::npos) << warnings[1];

  // Without a warnings sink the track is still built and normalised.
  const Result<Track> quiet = Track::make(ValueType::kQuat, Interpolation::kLinear, times, values);
  ASSERT_TRUE(quiet.ok());
  EXPECT_FLOAT_EQ(quiet->values()[7], 0.8f);
}

TEST(TrackValidation, CatmullRomRotationsWarnOncePerNonUnitKey) {
  const std::vector<float> times = {0.0f, 1.0f, 2.0f};
  const std::vector<float> values = {0, 0, 0, 2, 0, 0, 0, 1, 0, 0, 0, -3};
  std::vector<std::string> warnings;
  TrackOptions options;
  options.warnings = &warnings;
  const Result<Track> t =
      Track::make_catmull_rom(ValueType::kQuat, times, values, EndTangents::kZero, 0, options);
  ASSERT_TRUE(t.ok()) << t.error().message;
  ASSERT_EQ(warnings.size(), 2u);
  EXPECT_NE(warnings[0].find("rotation key 0"), std::string::npos);
  EXPECT_NE(warnings[1].find("rotation key 2"), std::string::npos);
  // Key 2 (−identity) is stored on key 1's hemisphere, so the identity track has zero tangents.
  EXPECT_EQ(t->values()[11], 1.0f);
  for (float x : t->out_tangents()) EXPECT_EQ(x, 0.0f);
}

TEST(TrackValidation, NonUnitQuaternionIsRefusedUnderKRefuse) {
  const std::vector<float> times = {0.0f, 1.0f};
  const std::vector<float> values = {0, 0, 0, 1, 0, 0, 0, 1.5f};
  TrackOptions options = with_context("rot");
  options.non_unit_quat = NonUnitQuatPolicy::kRefuse;
  const Result<Track> t =
      Track::make(ValueType::kQuat, Interpolation::kLinear, times, values, 0, options);
  EXPECT_TRUE(fails_with(t, "rotation key 1 is not a unit quaternion (norm 1.5)"));
  // Within kQuatUnitTolerance the key is accepted (and normalised) under either policy.
  const float near_one = 1.0f + 0.5f * kQuatUnitTolerance;
  const std::vector<float> close = {0, 0, 0, 1, 0, 0, 0, near_one};
  std::vector<std::string> warnings;
  options.warnings = &warnings;
  const Result<Track> ok =
      Track::make(ValueType::kQuat, Interpolation::kLinear, times, close, 0, options);
  ASSERT_TRUE(ok.ok()) << ok.error().message;
  EXPECT_FLOAT_EQ(ok->values()[7], 1.0f);
  EXPECT_TRUE(warnings.empty());
}

TEST(TrackValidation, NonFiniteQuaternionIsRefused) {
  const std::vector<float> times = {0.0f};
  const std::vector<float> values = {0, kNan, 0, 1};
  EXPECT_TRUE(
      fails_with(Track::make(ValueType::kQuat, Interpolation::kStep, times, values), "not finite"));
}

TEST(TrackValidation, NlerpOnlyForQuaternions) {
  const std::vector<float> times = {0.0f, 1.0f};
  const std::vector<float> values = {0, 0, 0, 1, 1, 1};
  EXPECT_TRUE(fails_with(Track::make(ValueType::kVec3, Interpolation::kNlerp, times, values),
                         "nlerp applies to rotations only, not vec3"));
  EXPECT_TRUE(fails_with(Track::make(ValueType::kFloat, Interpolation::kNlerp, times, values, 3),
                         "not float"));
  const std::vector<float> quats = {0, 0, 0, 1, 0, 0, 1, 0};
  EXPECT_TRUE(Track::make(ValueType::kQuat, Interpolation::kNlerp, times, quats).ok());
}

TEST(TrackValidation, CubicThroughMakeIsRefused) {
  const std::vector<float> times = {0.0f, 1.0f};
  const std::vector<float> values = {0, 1};
  EXPECT_TRUE(fails_with(Track::make(ValueType::kFloat, Interpolation::kCubic, times, values),
                         "cubic tracks need tangents"));
  EXPECT_TRUE(fails_with(Track::make(ValueType::kFloat, Interpolation::kCubic, times, values),
                         "make_hermite"));
}

TEST(TrackValidation, ErrorsWithoutContextSayTrack) {
  EXPECT_TRUE(fails_with(Track::make(ValueType::kFloat, Interpolation::kStep, {}, {}),
                         "track: a track needs at least one key"));
}

TEST(Track, StoresKeysExactly) {
  const std::vector<float> times = {-0.5f, 0.0f, 1.25f};
  const std::vector<float> values = {1, 2, 3, 4, 5, 6};
  const Result<Track> t = Track::make(ValueType::kFloat, Interpolation::kStep, times, values, 2);
  ASSERT_TRUE(t.ok()) << t.error().message;
  EXPECT_EQ(t->type(), ValueType::kFloat);
  EXPECT_EQ(t->interpolation(), Interpolation::kStep);
  EXPECT_EQ(t->components(), 2);
  EXPECT_EQ(t->key_count(), 3u);
  EXPECT_EQ(std::vector<float>(t->times().begin(), t->times().end()), times);
  EXPECT_EQ(std::vector<float>(t->values().begin(), t->values().end()), values);
  EXPECT_EQ(t->start_time(), -0.5f);
  EXPECT_EQ(t->end_time(), 1.25f);
  EXPECT_EQ(t->value(1)[0], 3.0f);
  EXPECT_EQ(t->value(1)[1], 4.0f);
  EXPECT_TRUE(t->in_tangents().empty());
  EXPECT_TRUE(t->out_tangents().empty());
}

TEST(Track, SingleKeyIsValid) {
  const std::vector<float> times = {3.0f};
  const std::vector<float> values = {7.0f};
  const Result<Track> t = Track::make(ValueType::kFloat, Interpolation::kLinear, times, values);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->start_time(), 3.0f);
  EXPECT_EQ(t->end_time(), 3.0f);
  const Result<Track> c =
      Track::make_catmull_rom(ValueType::kFloat, times, values, EndTangents::kOneSided);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->out_tangents()[0], 0.0f);
}

TEST(Track, HermiteStoresTangentsPerSecond) {
  const std::vector<float> times = {0.0f, 2.0f};
  const std::vector<float> values = {0, 0, 1, 1};
  const std::vector<float> in = {5, 6, 7, 8}, out = {1, 2, 3, 4};
  const Result<Track> t = Track::make_hermite(ValueType::kVec2, times, values, in, out);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->interpolation(), Interpolation::kCubic);
  EXPECT_EQ(std::vector<float>(t->in_tangents().begin(), t->in_tangents().end()), in);
  EXPECT_EQ(std::vector<float>(t->out_tangents().begin(), t->out_tangents().end()), out);
}

TEST(Track, NamesOfEnums) {
  EXPECT_STREQ(to_string(ValueType::kFloat), "float");
  EXPECT_STREQ(to_string(ValueType::kVec2), "vec2");
  EXPECT_STREQ(to_string(ValueType::kVec3), "vec3");
  EXPECT_STREQ(to_string(ValueType::kVec4), "vec4");
  EXPECT_STREQ(to_string(ValueType::kQuat), "quat");
  EXPECT_STREQ(to_string(Interpolation::kStep), "step");
  EXPECT_STREQ(to_string(Interpolation::kLinear), "linear");
  EXPECT_STREQ(to_string(Interpolation::kNlerp), "nlerp");
  EXPECT_STREQ(to_string(Interpolation::kCubic), "cubic");
  EXPECT_EQ(components_of(ValueType::kFloat), 1);
  EXPECT_EQ(components_of(ValueType::kVec2), 2);
  EXPECT_EQ(components_of(ValueType::kVec3), 3);
  EXPECT_EQ(components_of(ValueType::kVec4), 4);
  EXPECT_EQ(components_of(ValueType::kQuat), 4);
}

const std::vector<float> kTimes = {0.0f, 0.5f, 2.0f};

TEST(MakeTrack, Float) {
  const std::vector<float> v = {1.5f, -2.0f, 4.0f};
  const Result<Track> t = make_track<float>(Interpolation::kLinear, kTimes, v);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->type(), ValueType::kFloat);
  EXPECT_EQ(t->components(), 1);
  EXPECT_EQ(std::vector<float>(t->values().begin(), t->values().end()), v);
}

TEST(MakeTrack, Vec2) {
  const std::vector<glm::vec2> v = {{1, 2}, {3, 4}, {5, 6}};
  const Result<Track> t = make_track<glm::vec2>(Interpolation::kStep, kTimes, v);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->type(), ValueType::kVec2);
  EXPECT_EQ(std::vector<float>(t->values().begin(), t->values().end()),
            (std::vector<float>{1, 2, 3, 4, 5, 6}));
}

TEST(MakeTrack, Vec3) {
  const std::vector<glm::vec3> v = {{1, 2, 3}, {4, 5, 6}, {7, 8, 9}};
  const Result<Track> t = make_track<glm::vec3>(Interpolation::kLinear, kTimes, v);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->type(), ValueType::kVec3);
  EXPECT_EQ(t->components(), 3);
  EXPECT_EQ(std::vector<float>(t->values().begin(), t->values().end()),
            (std::vector<float>{1, 2, 3, 4, 5, 6, 7, 8, 9}));
}

TEST(MakeTrack, Vec4) {
  const std::vector<glm::vec4> v = {{1, 2, 3, 4}, {5, 6, 7, 8}, {9, 10, 11, 12}};
  const Result<Track> t = make_track<glm::vec4>(Interpolation::kLinear, kTimes, v);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->type(), ValueType::kVec4);
  EXPECT_EQ(t->value(2)[3], 12.0f);
}

TEST(MakeTrack, QuatIsStoredXYZW) {
  // glm::quat(w, x, y, z): the stored order is glTF's x, y, z, w.
  const std::vector<glm::quat> v = {glm::quat(1, 0, 0, 0), glm::quat(0.6f, 0, 0.8f, 0),
                                    glm::quat(0, 0.6f, 0, 0.8f)};
  const Result<Track> t = make_track<glm::quat>(Interpolation::kLinear, kTimes, v);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->type(), ValueType::kQuat);
  EXPECT_EQ(t->components(), 4);
  EXPECT_EQ(std::vector<float>(t->values().begin(), t->values().end()),
            (std::vector<float>{0, 0, 0, 1, 0, 0.8f, 0, 0.6f, 0.6f, 0, 0.8f, 0}));
}

TEST(MakeTrack, PassesOptionsAndValidates) {
  const std::vector<glm::vec3> v = {{1, 2, 3}, {4, 5, 6}};
  EXPECT_TRUE(fails_with(
      make_track<glm::vec3>(Interpolation::kLinear, kTimes, v, with_context("joint 4 translation")),
      "joint 4 translation: expected 9 floats"));
}

TEST(Flatten, OrdersComponentsPerKey) {
  const std::vector<glm::vec3> v = {{1, 2, 3}, {4, 5, 6}};
  EXPECT_EQ(flatten(std::span<const glm::vec3>(v)), (std::vector<float>{1, 2, 3, 4, 5, 6}));
  const std::vector<glm::quat> q = {glm::quat(4, 1, 2, 3)};
  EXPECT_EQ(flatten(std::span<const glm::quat>(q)), (std::vector<float>{1, 2, 3, 4}));
}

}  // namespace
}  // namespace inbetween
