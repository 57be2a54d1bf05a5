// `inbetween client record|replay` against the real server in-process on a loopback port.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "inbetween/demo_rig.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/record/recording.h"
#include "inbetween/reference_evaluator.h"
#include "inbetween/server/server.h"
#include "support/run_command.h"
#include "support/running_server.h"
#include "support/temp_dir.h"

namespace inbetween::record {
namespace {

using testing::RunningServer;

namespace fs = std::filesystem;
const std::string kInbetween = std::string(INBETWEEN_BINARY_DIR) + "/tools/inbetween";

// Runs a command, returns its exit status and stdout (and stderr after it, when asked).
std::pair<int, std::string> run(const std::string& command, bool with_stderr = false) {
  testing::CommandResult result =
      testing::run_command(command + (with_stderr ? " 2>&1" : " 2>/dev/null"));
  return {result.exit_code, std::move(result.out)};
}

// The lines of out with the tick and the server time taken out: what two subscriptions to one
// clip, started at different moments, print alike. JSON lines lose "tick" and "time_ns", text
// lines the number after "tick".
std::vector<std::string> without_the_moment(const std::string& out, bool json) {
  std::vector<std::string> lines;
  std::istringstream in(out);
  for (std::string line; std::getline(in, line);) {
    if (json) {
      nlohmann::ordered_json frame = nlohmann::ordered_json::parse(line);
      EXPECT_TRUE(frame.contains("tick") && frame.contains("time_ns")) << line;
      frame.erase("tick");
      frame.erase("time_ns");
      line = frame.dump();
    } else {
      const std::size_t tick = line.find("  tick ");
      EXPECT_NE(tick, std::string::npos) << line;
      if (tick != std::string::npos) {
        line.erase(tick + 7, line.find(' ', tick + 7) - (tick + 7));
      }
    }
    lines.push_back(line);
  }
  return lines;
}

std::vector<std::uint8_t> subscribed_message() {
  flatbuffers::FlatBufferBuilder b;
  const std::vector<flatbuffers::Offset<flatbuffers::String>> names = {b.CreateString("Root")};
  const std::vector<std::int32_t> parents = {-1};
  const std::vector<std::uint32_t> joints = {0};
  return protocol::encode_envelope(
      b, 1,
      protocol::CreateSubscribedDirect(b, 1, protocol::SubscribedReason::Subscribed, "A/b", 1.0f,
                                       0.0f, protocol::LoopMode::Loop, protocol::Space::Local,
                                       &names, &parents, nullptr, &joints));
}

// The files in dir, by name.
std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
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

  // A fresh subscription shows clip time 0, 1/60, … again, so a replay of the recording and a
  // live watch print the same first lines, text and JSON, but for the tick and the server time
  // (tests/clients/cli_test.cpp replays one stream to exactly what watching it printed).
  for (const bool json : {false, true}) {
    const std::string flag = json ? " --json" : "";
    const auto [replay_status, replayed] =
        run(kInbetween + " client replay " + file.string() + flag);
    ASSERT_EQ(replay_status, 0);
    const auto [watch_status, watched] = run(kInbetween + " client watch DemoRig/walk --count 5 " +
                                             "--server " + server_.address() + flag);
    ASSERT_EQ(watch_status, 0);
    const std::vector<std::string> replayed_lines = without_the_moment(replayed, json);
    const std::vector<std::string> watched_lines = without_the_moment(watched, json);
    ASSERT_EQ(watched_lines.size(), 5u);
    ASSERT_GE(replayed_lines.size(), watched_lines.size());
    EXPECT_EQ(std::vector<std::string>(replayed_lines.begin(), replayed_lines.begin() + 5),
              watched_lines);
  }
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

TEST_F(RecordReplay, AFailedRecordingLeavesNoFileAndKeepsAnOlderOne) {
  // Before the writer wrote to a temporary file, this left an 8-byte x.inbtrec behind.
  const auto [status, out] =
      run(kInbetween + " client record DemoRig/nope --server " + server_.address() +
              " --seconds 0.3 --out " + (dir_ / "x.inbtrec").string(),
          true);
  EXPECT_EQ(status, 1);
  EXPECT_NE(out.find("UnknownClip"), std::string::npos) << out;
  EXPECT_EQ(files_in(dir_), std::vector<std::string>{});

  // A good recording, then a failed one to the same path: the good one stays as it was.
  const fs::path file = dir_ / "walk.inbtrec";
  ASSERT_EQ(run(kInbetween + " client record DemoRig/walk --server " + server_.address() +
                " --seconds 0.2 --out " + file.string())
                .first,
            0);
  const auto size = fs::file_size(file);
  EXPECT_GT(size, 8u);
  EXPECT_EQ(run(kInbetween + " client record DemoRig/nope --server " + server_.address() +
                " --seconds 0.2 --out " + file.string())
                .first,
            1);
  EXPECT_EQ(fs::file_size(file), size);
  EXPECT_TRUE(read_frames(file).ok());
  EXPECT_EQ(files_in(dir_), std::vector<std::string>{"walk.inbtrec"});

  // A writer destroyed without close() (what an error on the way does) leaves nothing.
  {
    Result<RecordingWriter> writer = RecordingWriter::create(dir_ / "abandoned.inbtrec");
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE(writer->append(0, subscribed_message()).ok());
    EXPECT_TRUE(fs::exists(writer->temporary_path()));
  }
  EXPECT_EQ(files_in(dir_), std::vector<std::string>{"walk.inbtrec"});
}

TEST_F(RecordReplay, ReplayingARecordingWithoutFramesIsAnErrorNamingTheFile) {
  // Just the header: what a failed `client record` used to leave.
  const fs::path empty = dir_ / "empty.inbtrec";
  std::ofstream(empty, std::ios::binary).write(kMagic, sizeof kMagic);
  const auto [status, out] = run(kInbetween + " client replay " + empty.string(), true);
  EXPECT_EQ(status, 1);
  EXPECT_EQ(out, "inbetween client: " + empty.string() +
                     ": the recording holds no messages (was `client record` interrupted?)\n");

  // A subscription and no frame.
  const fs::path quiet = dir_ / "quiet.inbtrec";
  {
    Result<RecordingWriter> writer = RecordingWriter::create(quiet);
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE(writer->append(0, subscribed_message()).ok());
    ASSERT_TRUE(writer->close().ok());
  }
  const auto [quiet_status, quiet_out] =
      run(kInbetween + " client replay --json " + quiet.string(), true);
  EXPECT_EQ(quiet_status, 1);
  EXPECT_EQ(quiet_out, "inbetween client: " + quiet.string() + ": the recording holds no frames\n");
  Result<std::vector<ReplayedFrame>> frames = read_frames(quiet);
  ASSERT_FALSE(frames.ok());

  // Not a recording at all: the header error names the file too.
  const auto [bad_status, bad_out] = run(kInbetween + " client replay /dev/null", true);
  EXPECT_EQ(bad_status, 1);
  EXPECT_NE(bad_out.find("/dev/null: not an Inbetween recording"), std::string::npos) << bad_out;
}

}  // namespace
}  // namespace inbetween::record
