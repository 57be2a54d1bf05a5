// The BVH importer on small files written here: the syntax it accepts, what the Asset holds (with
// hand-computed quaternions), the unit scale, and an error naming the line for every kind of
// broken file, including every truncation of a valid one.
#include "inbetween/bvh/bvh_import.h"

#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "inbetween/reference_evaluator.h"
#include "support/temp_dir.h"

namespace inbetween {
namespace {

constexpr float kTolerance = 1e-6f;
// cos 45° = sin 45°: the half angle of a 90° rotation.
constexpr float kHalf90 = 0.70710678f;

// Two roots' worth of syntax in one small file: a root with positions, a child in ZXY order, an
// End Site, tabs, CRLF on some lines, a joint name with a space, '{' on the JOINT line, lower-case
// keywords, ".5" and "+1" numbers, and a blank line inside MOTION.
constexpr std::string_view kSmall =
    "HIERARCHY\r\n"
    "ROOT Hips\r\n"
    "{\r\n"
    "\tOFFSET 1 2 3\r\n"
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
    "\tJOINT Left Arm {\n"
    "\t\toffset\t0.5 0 -1\n"
    "\t\tchannels 3 Zrotation Xrotation Yrotation\n"
    "\t\tEnd Site\n"
    "\t\t{\n"
    "\t\t\tOFFSET 0 1 0\n"
    "\t\t}\n"
    "\t}\n"
    "}\n"
    "MOTION\n"
    "Frames: 3\r\n"
    "Frame Time: .5\r\n"
    "10 20 30 0 0 90 0 0 0\r\n"
    "\n"
    "+1 .5 -1e1\t90 0 0 90 90 0\n"
    "0 0 0 0 0 0 0 0 0";

Result<Asset> load(std::string_view text, const bvh::ImportOptions& options = {}) {
  return bvh::load_memory(text, "test", options);
}

Asset load_ok(std::string_view text, const bvh::ImportOptions& options = {}) {
  Result<Asset> asset = load(text, options);
  EXPECT_TRUE(asset.ok()) << asset.error().message;
  return asset.ok() ? std::move(*asset) : Asset{};
}

const Channel* find_channel(const Clip& clip, int joint, TargetPath path) {
  for (const Channel& channel : clip.channels()) {
    if (channel.target.joint == joint && channel.target.path == path) return &channel;
  }
  return nullptr;
}

void expect_key(const Channel* channel, std::size_t key, std::initializer_list<float> expected) {
  ASSERT_NE(channel, nullptr);
  ASSERT_LT(key, channel->track.key_count());
  const std::span<const float> value = channel->track.value(key);
  ASSERT_EQ(value.size(), expected.size());
  std::size_t i = 0;
  for (const float e : expected) {
    EXPECT_NEAR(value[i], e, kTolerance) << "key " << key << " component " << i;
    ++i;
  }
}

// An error whose message contains every piece ("test line 7:", what is wrong).
void expect_error(const Result<Asset>& result, std::initializer_list<std::string_view> pieces) {
  ASSERT_FALSE(result.ok()) << "expected an error containing '" << *pieces.begin() << "'";
  for (const std::string_view piece : pieces) {
    EXPECT_NE(result.error().message.find(piece), std::string::npos)
        << "'" << result.error().message << "' lacks '" << piece << "'";
  }
}

TEST(BvhImport, ReadsTheSkeletonFromTheHierarchy) {
  const Asset asset = load_ok(kSmall);
  EXPECT_EQ(asset.name, "test");
  ASSERT_EQ(asset.skeleton.joint_count(), 2u);  // the End Site is not a joint
  EXPECT_EQ(asset.skeleton.joint_names()[0], "Hips");
  EXPECT_EQ(asset.skeleton.joint_names()[1], "Left Arm");
  EXPECT_EQ(asset.skeleton.parents()[0], kNoParent);
  EXPECT_EQ(asset.skeleton.parents()[1], 0);
  EXPECT_EQ(asset.skeleton.rest_pose()[0].translation, glm::vec3(1, 2, 3));
  EXPECT_EQ(asset.skeleton.rest_pose()[1].translation, glm::vec3(0.5f, 0, -1));
  EXPECT_EQ(asset.skeleton.rest_pose()[1].rotation, glm::quat(1, 0, 0, 0));
  EXPECT_TRUE(asset.warnings.empty());
}

TEST(BvhImport, MakesOneLinearKeyPerFrame) {
  const Asset asset = load_ok(kSmall);
  ASSERT_EQ(asset.clips.size(), 1u);
  const Clip& clip = asset.clips[0];
  EXPECT_EQ(clip.name(), "test");
  EXPECT_FLOAT_EQ(clip.duration(), 1.0f);  // (3 − 1) × 0.5 s
  // Hips translation and rotation, Left Arm rotation only (it has no position channel).
  ASSERT_EQ(clip.channels().size(), 3u);
  EXPECT_EQ(find_channel(clip, 1, TargetPath::kTranslation), nullptr);
  for (const Channel& channel : clip.channels()) {
    EXPECT_EQ(channel.track.interpolation(), Interpolation::kLinear);
    ASSERT_EQ(channel.track.key_count(), 3u);
    EXPECT_EQ(channel.track.times()[0], 0.0f);
    EXPECT_EQ(channel.track.times()[1], 0.5f);
    EXPECT_EQ(channel.track.times()[2], 1.0f);
  }
}

TEST(BvhImport, PositionChannelsReplaceTheOffset) {
  const Asset asset = load_ok(kSmall);
  const Channel* hips = find_channel(asset.clips[0], 0, TargetPath::kTranslation);
  expect_key(hips, 0, {10, 20, 30});
  expect_key(hips, 1, {1, 0.5f, -10});  // "+1 .5 -1e1"
  expect_key(hips, 2, {0, 0, 0});
}

TEST(BvhImport, RotationChannelsComposeInTheOrderListed) {
  const Asset asset = load_ok(kSmall);
  const Channel* hips = find_channel(asset.clips[0], 0, TargetPath::kRotation);
  const Channel* arm = find_channel(asset.clips[0], 1, TargetPath::kRotation);
  // Frame 1, Hips "Zrotation Yrotation Xrotation" = 0 0 90: a quarter turn about X,
  // q = (sin 45°, 0, 0, cos 45°) in x, y, z, w.
  expect_key(hips, 0, {kHalf90, 0, 0, kHalf90});
  expect_key(arm, 0, {0, 0, 0, 1});
  // Frame 2, Hips Z = 90, Y = 0, X = 0: (0, 0, sin 45°, cos 45°).
  expect_key(hips, 1, {0, 0, kHalf90, kHalf90});
  // Frame 2, Left Arm "Zrotation Xrotation Yrotation" = 90 90 0: q = qz · qx with
  // qz = (0, 0, s, c), qx = (s, 0, 0, c), s = c = √½. Hamilton product: w = c·c − 0 = ½,
  // v = c·(s, 0, 0) + c·(0, 0, s) + (0, 0, s) × (s, 0, 0) = (½, 0, ½) + (0, ½, 0), so
  // (½, ½, ½, ½). In the other order (qx · qz) the cross product flips: (½, −½, ½, ½).
  expect_key(arm, 1, {0.5f, 0.5f, 0.5f, 0.5f});
}

TEST(BvhImport, TheSameAnglesInAnotherChannelOrderGiveAnotherRotation) {
  std::string swapped(kSmall);
  const std::string zxy = "channels 3 Zrotation Xrotation Yrotation";
  swapped.replace(swapped.find(zxy), zxy.size(), "channels 3 Xrotation Zrotation Yrotation");
  // The values on each line keep their place, so frame 2 now reads X = 90, Z = 90: qx · qz.
  const Asset asset = load_ok(swapped);
  expect_key(find_channel(asset.clips[0], 1, TargetPath::kRotation), 1, {0.5f, -0.5f, 0.5f, 0.5f});
}

TEST(BvhImport, ScaleMultipliesOffsetsAndPositionsButNotAngles) {
  bvh::ImportOptions options;
  options.scale = 0.01f;
  const Asset asset = load_ok(kSmall, options);
  EXPECT_NEAR(asset.skeleton.rest_pose()[0].translation.z, 0.03f, kTolerance);
  EXPECT_NEAR(asset.skeleton.rest_pose()[1].translation.x, 0.005f, kTolerance);
  expect_key(find_channel(asset.clips[0], 0, TargetPath::kTranslation), 0, {0.1f, 0.2f, 0.3f});
  expect_key(find_channel(asset.clips[0], 0, TargetPath::kRotation), 0, {kHalf90, 0, 0, kHalf90});
  for (const float bad : {0.0f, -1.0f, std::nanf(""), INFINITY}) {
    options.scale = bad;
    expect_error(load(kSmall, options), {"test:", "scale"});
  }
}

TEST(BvhImport, APartialPositionKeepsTheOffsetOnTheOtherAxes) {
  const Asset asset = load_ok(
      "HIERARCHY\nROOT R\n{\nOFFSET 1 2 3\nCHANNELS 2 Yposition Xrotation\n"
      "End Site\n{\nOFFSET 0 0 1\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n7 0\n");
  expect_key(find_channel(asset.clips[0], 0, TargetPath::kTranslation), 0, {1, 7, 3});
}

TEST(BvhImport, SeveralRootsAreSeveralRoots) {
  const Asset asset = load_ok(
      "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\n"
      "ROOT B\n{\nOFFSET 1 0 0\nCHANNELS 1 Yrotation\n}\nMOTION\nFrames: 1\nFrame Time: 1\n"
      "90 90\n");
  ASSERT_EQ(asset.skeleton.joint_count(), 2u);
  EXPECT_EQ(asset.skeleton.parents()[1], kNoParent);
  expect_key(find_channel(asset.clips[0], 1, TargetPath::kRotation), 0, {0, kHalf90, 0, kHalf90});
}

TEST(BvhImport, SamplesBetweenFramesWithSlerp) {
  const Asset asset = load_ok(kSmall);
  const Channel* hips = find_channel(asset.clips[0], 0, TargetPath::kRotation);
  // Halfway between a quarter turn about X (frame 1) and one about Z (frame 2): SLERP of two
  // rotations 120° apart (q1·q2 = ½ = cos 60°) at ½ is (q1 + q2) / (2 cos 30°).
  std::vector<double> value(4);
  reference::sample_track(hips->track, 0.25, value);
  const double k = 0.70710678 / (2 * std::cos(M_PI / 6));
  EXPECT_NEAR(value[0], k, 1e-6);
  EXPECT_NEAR(value[1], 0.0, 1e-6);
  EXPECT_NEAR(value[2], k, 1e-6);
  EXPECT_NEAR(value[3], 2 * k, 1e-6);
}

TEST(BvhImport, LinesAfterTheDeclaredFramesAreIgnoredWithAWarning) {
  const Asset asset = load_ok(std::string(kSmall) + "\n1 2 3 4 5 6 7 8 9\n\n1 2\n");
  EXPECT_EQ(asset.clips[0].channels()[0].track.key_count(), 3u);
  ASSERT_EQ(asset.warnings.size(), 1u);
  EXPECT_NE(asset.warnings[0].find("line 22: 2 lines after the 3 declared frames"),
            std::string::npos)
      << asset.warnings[0];
}

TEST(BvhImport, ZeroFramesGiveASkeletonWithoutAClip) {
  const Asset asset = load_ok(
      "HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\nMOTION\nFrames: 0\n"
      "Frame Time: 0.1\n");
  EXPECT_EQ(asset.skeleton.joint_count(), 1u);
  EXPECT_TRUE(asset.clips.empty());
  EXPECT_EQ(asset.warnings.size(), 1u);
}

// Replaces the first occurrence of from in kSmall.
std::string small_with(std::string_view from, std::string_view to) {
  std::string text(kSmall);
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(BvhImport, BrokenMotionIsAnErrorNamingTheLine) {
  // Lines of kSmall: 16 Frames, 17 Frame Time, 18 frame 1, 19 blank, 20 frame 2, 21 frame 3.
  expect_error(load(small_with("10 20 30 0 0 90 0 0 0", "10 20 30 0 0 90 0 0")),
               {"test line 18:", "frame 1 has 8 values, the hierarchy has 9 channels"});
  expect_error(load(small_with("10 20 30 0 0 90 0 0 0", "10 20 30 0 0 90 0 0 0 4 5")),
               {"test line 18:", "frame 1 has 11 values"});
  expect_error(load(small_with("+1 .5", "+1 x5")),
               {"test line 20:", "frame 2 value 2 ('x5', Hips Yposition) is not a number"});
  expect_error(load(small_with("+1 .5", "+1 1e999")), {"test line 20:", "not a finite number"});
  expect_error(load(small_with("+1 .5", "+1 nan")), {"test line 20:", "not a finite number"});
  expect_error(load(small_with("+1 .5", "+1 --5")), {"test line 20:", "not a number"});
  expect_error(load(small_with("Frame Time: .5\r\n", "")),
               {"test line 17:", "expected 'Frame Time:'"});
  expect_error(load(small_with("Frame Time: .5", "Frame Time:")),
               {"test line 17:", "Frame Time: has no value"});
  expect_error(load(small_with("Frame Time: .5", "Frame Time: 0")),
               {"test line 17:", "not a positive number of seconds"});
  expect_error(load(small_with("Frame Time: .5", "Frame Time: -1")),
               {"test line 17:", "not a positive number"});
  expect_error(load(small_with("Frames: 3", "Frames: three")),
               {"test line 16:", "Frames 'three' is not a whole number"});
  expect_error(load(small_with("Frames: 3", "Frames: 3 4")), {"test line 16:", "unexpected '4'"});
  expect_error(load(small_with("Frames: 3", "Frames: 4")),
               {"test line 21:", "the file ends after 3 of the 4 frames", "(line 16)"});
  expect_error(load(small_with("Frames: 3", "Frames:")), {"test line 16:", "has no value"});
  expect_error(load(small_with("Frames: 3\r\nFrame Time: .5\r\n", "")), {"expected 'Frames:'"});
}

TEST(BvhImport, BrokenHierarchyIsAnErrorNamingTheLine) {
  expect_error(load(small_with("HIERARCHY", "HIERARCH")), {"test line 1:", "expected HIERARCHY"});
  expect_error(load(small_with("\tOFFSET 1 2 3", "\tOFFSET 1 2")),
               {"test line 4:", "OFFSET has 2 values"});
  expect_error(load(small_with("\tOFFSET 1 2 3", "\tOFFSET 1 2 3 4")),
               {"test line 4:", "more than 3"});
  expect_error(load(small_with("\tOFFSET 1 2 3", "\tOFFSET 1 y 3")),
               {"test line 4:", "OFFSET value 'y' is not a number"});
  expect_error(load(small_with("channels 3 Zrotation", "channels 3 Wrotation")),
               {"test line 8:", "unknown channel 'Wrotation' of 'Left Arm'"});
  expect_error(load(small_with("Xrotation Yrotation\n\t\tEnd", "Zrotation Yrotation\n\t\tEnd")),
               {"test line 8:", "channel Zrotation of 'Left Arm' is listed twice"});
  expect_error(load(small_with("channels 3 ", "channels 7 ")),
               {"test line 8:", "from 0 to 6, got '7'"});
  expect_error(load(small_with("\t\tchannels 3 Zrotation Xrotation Yrotation\n", "")),
               {"test line 8:", "'Left Arm' has no CHANNELS"});
  expect_error(load(small_with("\t\t\tOFFSET 0 1 0\n", "")),
               {"test line 11:", "End Site opened on line 9 has no OFFSET"});
  expect_error(load(small_with("\t}\n}\n", "\t}\n")), {"test line 14:", "MOTION inside 'Hips'"});
  expect_error(load(small_with("}\nMOTION", "}\n}\nMOTION")),
               {"test line 15:", "'}' without a matching '{'"});
  expect_error(load(small_with("End Site\n\t\t{", "End Site\n\t\tOFFSET")),
               {"test line 10:", "expected '{' after End Site, got 'OFFSET'"});
  expect_error(load(small_with("ROOT Hips", "ROOT")), {"test line 2:", "ROOT has no name"});
  expect_error(load(small_with("JOINT Left Arm", "ROOT Left Arm")),
               {"test line 6:", "ROOT inside another joint"});
  expect_error(load(small_with("OFFSET 0 1 0\n", "OFFSET 0 1 0\nJOINT X\n")),
               {"test line 12:", "JOINT inside an End Site"});
  expect_error(load(small_with("End Site", "End Sight")), {"test line 9:", "'End Sight'"});
  expect_error(load(small_with("MOTION", "MOVE")), {"test line 15:", "unexpected 'MOVE'"});
  expect_error(load("HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n"),
               {"test line 6:", "the file ends inside 'R' opened on line 2"});
  expect_error(load("HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\n}\n"),
               {"the file ends before MOTION"});
  expect_error(load("HIERARCHY\nMOTION\nFrames: 1\n"), {"test line 2:", "MOTION before any ROOT"});
  expect_error(load("HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 1\n"),
               {"declares no channels"});
  expect_error(load(""), {"test line 1:", "expected HIERARCHY, got 'end of file'"});
  // A token in a message is cut to its first 40 bytes, however long it is in the file.
  const Result<Asset> long_word = load(small_with("MOTION", std::string(100000, 'M')));
  expect_error(long_word, {"test line 15:", "unexpected '" + std::string(40, 'M') + "…'"});
  EXPECT_LT(long_word.error().message.size(), 200u);
}

TEST(BvhImport, WhatAFileMayCostIsBounded) {
  bvh::ImportOptions options;
  options.max_joints = 1;
  expect_error(load(kSmall, options), {"test line 6:", "more than 1 joints"});
  options = {};
  options.max_file_bytes = 100;
  expect_error(load(kSmall, options), {"test:", "more than the limit of 100"});
  // A declared frame count beyond the bound fails before anything is allocated for it…
  options = {};
  expect_error(load(small_with("Frames: 3", "Frames: 18446744073709551615"), options),
               {"test line 16:", "more than 16777216 values"});
  options.max_motion_values = 26;  // 9 channels × 3 frames = 27
  expect_error(load(kSmall, options), {"test line 16:", "Frames: 3 of 9 channels"});
  // …and one within it that the file does not hold is a truncated MOTION, not a big allocation.
  expect_error(load(small_with("Frames: 3", "Frames: 1000000")),
               {"the file ends after 3 of the 1000000 frames"});
}

TEST(BvhImport, EveryTruncationOfAValidFileFailsCleanlyOrLoads) {
  // Cutting the file anywhere must never crash or hang, and every cut loses part of a frame at
  // least (the last line, "0 0 0 0 0 0 0 0 0", has no line end): always an error.
  const std::string text(kSmall);
  for (std::size_t size = 0; size < text.size(); ++size) {
    Result<Asset> asset = load(std::string_view(text).substr(0, size));
    ASSERT_FALSE(asset.ok()) << "cut at " << size;
    EXPECT_EQ(asset.error().message.rfind("test line ", 0), 0u) << asset.error().message;
  }
}

TEST(BvhImport, RandomlyDamagedFilesFailCleanlyOrLoad) {
  // Seeded byte damage (replaced, deleted or inserted bytes, drawn from the file's own alphabet
  // and a few others): every result is an Asset that passed Clip::make or an Error naming the
  // place; never a crash, an assert or a hang (the sanitizer run checks the rest).
  const std::string original(kSmall);
  const std::string alphabet = std::string(" \t\r\n{}0123456789.-+eE:xyzXYZ") + '\0' + '\xff';
  std::mt19937 rng(2024);
  std::size_t loaded = 0;
  for (int round = 0; round < 3000; ++round) {
    std::string text = original;
    const int edits = 1 + int(rng() % 4);
    for (int e = 0; e < edits && !text.empty(); ++e) {
      const std::size_t at = rng() % text.size();
      const char c = alphabet[rng() % alphabet.size()];
      switch (rng() % 3) {
        case 0:
          text[at] = c;
          break;
        case 1:
          text.erase(at, 1);
          break;
        default:
          text.insert(at, 1, c);
          break;
      }
    }
    Result<Asset> asset = load(text);
    if (asset.ok()) {
      ++loaded;
      ASSERT_LE(asset->clips.size(), 1u);  // none for a damage that reads "Frames: 0"
      for (const Clip& clip : asset->clips) {
        for (const Channel& channel : clip.channels()) EXPECT_GE(channel.track.key_count(), 1u);
      }
    } else {
      EXPECT_EQ(asset.error().message.rfind("test", 0), 0u) << asset.error().message;
    }
  }
  // Some damage is harmless (a changed digit, an extra space): both outcomes were exercised.
  EXPECT_GT(loaded, 0u);
  EXPECT_LT(loaded, 3000u);
}

TEST(BvhImport, LoadFileNamesTheFileAndTheClipByItsStem) {
  const testing::TempDir dir("bvh");
  const auto path = dir.write("walk_01.bvh", kSmall);
  Result<Asset> asset = bvh::load_file(path);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_EQ(asset->name, "walk_01");
  EXPECT_EQ(asset->clips[0].name(), "walk_01");
  const auto broken = dir.write("broken.bvh", small_with("Frames: 3", "Frames: 4"));
  expect_error(bvh::load_file(broken), {"broken.bvh line 21:"});
  expect_error(bvh::load_file(dir.path() / "absent.bvh"), {"absent.bvh:"});
}

}  // namespace
}  // namespace inbetween
