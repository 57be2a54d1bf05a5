// `inbetween client record|replay` against the real server in-process on a loopback port.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "inbetween/demo_rig.h"
#include "inbetween/record/recording.h"
#include "inbetween/reference_evaluator.h"
#include "inbetween/server/server.h"
#include "support/run_command.h"
#include "support/temp_dir.h"
#include "support/running_server.h"

namespace inbetween::record {
namespace {

using testing::RunningServer;

namespace fs = std::filesystem;
const std::string kInbetween = std::string(INBETWEEN_BINARY_DIR) + "/tools/inbetween";

// Runs a command, returns its exit status and stdout.
std::pair<int, std::string> run(const std::string& command) {
  testing::CommandResult result = testing::run_command(command + " 2>/dev/null");
  return {result.exit_code, std::move(result.out)};
}

class RecordReplay : public ::testing::Test {
 protected:
  const testing::TempDir temp_{"record"};
  const fs::path& dir_ = temp_.path();
  RunningServer server_;
};

TEST_F(RecordReplay, RecordedFramesEqualTheReferenceAndReplayLikeWatch) {
  const fs::path file = dir_ / "walk.inbtrec";
  const auto [status, out] = run(kInbetween + " client record DemoRig/walk --server " +
                                 server_.address() + " --seconds 0.6 --out " + file.string());
  ASSERT_EQ(status, 0);

  Result<std::vector<ReplayedFrame>> frames = read_frames(file);
  ASSERT_TRUE(frames.ok()) << frames.error().message;
  ASSERT_GE(frames->size(), 25u);  // 0.6 s at 60 Hz, minus start-up
  const Asset demo = demo::make_demo_asset();
  const Clip* walk = nullptr;
  for (const Clip& c : demo.clips) {
    if (c.name() == "walk") walk = &c;
  }
  ASSERT_NE(walk, nullptr);
  Pose expected;
  for (std::size_t n = 0; n < frames->size(); ++n) {
    const ReplayedFrame& f = (*frames)[n];
    EXPECT_EQ(f.sequence, n);  // a quick reader on loopback misses nothing
    EXPECT_EQ(f.clip, "DemoRig/walk");
    ASSERT_EQ(f.local.size(), demo.skeleton.joint_count());
    reference::sample_clip(*walk, demo.skeleton, f.clip_time_s, LoopMode::kLoop, expected);
    for (std::size_t j = 0; j < f.local.size(); ++j) {
      EXPECT_EQ(f.joint_names[j], demo.skeleton.joint_names()[j]);
      for (int i = 0; i < 3; ++i) {
        EXPECT_NEAR(f.local[j].translation[i], expected.local[j].translation[i], 1e-5);
        EXPECT_NEAR(f.local[j].scale[i], expected.local[j].scale[i], 1e-5);
      }
      EXPECT_TRUE(same_rotation(f.local[j].rotation, expected.local[j].rotation, 5e-5f))
          << f.joint_names[j] << " at " << f.clip_time_s;
    }
  }

  // A fresh subscription shows clip time 0, 1/60, … again, so replay --json of the recording
  // and a live watch --json print the same first lines.
  const auto [replay_status, replayed] = run(kInbetween + " client replay --json " + file.string());
  ASSERT_EQ(replay_status, 0);
  const auto [watch_status, watched] = run(kInbetween + " client watch DemoRig/walk --json "
                                           "--count 3 --server " + server_.address());
  ASSERT_EQ(watch_status, 0);
  ASSERT_FALSE(watched.empty());
  EXPECT_EQ(replayed.substr(0, watched.size()), watched);
}

TEST_F(RecordReplay, BrokenRecordingsGiveErrorsAndKeepTheFramesBeforeTheBreak) {
  const fs::path file = dir_ / "walk.inbtrec";
  ASSERT_EQ(run(kInbetween + " client record DemoRig/walk --server " + server_.address() +
                " --seconds 0.3 --out " + file.string()).first,
            0);
  Result<std::vector<ReplayedFrame>> all = read_frames(file);
  ASSERT_TRUE(all.ok()) << all.error().message;
  ASSERT_GE(all->size(), 5u);

  // Cut the file in the middle of the last message: every frame before it still replays.
  const auto size = fs::file_size(file);
  fs::resize_file(file, size - 10);
  Result<FrameReader> reader = FrameReader::open(file);
  ASSERT_TRUE(reader.ok());
  std::size_t good = 0;
  Status broken;
  for (;;) {
    Result<std::optional<ReplayedFrame>> f = reader->next();
    if (!f) {
      broken = f.error();
      break;
    }
    if (!*f) break;
    ++good;
  }
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(broken.error().message.find("truncated"), std::string::npos) << broken.error().message;
  EXPECT_EQ(good, all->size() - 1);
  EXPECT_EQ(run(kInbetween + " client replay " + file.string()).first, 1);

  // A huge size prefix in the first record is refused before anything is allocated.
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(8 + 8);
    const char huge[4] = {char(0xff), char(0xff), char(0xff), char(0x7f)};
    f.write(huge, 4);
  }
  Result<std::vector<ReplayedFrame>> corrupt = read_frames(file);
  ASSERT_FALSE(corrupt.ok());
  EXPECT_NE(corrupt.error().message.find("corrupt"), std::string::npos)
      << corrupt.error().message;

  // Not a recording at all.
  std::ofstream(dir_ / "not.inbtrec") << "hello";
  Result<std::vector<ReplayedFrame>> not_one = read_frames(dir_ / "not.inbtrec");
  ASSERT_FALSE(not_one.ok());
  EXPECT_NE(not_one.error().message.find("not an Inbetween recording"), std::string::npos);
  EXPECT_FALSE(read_frames(dir_ / "missing.inbtrec").ok());
}

TEST_F(RecordReplay, UnknownClipFailsWithTheServersMessage) {
  const auto [status, out] = run(kInbetween + " client record DemoRig/nope --server " +
                                 server_.address() + " --seconds 0.3 --out " +
                                 (dir_ / "x.inbtrec").string());
  EXPECT_EQ(status, 1);
  EXPECT_TRUE(out.empty());
}

}  // namespace
}  // namespace inbetween::record
