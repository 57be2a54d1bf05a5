// The real `inbetween` executable: `serve` on a free port (it prints where it listens), then
// `client list` and `client watch --json` against it, checked against the demo asset and the
// reference evaluator; then SIGHUP (reload) and SIGTERM (graceful exit 0).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "inbetween/demo_rig.h"
#include "inbetween/gltf_export.h"
#include "server/server_test_support.h"
#include "support/run_command.h"

extern char** environ;

namespace inbetween::testing {
namespace {

// `inbetween serve …` as a child process whose stdout we read.
class ServeProcess {
 public:
  explicit ServeProcess(std::vector<std::string> args) {
    int out[2];
    EXPECT_EQ(::pipe(out), 0);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, out[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, out[0]);
    args.insert(args.begin(), {INBETWEEN_TOOL, "serve"});
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    EXPECT_EQ(posix_spawn(&pid_, INBETWEEN_TOOL, &actions, nullptr, argv.data(), environ), 0);
    posix_spawn_file_actions_destroy(&actions);
    ::close(out[1]);
    out_ = out[0];
  }
  ~ServeProcess() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(out_);
  }

  // Reads stdout until it holds `lines` lines or the deadline passes.
  std::string read_lines(std::size_t lines, std::chrono::milliseconds timeout = 10s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::count(text_.begin(), text_.end(), '\n') < std::ptrdiff_t(lines)) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) break;
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, int(left.count())) <= 0) break;
      char buffer[4096];
      const ssize_t n = ::read(out_, buffer, sizeof buffer);
      if (n <= 0) break;
      text_.append(buffer, std::size_t(n));
    }
    return text_;
  }

  void signal(int number) { ::kill(pid_, number); }

  // The exit status, or -1 when the process is still running at the deadline.
  int wait(std::chrono::milliseconds timeout = 10s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(10ms);
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  bool exited_ = false;
  std::string text_;
};

// Runs `inbetween ARGS` with a hard time limit, capturing stdout (stderr joins it when asked).
CommandResult run(const std::string& args, bool with_stderr = false) {
  return run_command(std::string("timeout 20 '") + INBETWEEN_TOOL + "' " + args +
                     (with_stderr ? " 2>&1" : " 2>/dev/null"));
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string float_text(float f) {
  char text[32];
  const auto written = std::to_chars(text, text + sizeof text, f);
  return std::string(text, written.ptr);
}

// Starts `inbetween serve` on a free port and returns "127.0.0.1:PORT" from its first line.
std::string start(ServeProcess& serve) {
  const std::string out = serve.read_lines(2);
  const std::string prefix = "inbetween serve: listening on 127.0.0.1:";
  const std::size_t end = out.find(" (");
  if (out.rfind(prefix, 0) != 0 || end == std::string::npos) {
    ADD_FAILURE() << "unexpected serve output: " << out;
    return "";
  }
  const std::string port = out.substr(prefix.size(), end - prefix.size());
  if (port.empty() || port.find_first_not_of("0123456789") != std::string::npos) {
    ADD_FAILURE() << "no port in: " << out;
    return "";
  }
  const std::string address = "127.0.0.1:" + port;
  EXPECT_NE(out.find("connect with:  inbetween client list --server " + address), std::string::npos)
      << out;
  return address;
}

TEST(Cli, ServeListWatchAndGracefulShutdown) {
  ServeProcess serve({"--listen", "127.0.0.1:0", "--tick-hz", "100", "--log-level", "warn"});
  const std::string address = start(serve);
  ASSERT_FALSE(address.empty());

  // list: name TAB duration TAB joints, from the demo asset itself.
  const CommandResult list = run("client list --server " + address);
  ASSERT_EQ(list.exit_code, 0);
  const Asset demo = demo::make_demo_asset();
  std::vector<std::string> expected;
  for (const Clip& clip : demo.clips) {
    expected.push_back("DemoRig/" + clip.name() + "\t" + float_text(clip.duration()) + "\t" +
                       std::to_string(demo.skeleton.joint_count()));
  }
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(lines_of(list.out), expected);

  // watch --json: one object per line, keys in the documented order, joints in skeleton order,
  // values the reference evaluator's at the frame's clip time.
  const CommandResult watch =
      run("client watch DemoRig/walk --server " + address + " --count 3 --json");
  ASSERT_EQ(watch.exit_code, 0);
  const std::vector<std::string> json_lines = lines_of(watch.out);
  ASSERT_EQ(json_lines.size(), 3u);
  const Clip& walk = demo.clips[0];
  ASSERT_EQ(walk.name(), "walk");
  for (std::size_t i = 0; i < json_lines.size(); ++i) {
    const nlohmann::ordered_json frame = nlohmann::ordered_json::parse(json_lines[i]);
    std::vector<std::string> keys;
    for (const auto& [key, value] : frame.items()) keys.push_back(key);
    EXPECT_EQ(keys, (std::vector<std::string>{"clip", "sequence", "clip_time", "joints"}));
    EXPECT_EQ(frame["clip"], "DemoRig/walk");
    EXPECT_EQ(frame["sequence"].get<std::uint64_t>(), i);
    const Pose pose = reference_pose(walk, demo.skeleton, frame["clip_time"].get<double>());
    const auto& joints = frame["joints"];
    ASSERT_EQ(joints.size(), demo.skeleton.joint_count());
    for (std::size_t j = 0; j < joints.size(); ++j) {
      const auto& joint = joints[j];
      std::vector<std::string> joint_keys;
      for (const auto& [key, value] : joint.items()) joint_keys.push_back(key);
      ASSERT_EQ(joint_keys, (std::vector<std::string>{"name", "translation", "rotation", "scale"}));
      EXPECT_EQ(joint["name"], demo.skeleton.joint_names()[j]);
      const Transform& want = pose.local[j];
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(joint["translation"][c].get<double>(), want.translation[c], 1e-5);
        EXPECT_NEAR(joint["scale"][c].get<double>(), want.scale[c], 1e-5);
      }
      for (int c = 0; c < 4; ++c) {  // [x, y, z, w]: glm keeps x, y, z, w in [0..3]
        EXPECT_NEAR(joint["rotation"][c].get<double>(), want.rotation[c], 5e-5);
      }
    }
  }

  // Without --json: a compact line per frame.
  const CommandResult human = run("client watch DemoRig/wave --server " + address + " --count 2");
  ASSERT_EQ(human.exit_code, 0);
  const std::vector<std::string> human_lines = lines_of(human.out);
  ASSERT_EQ(human_lines.size(), 2u);
  EXPECT_EQ(human_lines[0].rfind("DemoRig/wave  seq 0  tick ", 0), 0u) << human_lines[0];
  EXPECT_NE(human_lines[1].find("58 joints  Hips t("), std::string::npos) << human_lines[1];

  // Errors go to stderr with a non-zero exit.
  const CommandResult unknown =
      run("client watch DemoRig/nope --server " + address + " --count 1", true);
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_NE(unknown.out.find("UnknownClip: no clip named 'DemoRig/nope'"), std::string::npos)
      << unknown.out;

  // SIGHUP reloads (nothing changed here) and the server serves on; SIGTERM ends it cleanly.
  serve.signal(SIGHUP);
  EXPECT_EQ(run("client list --server " + address).exit_code, 0);
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(), 0);
}

TEST(Cli, WatchWithReconnectSurvivesAServerRestartAndResumesTheClip) {
  auto serve = std::make_unique<ServeProcess>(
      std::vector<std::string>{"--listen", "127.0.0.1:0", "--log-level", "error"});
  const std::string address = start(*serve);
  ASSERT_FALSE(address.empty());
  constexpr int kFrames = 120;
  CommandResult watch;
  std::thread watcher([&] {
    watch = run("client watch DemoRig/idle --server " + address + " --count " +
                    std::to_string(kFrames) + " --json --loop clamp --reconnect --timeout 15",
                true);
  });
  // Stop the server part-way through, then start a new one on the same port.
  std::this_thread::sleep_for(700ms);
  serve->signal(SIGTERM);
  EXPECT_EQ(serve->wait(), 0);
  serve = std::make_unique<ServeProcess>(
      std::vector<std::string>{"--listen", address, "--log-level", "error"});
  EXPECT_EQ(start(*serve), address);
  watcher.join();

  ASSERT_EQ(watch.exit_code, 0) << watch.out;
  std::vector<nlohmann::json> frames;
  int reconnect_notes = 0;
  for (const std::string& line : lines_of(watch.out)) {
    if (line.rfind("inbetween client: the connection was lost; reconnected to " + address, 0) ==
        0) {
      ++reconnect_notes;
    } else {
      frames.push_back(nlohmann::json::parse(line));
    }
  }
  EXPECT_EQ(reconnect_notes, 1) << watch.out;
  ASSERT_EQ(frames.size(), std::size_t(kFrames));
  // One new subscription (its sequence starts again), and the clip resumes where it was: clamped
  // clip time never goes back, and the frame after the restart is within a tick of the last.
  int restarts = 0;
  for (std::size_t k = 1; k < frames.size(); ++k) {
    EXPECT_EQ(frames[k]["clip"], "DemoRig/idle");
    const double before = frames[k - 1]["clip_time"], after = frames[k]["clip_time"];
    EXPECT_GE(after, before - 1e-6) << "frame " << k;
    if (frames[k]["sequence"] < frames[k - 1]["sequence"]) {
      ++restarts;
      EXPECT_EQ(frames[k]["sequence"], 0);
      EXPECT_LE(after - before, 1.0 / 60.0 + 1e-6) << "the clip restarted instead of resuming";
    }
  }
  EXPECT_EQ(restarts, 1);
  serve->signal(SIGTERM);
  EXPECT_EQ(serve->wait(), 0);
}

TEST(Cli, ServeNamesLibraryClipsAfterTheFileStem) {
  const TempDir dir;
  ASSERT_TRUE(gltf::save_file(dir.path() / "Robot.glb", exportable_asset("ignored")).ok());
  ServeProcess serve(
      {"--library", dir.path().string(), "--listen", "127.0.0.1:0", "--log-level", "error"});
  const std::string address = start(serve);
  ASSERT_FALSE(address.empty());
  const CommandResult list = run("client list --server " + address);
  ASSERT_EQ(list.exit_code, 0);
  EXPECT_EQ(lines_of(list.out),
            (std::vector<std::string>{"Robot/move\t2\t4", "Robot/still\t0\t4"}));

  // A new version of the file with a third animation, picked up on SIGHUP (not watching).
  Asset more = exportable_asset("ignored");
  more.clips.push_back(more.clips[1]);
  Result<Clip> renamed = Clip::make(
      "pose",
      std::vector<Channel>(more.clips[1].channels().begin(), more.clips[1].channels().end()),
      more.skeleton.joint_count());
  ASSERT_TRUE(renamed.ok());
  more.clips.back() = std::move(*renamed);
  ASSERT_TRUE(gltf::save_file(dir.path() / "Robot.glb", more).ok());
  serve.signal(SIGHUP);
  std::vector<std::string> after;
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (after.size() != 3 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(20ms);
    after = lines_of(run("client list --server " + address).out);
  }
  EXPECT_EQ(after, (std::vector<std::string>{"Robot/move\t2\t4", "Robot/pose\t0\t4",
                                             "Robot/still\t0\t4"}));
  serve.signal(SIGINT);
  EXPECT_EQ(serve.wait(), 0);
}

TEST(Cli, ServeRefusesABadListenAddress) {
  const CommandResult bad = run("serve --listen nonsense", true);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.out.find("--listen wants HOST:PORT"), std::string::npos) << bad.out;
  const CommandResult client = run("client list --server 127.0.0.1:1", true);
  EXPECT_EQ(client.exit_code, 1);
  EXPECT_NE(client.out.find("cannot connect to 127.0.0.1:1"), std::string::npos) << client.out;
}

}  // namespace
}  // namespace inbetween::testing
