// The demo rig and its clips, checked against what a humanoid and its motions must satisfy:
// hierarchy, proportions and symmetry from the rest pose in model space, the interpolation modes
// each clip promises, seamless loops, and a gait whose feet alternate.
#include "inbetween/demo_rig.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "inbetween/pose.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween {
namespace {

const Asset& demo() {
  static const Asset asset = demo::make_demo_asset();
  return asset;
}

std::int32_t joint(const std::string& name) {
  const std::int32_t j = demo().skeleton.find_joint(name);
  EXPECT_GE(j, 0) << "no joint named " << name;
  return j;
}

const Clip* find_clip(const std::string& name) {
  for (const Clip& clip : demo().clips) {
    if (clip.name() == name) return &clip;
  }
  return nullptr;
}

std::vector<glm::vec3> model_positions(std::span<const Transform> local) {
  const Skeleton& skeleton = demo().skeleton;
  std::vector<glm::mat4> model(skeleton.joint_count());
  local_to_model(skeleton, local, model);
  std::vector<glm::vec3> positions;
  for (const glm::mat4& m : model) positions.emplace_back(m[3]);
  return positions;
}

std::vector<glm::vec3> rest_positions() { return model_positions(demo().skeleton.rest_pose()); }

std::vector<glm::vec3> sampled_positions(const Clip& clip, double time_s) {
  Pose pose;
  reference::sample_clip(clip, demo().skeleton, time_s, LoopMode::kLoop, pose);
  return model_positions(pose.local);
}

// ---------------------------------------------------------------------------------------------
// The rig.

TEST(DemoRig, IsNamedDemoRigAndDeterministic) {
  EXPECT_EQ(demo().name, "DemoRig");
  const Asset again = demo::make_demo_asset();
  ASSERT_EQ(again.clips.size(), demo().clips.size());
  for (std::size_t c = 0; c < again.clips.size(); ++c) {
    const auto& a = again.clips[c].channels();
    const auto& b = demo().clips[c].channels();
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      EXPECT_TRUE(std::ranges::equal(a[i].track.values(), b[i].track.values()));
      EXPECT_TRUE(std::ranges::equal(a[i].track.times(), b[i].track.times()));
    }
  }
}

TEST(DemoRig, HasAboutSixtyUniquelyNamedJointsUnderOneRoot) {
  const Skeleton& skeleton = demo().skeleton;
  EXPECT_GE(skeleton.joint_count(), 55u);
  EXPECT_LE(skeleton.joint_count(), 70u);
  const std::set<std::string> names(skeleton.joint_names().begin(), skeleton.joint_names().end());
  EXPECT_EQ(names.size(), skeleton.joint_count()) << "joint names are not unique";
  int roots = 0;
  for (std::size_t j = 0; j < skeleton.joint_count(); ++j) {
    const std::int32_t parent = skeleton.parents()[j];
    if (parent == kNoParent) {
      ++roots;
      EXPECT_EQ(skeleton.joint_names()[j], "Hips");
    } else {
      EXPECT_GE(parent, 0);
      EXPECT_LT(std::size_t(parent), skeleton.joint_count());
      EXPECT_NE(std::size_t(parent), j);
    }
  }
  EXPECT_EQ(roots, 1);
}

TEST(DemoRig, HasTheHumanoidChains) {
  const Skeleton& skeleton = demo().skeleton;
  auto parent_name = [&](const std::string& name) -> std::string {
    const std::int32_t p = skeleton.parents()[joint(name)];
    return p == kNoParent ? "" : skeleton.joint_names()[p];
  };
  EXPECT_EQ(parent_name("Spine"), "Hips");
  EXPECT_EQ(parent_name("Head"), "Neck");
  EXPECT_EQ(parent_name("Jaw"), "Head");
  for (const std::string side : {"Left", "Right"}) {
    EXPECT_EQ(parent_name(side + "Eye"), "Head");
    EXPECT_EQ(parent_name(side + "UpperArm"), side + "Shoulder");
    EXPECT_EQ(parent_name(side + "LowerArm"), side + "UpperArm");
    EXPECT_EQ(parent_name(side + "Hand"), side + "LowerArm");
    for (const std::string finger : {"Thumb", "Index", "Middle", "Ring", "Pinky"}) {
      const std::string base = side + "Hand" + finger;
      EXPECT_EQ(parent_name(base + "1"), side + "Hand");
      EXPECT_EQ(parent_name(base + "2"), base + "1");
      EXPECT_EQ(parent_name(base + "3"), base + "2");
    }
    EXPECT_EQ(parent_name(side + "UpperLeg"), "Hips");
    EXPECT_EQ(parent_name(side + "LowerLeg"), side + "UpperLeg");
    EXPECT_EQ(parent_name(side + "Foot"), side + "LowerLeg");
    EXPECT_EQ(parent_name(side + "Toes"), side + "Foot");
  }
  // The shoulders hang off the spine chain, which leads to the hips.
  std::string up = parent_name("LeftShoulder");
  std::set<std::string> chain;
  while (!up.empty()) {
    chain.insert(up);
    up = parent_name(up);
  }
  EXPECT_TRUE(chain.count("Spine") && chain.count("Hips"));
}

TEST(DemoRig, RestPoseHasHumanProportionsYUpFacingPlusZ) {
  const std::vector<glm::vec3> p = rest_positions();
  float low = p[0].y, high = p[0].y;
  for (const glm::vec3& v : p) {
    low = std::min(low, v.y);
    high = std::max(high, v.y);
  }
  EXPECT_GE(high - low, 1.5f);
  EXPECT_LE(high - low, 2.0f);
  EXPECT_GE(low, -0.01f) << "the rig stands on the ground, not below it";
  EXPECT_LT(low, 0.1f);

  auto at = [&](const char* name) { return p[joint(name)]; };
  auto length = [&](const char* a, const char* b) { return glm::distance(at(a), at(b)); };
  // Y up: the head above the neck above the hips above the knees above the feet.
  EXPECT_GT(at("Head").y, at("Neck").y);
  EXPECT_GT(at("Neck").y, at("Hips").y);
  EXPECT_GT(at("Hips").y, at("LeftLowerLeg").y);
  EXPECT_GT(at("LeftLowerLeg").y, at("LeftFoot").y);
  // Hips at about half the height, as in people.
  EXPECT_NEAR((at("Hips").y - low) / (high - low), 0.55f, 0.06f);
  // Facing +Z: toes in front of the ankles, eyes in front of the head joint. Left is +X.
  EXPECT_GT(at("LeftToes").z, at("LeftFoot").z + 0.05f);
  EXPECT_GT(at("LeftEye").z, at("Head").z);
  EXPECT_GT(at("LeftHand").x, 0.5f);
  EXPECT_LT(at("RightHand").x, -0.5f);
  // Bone lengths: thigh and shin each longer than the forearm, the leg longer than the arm,
  // finger segments shorter than a hand.
  const float thigh = length("LeftUpperLeg", "LeftLowerLeg");
  const float shin = length("LeftLowerLeg", "LeftFoot");
  const float upper_arm = length("LeftUpperArm", "LeftLowerArm");
  const float forearm = length("LeftLowerArm", "LeftHand");
  EXPECT_GT(thigh, forearm);
  EXPECT_GT(shin, forearm);
  EXPECT_GT(thigh + shin, upper_arm + forearm);
  EXPECT_GT(thigh + shin, 0.7f);
  EXPECT_LT(thigh + shin, 1.0f);
  EXPECT_GT(forearm, 0.2f);
  EXPECT_LT(forearm, 0.32f);
  for (const char* finger : {"Thumb", "Index", "Middle", "Ring", "Pinky"}) {
    const std::string base = std::string("LeftHand") + finger;
    const float segment = glm::distance(at((base + "1").c_str()), at((base + "2").c_str()));
    EXPECT_GT(segment, 0.01f) << finger;
    EXPECT_LT(segment, 0.06f) << finger;
  }
  // The arm span is about the height (the Vitruvian proportion), here within 15 %.
  const float span = length("LeftHandMiddle3", "RightHandMiddle3");
  EXPECT_NEAR(span / (high - low), 1.0f, 0.15f);
}

TEST(DemoRig, LeftAndRightAreMirrorImages) {
  const Skeleton& skeleton = demo().skeleton;
  const std::vector<glm::vec3> p = rest_positions();
  int pairs = 0;
  for (std::size_t j = 0; j < skeleton.joint_count(); ++j) {
    const std::string& name = skeleton.joint_names()[j];
    if (name.rfind("Left", 0) != 0) continue;
    const std::string right = "Right" + name.substr(4);
    const std::int32_t r = skeleton.find_joint(right);
    ASSERT_GE(r, 0) << name << " has no " << right;
    ++pairs;
    EXPECT_NEAR(p[j].x, -p[r].x, 1e-6f) << name;
    EXPECT_NEAR(p[j].y, p[r].y, 1e-6f) << name;
    EXPECT_NEAR(p[j].z, p[r].z, 1e-6f) << name;
    EXPECT_GT(p[j].x, 0.0f) << name << " is not on the character's left (+X)";
    const Transform& a = skeleton.rest_pose()[j];
    const Transform& b = skeleton.rest_pose()[r];
    EXPECT_EQ(a.translation.x, -b.translation.x) << name;
    EXPECT_EQ(a.translation.y, b.translation.y) << name;
    EXPECT_EQ(a.translation.z, b.translation.z) << name;
  }
  EXPECT_GE(pairs, 24);  // eyes, shoulders, arms, hands, fifteen finger joints, legs, feet, toes
  // Joints without a side lie on the mid-plane.
  for (std::size_t j = 0; j < skeleton.joint_count(); ++j) {
    const std::string& name = skeleton.joint_names()[j];
    if (name.rfind("Left", 0) == 0 || name.rfind("Right", 0) == 0) continue;
    EXPECT_NEAR(p[j].x, 0.0f, 1e-6f) << name;
  }
}

TEST(DemoRig, RestRotationsAreUnit) {
  for (const Transform& t : demo().skeleton.rest_pose()) {
    EXPECT_NEAR(quat_norm(t.rotation), 1.0f, 1e-6f);
  }
}

// ---------------------------------------------------------------------------------------------
// The clips.

TEST(DemoClips, WalkWaveAndIdleExist) {
  ASSERT_EQ(demo().clips.size(), 3u);
  for (const char* name : {"walk", "wave", "idle"}) {
    const Clip* clip = find_clip(name);
    ASSERT_NE(clip, nullptr) << name;
    EXPECT_FALSE(clip->channels().empty()) << name;
    EXPECT_EQ(clip->start_time(), 0.0f) << name;
  }
}

TEST(DemoClips, WalkIsALinearCycleBakedAtThirtyHertz) {
  const Clip& walk = *find_clip("walk");
  EXPECT_GE(walk.duration(), 1.0f);
  EXPECT_LE(walk.duration(), 1.2f);
  bool has_rotation = false, has_translation = false;
  const auto first_times = walk.channels()[0].track.times();
  for (const Channel& channel : walk.channels()) {
    const Track& track = channel.track;
    EXPECT_EQ(track.interpolation(), Interpolation::kLinear);
    has_rotation |= channel.target.path == TargetPath::kRotation;
    has_translation |= channel.target.path == TargetPath::kTranslation;
    // Every track shares one time line of uniformly spaced keys, 1/30 s apart.
    EXPECT_TRUE(std::ranges::equal(track.times(), first_times));
    const auto times = track.times();
    ASSERT_GE(times.size(), 2u);
    EXPECT_EQ(times.front(), 0.0f);
    EXPECT_NEAR(times.back(), walk.duration(), 1e-6f);
    for (std::size_t k = 0; k + 1 < times.size(); ++k) {
      EXPECT_NEAR(times[k + 1] - times[k], 1.0f / 30.0f, 1e-6f) << "key " << k;
      // A uniform grid: key k sits at k/30 s, so a sampler may compute the key index.
      EXPECT_NEAR(times[k], float(k) / 30.0f, 1e-6f);
    }
  }
  EXPECT_TRUE(has_rotation && has_translation);
  // The legs, arms and hips all move.
  std::set<std::string> animated;
  for (const Channel& channel : walk.channels()) {
    animated.insert(demo().skeleton.joint_names()[channel.target.joint]);
  }
  for (const char* name : {"Hips", "LeftUpperLeg", "RightUpperLeg", "LeftLowerLeg", "RightLowerLeg",
                           "LeftUpperArm", "RightUpperArm", "Spine"}) {
    EXPECT_TRUE(animated.count(name)) << name;
  }
}

// Catmull-Rom's defining property: the tangent at an interior key is the slope of the chord
// between its neighbours, on both sides of the key.
bool is_catmull_rom(const Track& track) {
  const auto t = track.times();
  const int c = track.components();
  if (t.size() < 3) return false;
  for (std::size_t k = 1; k + 1 < t.size(); ++k) {
    for (int i = 0; i < c; ++i) {
      const double chord =
          (double(track.values()[(k + 1) * c + i]) - track.values()[(k - 1) * c + i]) /
          (double(t[k + 1]) - t[k - 1]);
      if (std::abs(track.out_tangents()[k * c + i] - chord) > 1e-5) return false;
      if (std::abs(track.in_tangents()[k * c + i] - chord) > 1e-5) return false;
    }
  }
  return true;
}

bool uniformly_spaced(std::span<const float> t) {
  for (std::size_t k = 1; k + 1 < t.size(); ++k) {
    if (std::abs((t[k + 1] - t[k]) - (t[1] - t[0])) > 1e-4f) return false;
  }
  return true;
}

TEST(DemoClips, WaveIsCubicFromCatmullRomAndBezierKeysAtUnevenTimes) {
  const Clip& wave = *find_clip("wave");
  int catmull_rom = 0, other_cubic = 0, uneven = 0;
  for (const Channel& channel : wave.channels()) {
    const Track& track = channel.track;
    ASSERT_EQ(track.interpolation(), Interpolation::kCubic);
    if (track.key_count() >= 3) (is_catmull_rom(track) ? catmull_rom : other_cubic)++;
    uneven += !uniformly_spaced(track.times());
  }
  EXPECT_GE(catmull_rom, 1);
  EXPECT_GE(other_cubic, 1) << "no Bézier-authored track (all are Catmull-Rom)";
  EXPECT_GE(uneven, 2);
  // The right arm is the one that waves: its hand rises above the head.
  double highest_hand = -1.0;
  const std::vector<glm::vec3> rest = rest_positions();
  for (int i = 0; i <= 60; ++i) {
    const auto p = sampled_positions(wave, double(wave.duration()) * i / 60.0);
    highest_hand = std::max<double>(highest_hand, p[joint("RightHand")].y - p[joint("Head")].y);
    // The left hand stays below the shoulder.
    EXPECT_LT(p[joint("LeftHand")].y, p[joint("LeftShoulder")].y);
  }
  EXPECT_GT(highest_hand, 0.0);
}

TEST(DemoClips, IdleBreathesWithCubicTracksAndBlinksWithStepTracks) {
  const Clip& idle = *find_clip("idle");
  bool cubic_rotation = false, cubic_scale = false, step = false;
  for (const Channel& channel : idle.channels()) {
    const Interpolation mode = channel.track.interpolation();
    cubic_rotation |= mode == Interpolation::kCubic && channel.target.path == TargetPath::kRotation;
    cubic_scale |= mode == Interpolation::kCubic && channel.target.path == TargetPath::kScale;
    step |= mode == Interpolation::kStep;
    EXPECT_TRUE(mode == Interpolation::kCubic || mode == Interpolation::kStep);
  }
  EXPECT_TRUE(cubic_rotation);
  EXPECT_TRUE(cubic_scale);
  EXPECT_TRUE(step);
  // The chest scale is slight (a breath, not a balloon) but not nothing.
  Pose pose;
  float largest = 0.0f;
  for (int i = 0; i <= 80; ++i) {
    reference::sample_clip(idle, demo().skeleton, double(idle.duration()) * i / 80.0,
                           LoopMode::kClamp, pose);
    for (const Transform& t : pose.local) {
      for (int c = 0; c < 3; ++c) {
        if (t.scale[c] > 0.5f) largest = std::max(largest, std::abs(t.scale[c] - 1.0f));
      }
    }
  }
  EXPECT_GT(largest, 0.005f);
  EXPECT_LT(largest, 0.05f);
}

TEST(DemoClips, LoopsAreSeamless) {
  Pose first, last, before_seam, after_seam;
  for (const Clip& clip : demo().clips) {
    SCOPED_TRACE(clip.name());
    // The pose at the end equals the pose at the start, channel by channel.
    for (const Channel& channel : clip.channels()) {
      const Track& track = channel.track;
      EXPECT_TRUE(std::ranges::equal(track.value(0), track.value(track.key_count() - 1)))
          << "channel on joint " << channel.target.joint;
    }
    reference::sample_clip(clip, demo().skeleton, clip.start_time(), LoopMode::kClamp, first);
    reference::sample_clip(clip, demo().skeleton, clip.end_time(), LoopMode::kClamp, last);
    // And playback around the seam moves smoothly: a millisecond either side differs by little.
    const double e = 1e-3;
    reference::sample_clip(clip, demo().skeleton, clip.end_time() - e, LoopMode::kLoop,
                           before_seam);
    reference::sample_clip(clip, demo().skeleton, clip.end_time() + e, LoopMode::kLoop, after_seam);
    for (std::size_t j = 0; j < first.local.size(); ++j) {
      EXPECT_LT(glm::distance(first.local[j].translation, last.local[j].translation), 1e-6f);
      EXPECT_TRUE(same_rotation(first.local[j].rotation, last.local[j].rotation, 1e-6f));
      EXPECT_LT(glm::distance(first.local[j].scale, last.local[j].scale), 1e-6f);
      EXPECT_LT(glm::distance(before_seam.local[j].translation, after_seam.local[j].translation),
                1e-3f);
      EXPECT_TRUE(same_rotation(before_seam.local[j].rotation, after_seam.local[j].rotation, 1e-2f))
          << demo().skeleton.joint_names()[j];
      EXPECT_LT(glm::distance(before_seam.local[j].scale, after_seam.local[j].scale), 1e-3f);
    }
  }
}

TEST(DemoClips, SampledRotationsAreUnitAndKeysAreUnit) {
  Pose pose;
  for (const Clip& clip : demo().clips) {
    for (const Channel& channel : clip.channels()) {
      if (channel.target.path != TargetPath::kRotation) continue;
      const auto v = channel.track.values();
      for (std::size_t k = 0; k < channel.track.key_count(); ++k) {
        const double n =
            std::sqrt(double(v[4 * k]) * v[4 * k] + double(v[4 * k + 1]) * v[4 * k + 1] +
                      double(v[4 * k + 2]) * v[4 * k + 2] + double(v[4 * k + 3]) * v[4 * k + 3]);
        EXPECT_NEAR(n, 1.0, 1e-6) << clip.name() << " key " << k;
      }
    }
    for (int i = 0; i <= 150; ++i) {
      reference::sample_clip(clip, demo().skeleton, double(clip.duration()) * i / 150.0,
                             LoopMode::kClamp, pose);
      for (const Transform& t : pose.local) EXPECT_NEAR(quat_norm(t.rotation), 1.0f, 1e-5f);
    }
  }
}

TEST(DemoClips, WalkFeetAlternateAndArmsSwingAgainstThem) {
  const Clip& walk = *find_clip("walk");
  const double cycle = walk.duration();
  const std::int32_t left_foot = joint("LeftFoot"), right_foot = joint("RightFoot");
  const std::int32_t left_hand = joint("LeftHand"), right_hand = joint("RightHand");
  constexpr int kSamples = 120;
  std::vector<double> feet(kSamples), hands(kSamples);
  for (int i = 0; i < kSamples; ++i) {
    const auto p = sampled_positions(walk, cycle * i / kSamples);
    feet[i] = p[left_foot].z - p[right_foot].z;  // > 0: left foot ahead (+Z is forward)
    hands[i] = p[left_hand].z - p[right_hand].z;
  }
  // The left foot is ahead for one half of the cycle and behind for the other: the sign of the
  // lead changes exactly twice around the loop, and about half the samples have each sign.
  int changes = 0, ahead = 0;
  for (int i = 0; i < kSamples; ++i) {
    changes += (feet[i] > 0.0) != (feet[(i + 1) % kSamples] > 0.0);
    ahead += feet[i] > 0.0;
  }
  EXPECT_EQ(changes, 2);
  EXPECT_NEAR(ahead, kSamples / 2, kSamples / 10);
  EXPECT_GT(*std::max_element(feet.begin(), feet.end()), 0.25);
  EXPECT_LT(*std::min_element(feet.begin(), feet.end()), -0.25);
  // Half a cycle later the legs have swapped: the lead is reversed.
  for (int i = 0; i < kSamples; ++i) {
    EXPECT_NEAR(feet[i], -feet[(i + kSamples / 2) % kSamples], 0.01) << "sample " << i;
  }
  // Contra-lateral arms: each hand is forward while the opposite foot is.
  double correlation = 0.0;
  for (int i = 0; i < kSamples; ++i) correlation += feet[i] * hands[i];
  EXPECT_LT(correlation, 0.0);
  EXPECT_GT(*std::max_element(hands.begin(), hands.end()), 0.1);
}

TEST(DemoClips, WalkHipsBobTwicePerCycle) {
  const Clip& walk = *find_clip("walk");
  const std::int32_t hips = joint("Hips");
  constexpr int kSamples = 60;
  std::vector<float> height(kSamples);
  for (int i = 0; i < kSamples; ++i) {
    height[i] = sampled_positions(walk, double(walk.duration()) * i / kSamples)[hips].y;
  }
  int minima = 0;
  for (int i = 0; i < kSamples; ++i) {
    const float here = height[i];
    minima += here < height[(i + kSamples - 1) % kSamples] && here <= height[(i + 1) % kSamples];
  }
  EXPECT_EQ(minima, 2);  // one per step
  const auto [low, high] = std::minmax_element(height.begin(), height.end());
  EXPECT_GT(*high - *low, 0.01f);
  EXPECT_LT(*high - *low, 0.08f);
}

}  // namespace
}  // namespace inbetween
