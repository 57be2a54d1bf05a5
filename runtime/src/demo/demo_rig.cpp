#include "inbetween/demo_rig.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "inbetween/math.h"
#include "inbetween/track.h"

namespace inbetween::demo {

namespace {

constexpr float kPi = 3.14159265358979f;
constexpr float kTau = 2.0f * kPi;

constexpr float deg(float degrees) { return degrees * kPi / 180.0f; }

// The demo is built from constants, so a failure here is a bug in this file, not an input error:
// it aborts with the message rather than returning an asset that would mislead every test.
template <class T>
T must(Result<T> result) {
  if (!result) {
    std::fprintf(stderr, "inbetween::demo: %s\n", result.error().message.c_str());
    std::abort();
  }
  return std::move(result).value();
}

const glm::vec3 kX{1.0f, 0.0f, 0.0f};
const glm::vec3 kY{0.0f, 1.0f, 0.0f};
const glm::vec3 kZ{0.0f, 0.0f, 1.0f};

glm::quat rx(float angle_rad) { return quat_from_axis_angle(kX, angle_rad); }
glm::quat ry(float angle_rad) { return quat_from_axis_angle(kY, angle_rad); }
glm::quat rz(float angle_rad) { return quat_from_axis_angle(kZ, angle_rad); }

// Yaw about Y outermost, then pitch about X, then roll about Z innermost: R = Ry · Rx · Rz.
glm::quat yaw_pitch_roll(float yaw_rad, float pitch_rad, float roll_rad) {
  return quat_from_euler(glm::vec3(pitch_rad, yaw_rad, roll_rad), EulerOrder::kYXZ);
}

// Reflection in the YZ plane (x → −x) maps the left side onto the right. A rotation conjugated
// by that reflection keeps its X axis component and flips Y and Z: (w, x, y, z) → (w, x, −y, −z).
glm::vec3 mirror(const glm::vec3& v) { return {-v.x, v.y, v.z}; }
glm::quat mirror(const glm::quat& q) { return glm::quat(q.w, q.x, -q.y, -q.z); }

// ---------------------------------------------------------------------------------------------
// The rig.

struct RigBuilder {
  std::vector<std::string> names;
  std::vector<std::int32_t> parents;
  std::vector<Transform> rest;

  std::int32_t index_of(std::string_view name) const {
    for (std::size_t j = 0; j < names.size(); ++j) {
      if (names[j] == name) return std::int32_t(j);
    }
    return kNoParent;
  }

  void add(std::string name, std::string_view parent, glm::vec3 offset_m) {
    const std::int32_t p = parent.empty() ? kNoParent : index_of(parent);
    assert(parent.empty() || p != kNoParent);
    names.push_back(std::move(name));
    parents.push_back(p);
    Transform t;
    t.translation = offset_m;
    rest.push_back(t);
  }

  // Adds a left-side joint ("Left" + name) and its mirror image ("Right" + name).
  void add_pair(const std::string& name, const std::string& parent, glm::vec3 left_offset_m,
                bool parent_is_sided) {
    add("Left" + name, parent_is_sided ? "Left" + parent : parent, left_offset_m);
    add("Right" + name, parent_is_sided ? "Right" + parent : parent, mirror(left_offset_m));
  }
};

Skeleton make_skeleton() {
  RigBuilder rig;
  // Proportions of an adult about 1.71 m tall (toe joints 2 cm above the ground, HeadTop at the
  // crown), T-pose, arms along ±X.
  rig.add("Hips", "", {0.0f, 0.95f, 0.0f});
  rig.add("Spine", "Hips", {0.0f, 0.10f, 0.0f});
  rig.add("Chest", "Spine", {0.0f, 0.12f, 0.0f});
  rig.add("UpperChest", "Chest", {0.0f, 0.13f, 0.0f});
  rig.add("Neck", "UpperChest", {0.0f, 0.14f, -0.01f});
  rig.add("Head", "Neck", {0.0f, 0.10f, 0.02f});
  rig.add("HeadTop", "Head", {0.0f, 0.19f, 0.0f});
  rig.add("Jaw", "Head", {0.0f, -0.02f, 0.04f});
  rig.add_pair("Eye", "Head", {0.032f, 0.09f, 0.08f}, false);

  rig.add_pair("Shoulder", "UpperChest", {0.03f, 0.10f, 0.0f}, false);
  rig.add_pair("UpperArm", "Shoulder", {0.15f, 0.02f, -0.01f}, true);
  rig.add_pair("LowerArm", "UpperArm", {0.28f, 0.0f, 0.0f}, true);
  rig.add_pair("Hand", "LowerArm", {0.25f, 0.0f, 0.0f}, true);
  struct Finger {
    const char* name;
    glm::vec3 base, middle, tip;  // offsets of joints 1, 2, 3 from their parents
  };
  const Finger fingers[] = {
      {"Thumb", {0.020f, -0.010f, 0.035f}, {0.035f, 0.0f, 0.015f}, {0.030f, 0.0f, 0.010f}},
      {"Index", {0.090f, 0.005f, 0.030f}, {0.040f, 0.0f, 0.0f}, {0.025f, 0.0f, 0.0f}},
      {"Middle", {0.095f, 0.005f, 0.010f}, {0.045f, 0.0f, 0.0f}, {0.028f, 0.0f, 0.0f}},
      {"Ring", {0.090f, 0.003f, -0.010f}, {0.040f, 0.0f, 0.0f}, {0.026f, 0.0f, 0.0f}},
      {"Pinky", {0.080f, 0.0f, -0.030f}, {0.030f, 0.0f, 0.0f}, {0.020f, 0.0f, 0.0f}},
  };
  for (const Finger& f : fingers) {
    const std::string name = std::string("Hand") + f.name;
    rig.add_pair(name + "1", "Hand", f.base, true);
    rig.add_pair(name + "2", name + "1", f.middle, true);
    rig.add_pair(name + "3", name + "2", f.tip, true);
  }

  rig.add_pair("UpperLeg", "Hips", {0.09f, -0.06f, 0.0f}, false);
  rig.add_pair("LowerLeg", "UpperLeg", {0.0f, -0.42f, 0.0f}, true);
  rig.add_pair("Foot", "LowerLeg", {0.0f, -0.40f, -0.01f}, true);
  rig.add_pair("Toes", "Foot", {0.0f, -0.05f, 0.13f}, true);
  rig.add_pair("ToesEnd", "Toes", {0.0f, 0.0f, 0.06f}, true);

  return must(Skeleton::make(std::move(rig.names), std::move(rig.parents), std::move(rig.rest)));
}

// ---------------------------------------------------------------------------------------------
// Channels.

class ClipBuilder {
 public:
  ClipBuilder(std::string name, const Skeleton& skeleton)
      : name_(std::move(name)), skeleton_(skeleton) {}

  void add(std::string_view joint, TargetPath path, Track track) {
    const std::int32_t j = skeleton_.find_joint(joint);
    assert(j >= 0);
    Channel channel;
    channel.target.joint = j;
    channel.target.path = path;
    channel.track = std::move(track);
    channels_.push_back(std::move(channel));
  }

  TrackOptions options(std::string_view joint, TargetPath path) const {
    TrackOptions o;
    // Keys are built as unit quaternions, so anything off is a bug to refuse, not to repair.
    o.non_unit_quat = NonUnitQuatPolicy::kRefuse;
    o.context = "demo clip '" + name_ + "' " + std::string(joint) + " " + to_string(path);
    return o;
  }

  Clip build() && {
    return must(Clip::make(std::move(name_), std::move(channels_), skeleton_.joint_count()));
  }

 private:
  std::string name_;
  const Skeleton& skeleton_;
  std::vector<Channel> channels_;
};

// Quaternion keys interpolated component-wise (the cubic modes) must sit on one hemisphere, or
// the curve would swing through the far side of the sphere. Flip each key next to its
// predecessor (q and −q are the same rotation).
std::vector<glm::quat> one_hemisphere(std::vector<glm::quat> keys) {
  for (std::size_t k = 1; k < keys.size(); ++k) {
    if (glm::dot(keys[k - 1], keys[k]) < 0.0f) keys[k] = -keys[k];
  }
  return keys;
}

template <class T>
Track catmull_rom(const ClipBuilder& clip, std::string_view joint, TargetPath path,
                  std::vector<float> times, std::vector<T> values) {
  if constexpr (std::is_same_v<T, glm::quat>) values = one_hemisphere(std::move(values));
  return must(Track::make_catmull_rom(kValueTypeOf<T>, times, flatten(std::span<const T>(values)),
                                      EndTangents::kZero, 0, clip.options(joint, path)));
}

// Bézier keys with "auto" handles, as an animation editor places them: each key's two handles
// lie on the line through it parallel to the chord between its neighbours (so the curve is C1),
// each reaching kHandle × the adjacent segment's duration along that chord's slope. The first and
// last keys get flat handles, so the motion eases out of and into rest.
template <class T>
Track bezier(const ClipBuilder& clip, std::string_view joint, TargetPath path,
             std::vector<float> times, std::vector<T> values) {
  if constexpr (std::is_same_v<T, glm::quat>) values = one_hemisphere(std::move(values));
  const std::size_t n = values.size();
  std::vector<T> in_handles(values), out_handles(values);
  constexpr float kHandle = 0.5f;  // 1/3 would reproduce Catmull-Rom's speed through a key
  for (std::size_t k = 1; k + 1 < n; ++k) {
    const T slope = (values[k + 1] - values[k - 1]) * (1.0f / (times[k + 1] - times[k - 1]));
    in_handles[k] = values[k] - slope * (kHandle * (times[k] - times[k - 1]));
    out_handles[k] = values[k] + slope * (kHandle * (times[k + 1] - times[k]));
  }
  const std::span<const T> v(values), in(in_handles), out(out_handles);
  return must(Track::make_bezier(kValueTypeOf<T>, times, flatten(v), flatten(in), flatten(out), 0,
                                 clip.options(joint, path)));
}

template <class T>
Track keyed(const ClipBuilder& clip, std::string_view joint, TargetPath path,
            Interpolation interpolation, const std::vector<float>& times,
            const std::vector<T>& values) {
  return must(make_track<T>(interpolation, times, values, clip.options(joint, path)));
}

// Arms hang 78° below the T-pose (a relaxed stance); the left arm lies along +X, so lowering it
// is a negative turn about +Z.
constexpr float kArmDown = deg(-78.0f);

// ---------------------------------------------------------------------------------------------
// "walk": a 1.0 s cycle sampled at 30 Hz. Phase p ∈ [0, 1): the left foot is furthest forward
// at p = 0.25 and furthest back at p = 0.75; the right leg runs half a cycle behind, and each arm
// swings with the opposite leg.

struct WalkPose {
  glm::vec3 hips_translation;
  glm::quat hips, spine, chest, neck, head;
  // Left-side joints at phase p; the right side is the mirror image at p + 0.5.
  glm::quat upper_leg, lower_leg, foot, toes, upper_arm, lower_arm, hand;
};

WalkPose walk_pose(float p) {
  const float s = std::sin(kTau * p);
  const float c = std::cos(kTau * p);
  WalkPose pose;
  // Highest when the legs pass each other (p = 0, 0.5), lowest when they are spread; the pelvis
  // sways over the stance leg (left stance peaks at p = 0.5).
  const float bob_m = 0.03f * 0.5f * (1.0f - std::cos(2.0f * kTau * p));
  pose.hips_translation = {-0.02f * c, 0.95f - bob_m, 0.0f};
  // The pelvis turns with the swinging leg and drops on the swing side; the chest turns the other
  // way, the head stays almost level.
  pose.hips = yaw_pitch_roll(deg(-6.0f) * s, deg(2.0f), deg(3.0f) * c);
  pose.spine = yaw_pitch_roll(deg(3.0f) * s, deg(1.0f) * std::cos(2.0f * kTau * p), 0.0f);
  pose.chest = yaw_pitch_roll(deg(4.0f) * s, 0.0f, deg(-2.0f) * c);
  pose.neck = yaw_pitch_roll(deg(-0.5f) * s, deg(-1.0f), 0.0f);
  pose.head = yaw_pitch_roll(0.0f, deg(-1.5f) * std::cos(2.0f * kTau * p), deg(-1.0f) * c);

  // A leg along −Y turned by angle a about +X points to (0, −cos a, −sin a): negative angles
  // bring the foot forward (+Z). Flexion is a little larger forward than backward.
  const float hip_rad = deg(-7.0f) + deg(-24.0f) * s;
  // The knee bends most in mid-swing (p = 0, the leg travelling forward) and stays nearly
  // straight in stance; the squared clamp keeps the curve smooth where it meets the straight part.
  const float swing = std::max(0.0f, c);
  const float knee_rad = deg(5.0f) + deg(55.0f) * swing * swing;
  pose.upper_leg = rx(hip_rad);
  pose.lower_leg = rx(knee_rad);
  // The ankle undoes most of the thigh and shin angles, so the sole stays roughly level; the
  // toes bend up as the heel lifts behind.
  pose.foot = rx(-0.8f * (hip_rad + knee_rad));
  pose.toes = rx(deg(-20.0f) * std::max(0.0f, -s) * std::max(0.0f, -s));

  // The left arm swings forward (−X turn) while the right leg is forward (p = 0.75).
  const float arm_rad = deg(18.0f) * s;
  pose.upper_arm = quat_mul(rx(arm_rad), rz(kArmDown));
  // Elbows bend more on the forward swing; the forearm folds forward, a −Y turn on the left.
  pose.lower_arm = ry(deg(-15.0f) + deg(-12.0f) * 0.5f * (1.0f - s));
  pose.hand = rz(deg(-8.0f));
  return pose;
}

Clip make_walk(const Skeleton& skeleton) {
  constexpr int kKeyIntervals = 30;  // 1.0 s at 30 Hz
  constexpr float kCycleS = 1.0f;
  std::vector<float> times(kKeyIntervals + 1);
  std::vector<WalkPose> left(kKeyIntervals + 1), right(kKeyIntervals + 1);
  for (int k = 0; k <= kKeyIntervals; ++k) {
    times[k] = kCycleS * float(k) / float(kKeyIntervals);
    // k % intervals makes the last key the first one exactly, so the loop is seamless.
    const int phase_key = k % kKeyIntervals;
    left[k] = walk_pose(float(phase_key) / float(kKeyIntervals));
    right[k] =
        walk_pose(float((phase_key + kKeyIntervals / 2) % kKeyIntervals) / float(kKeyIntervals));
  }

  ClipBuilder clip("walk", skeleton);
  auto rotation = [&](std::string_view joint, auto member, bool mirrored) {
    std::vector<glm::quat> keys;
    for (const WalkPose& pose : mirrored ? right : left) {
      keys.push_back(mirrored ? mirror(pose.*member) : pose.*member);
    }
    clip.add(joint, TargetPath::kRotation,
             keyed(clip, joint, TargetPath::kRotation, Interpolation::kLinear, times, keys));
  };
  std::vector<glm::vec3> hips_translation;
  for (const WalkPose& pose : left) hips_translation.push_back(pose.hips_translation);
  clip.add("Hips", TargetPath::kTranslation,
           keyed(clip, "Hips", TargetPath::kTranslation, Interpolation::kLinear, times,
                 hips_translation));
  rotation("Hips", &WalkPose::hips, false);
  rotation("Spine", &WalkPose::spine, false);
  rotation("Chest", &WalkPose::chest, false);
  rotation("Neck", &WalkPose::neck, false);
  rotation("Head", &WalkPose::head, false);
  const std::pair<const char*, glm::quat WalkPose::*> sided[] = {
      {"UpperLeg", &WalkPose::upper_leg}, {"LowerLeg", &WalkPose::lower_leg},
      {"Foot", &WalkPose::foot},          {"Toes", &WalkPose::toes},
      {"UpperArm", &WalkPose::upper_arm}, {"LowerArm", &WalkPose::lower_arm},
      {"Hand", &WalkPose::hand},
  };
  for (const auto& [name, member] : sided) {
    rotation(std::string("Left") + name, member, false);
    rotation(std::string("Right") + name, member, true);
  }
  return std::move(clip).build();
}

// ---------------------------------------------------------------------------------------------
// "wave": 3.0 s. Poses are authored for the left side and mirrored onto the right arm.

Clip make_wave(const Skeleton& skeleton) {
  ClipBuilder clip("wave", skeleton);
  const glm::quat arm_down = rz(kArmDown);
  // Raised 40° above the horizontal and a little forward.
  const glm::quat arm_up = quat_mul(rx(deg(15.0f)), rz(deg(40.0f)));
  const glm::quat arm_half = quat_mul(rx(deg(-10.0f)), rz(deg(-20.0f)));
  clip.add("RightUpperArm", TargetPath::kRotation,
           catmull_rom<glm::quat>(clip, "RightUpperArm", TargetPath::kRotation,
                                  {0.0f, 0.45f, 0.8f, 2.2f, 2.6f, 3.0f},
                                  {mirror(arm_down), mirror(arm_half), mirror(arm_up),
                                   mirror(arm_up), mirror(arm_half), mirror(arm_down)}));
  // The forearm folds up to about vertical while the arm rises.
  const glm::quat elbow_rest = ry(deg(-15.0f));
  const glm::quat elbow_up = rz(deg(55.0f));
  clip.add(
      "RightLowerArm", TargetPath::kRotation,
      catmull_rom<glm::quat>(
          clip, "RightLowerArm", TargetPath::kRotation, {0.0f, 0.5f, 0.85f, 2.15f, 2.55f, 3.0f},
          {mirror(elbow_rest), mirror(glm::slerp(elbow_rest, elbow_up, 0.5f)), mirror(elbow_up),
           mirror(elbow_up), mirror(glm::slerp(elbow_rest, elbow_up, 0.5f)), mirror(elbow_rest)}));
  // Three waves of the hand, side to side in the body's plane (about the forward axis), at an
  // uneven rhythm, as a person waves.
  const glm::quat hand_in = rz(deg(25.0f));
  const glm::quat hand_out = rz(deg(-25.0f));
  const glm::quat hand_rest = rz(deg(-8.0f));
  const glm::quat hand_level = glm::quat(1.0f, 0.0f, 0.0f, 0.0f);
  clip.add("RightHand", TargetPath::kRotation,
           bezier<glm::quat>(
               clip, "RightHand", TargetPath::kRotation,
               {0.0f, 0.9f, 1.15f, 1.45f, 1.7f, 2.0f, 2.25f, 3.0f},
               {mirror(hand_rest), mirror(hand_level), mirror(hand_in), mirror(hand_out),
                mirror(hand_in), mirror(hand_out), mirror(hand_level), mirror(hand_rest)}));
  // The other arm stays down, the weight shifts onto the left leg, the head turns to the hand.
  clip.add("LeftUpperArm", TargetPath::kRotation,
           catmull_rom<glm::quat>(clip, "LeftUpperArm", TargetPath::kRotation, {0.0f, 1.5f, 3.0f},
                                  {arm_down, quat_mul(rx(deg(-4.0f)), rz(kArmDown)), arm_down}));
  clip.add("LeftLowerArm", TargetPath::kRotation,
           catmull_rom<glm::quat>(clip, "LeftLowerArm", TargetPath::kRotation, {0.0f, 3.0f},
                                  {elbow_rest, elbow_rest}));
  clip.add("Hips", TargetPath::kTranslation,
           bezier<glm::vec3>(clip, "Hips", TargetPath::kTranslation, {0.0f, 0.7f, 2.4f, 3.0f},
                             {{0.0f, 0.95f, 0.0f},
                              {0.025f, 0.945f, 0.0f},
                              {0.02f, 0.945f, 0.0f},
                              {0.0f, 0.95f, 0.0f}}));
  clip.add(
      "Head", TargetPath::kRotation,
      catmull_rom<glm::quat>(
          clip, "Head", TargetPath::kRotation, {0.0f, 0.7f, 2.3f, 3.0f},
          {yaw_pitch_roll(0.0f, 0.0f, 0.0f), yaw_pitch_roll(deg(-20.0f), deg(-5.0f), deg(4.0f)),
           yaw_pitch_roll(deg(-15.0f), deg(-4.0f), deg(3.0f)), yaw_pitch_roll(0.0f, 0.0f, 0.0f)}));
  return std::move(clip).build();
}

// ---------------------------------------------------------------------------------------------
// "idle": a 4.0 s breath, inhaling for 1.6 s and exhaling for 2.4 s. Every cubic track starts and
// ends at rest with zero end tangents, so it loops without a jump in value or speed.

Clip make_idle(const Skeleton& skeleton) {
  ClipBuilder clip("idle", skeleton);
  const std::vector<float> breath = {0.0f, 1.6f, 4.0f};
  // Inhaling straightens the back (a small backward pitch) and widens the ribcage.
  clip.add("Spine", TargetPath::kRotation,
           catmull_rom<glm::quat>(clip, "Spine", TargetPath::kRotation, {0.0f, 1.6f, 2.5f, 4.0f},
                                  {rx(0.0f), rx(deg(-2.0f)), rx(deg(-1.6f)), rx(0.0f)}));
  clip.add("Chest", TargetPath::kRotation,
           catmull_rom<glm::quat>(clip, "Chest", TargetPath::kRotation, breath,
                                  {rx(0.0f), rx(deg(-3.0f)), rx(0.0f)}));
  clip.add("UpperChest", TargetPath::kScale,
           catmull_rom<glm::vec3>(clip, "UpperChest", TargetPath::kScale, breath,
                                  {glm::vec3(1.0f), {1.015f, 1.005f, 1.02f}, glm::vec3(1.0f)}));
  // Arms hang and drift with the breath.
  const std::vector<float> sway = {0.0f, 2.0f, 4.0f};
  const glm::quat arm_down = rz(kArmDown);
  const glm::quat arm_drift = quat_mul(rx(deg(-3.0f)), rz(kArmDown + deg(1.5f)));
  clip.add("LeftUpperArm", TargetPath::kRotation,
           catmull_rom<glm::quat>(clip, "LeftUpperArm", TargetPath::kRotation, sway,
                                  {arm_down, arm_drift, arm_down}));
  clip.add("RightUpperArm", TargetPath::kRotation,
           catmull_rom<glm::quat>(clip, "RightUpperArm", TargetPath::kRotation, sway,
                                  {mirror(arm_down), mirror(arm_drift), mirror(arm_down)}));
  clip.add("Head", TargetPath::kRotation,
           catmull_rom<glm::quat>(clip, "Head", TargetPath::kRotation, {0.0f, 1.3f, 2.7f, 4.0f},
                                  {ry(0.0f), ry(deg(4.0f)), ry(deg(-3.0f)), ry(0.0f)}));
  // Eyes jump between fixation points (saccades) and blink once: both are instantaneous
  // changes, which is what STEP keys are for.
  const std::vector<float> saccade_times = {0.0f, 1.2f, 2.5f, 3.4f, 4.0f};
  const std::vector<glm::quat> saccades = {
      ry(0.0f), ry(deg(8.0f)), quat_mul(ry(deg(-5.0f)), rx(deg(3.0f))), ry(0.0f), ry(0.0f)};
  const std::vector<float> blink_times = {0.0f, 2.9f, 3.05f, 4.0f};
  const std::vector<glm::vec3> blink = {
      glm::vec3(1.0f), {1.0f, 0.1f, 1.0f}, glm::vec3(1.0f), glm::vec3(1.0f)};
  for (const char* eye : {"LeftEye", "RightEye"}) {
    clip.add(
        eye, TargetPath::kRotation,
        keyed(clip, eye, TargetPath::kRotation, Interpolation::kStep, saccade_times, saccades));
    clip.add(eye, TargetPath::kScale,
             keyed(clip, eye, TargetPath::kScale, Interpolation::kStep, blink_times, blink));
  }
  return std::move(clip).build();
}

}  // namespace

Asset make_demo_asset() {
  Asset asset;
  asset.name = kDemoAssetName;
  asset.skeleton = make_skeleton();
  asset.clips.push_back(make_walk(asset.skeleton));
  asset.clips.push_back(make_wave(asset.skeleton));
  asset.clips.push_back(make_idle(asset.skeleton));
  return asset;
}

}  // namespace inbetween::demo
