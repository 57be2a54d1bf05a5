// The real `inbetween` executable: `serve` on a free port (it prints where it listens), then
// `client list` and `client watch --json` against it, checked against the demo asset and the
// reference evaluator; then SIGHUP (reload) and SIGTERM (graceful exit 0). A scripted server
// plays a stream with morph weights to `client watch`, and the same messages recorded replay to
// the same lines.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "inbetween/demo_rig.h"
#include "inbetween/gltf_export.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/record/recording.h"
#include "server/server_test_support.h"
#include "support/loopback_listener.h"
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
  // The executable's name may come with its path.
  EXPECT_NE(out.find("client list --server " + address + "\n"), std::string::npos) << out;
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
                       std::to_string(demo.skeleton.joint_count()) + "\t" +
                       std::to_string(clip.float_count()));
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
    EXPECT_EQ(keys, (std::vector<std::string>{"clip", "sequence", "clip_time", "joints", "tick",
                                              "time_ns", "floats"}));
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

  // Without --json: a compact line per frame, the first showing the first joint and the next
  // one that moves in a wave (never the still Hips).
  const CommandResult human = run("client watch DemoRig/wave --server " + address + " --count 2");
  ASSERT_EQ(human.exit_code, 0);
  const std::vector<std::string> human_lines = lines_of(human.out);
  ASSERT_EQ(human_lines.size(), 2u);
  EXPECT_EQ(human_lines[0].rfind("DemoRig/wave  seq 0  tick ", 0), 0u) << human_lines[0];
  EXPECT_NE(human_lines[0].find("58 joints  Hips t("), std::string::npos) << human_lines[0];
  EXPECT_NE(human_lines[1].find("58 joints  "), std::string::npos) << human_lines[1];
  EXPECT_EQ(human_lines[1].find("Hips t("), std::string::npos) << human_lines[1];

  // --joints and --space model reach the protocol: only the named joints, as matrices whose
  // last column is the joint's position, and the text line shows each of them.
  const CommandResult model = run("client watch DemoRig/walk --server " + address +
                                  " --count 1 --json --space model --joints LeftHand,Hips");
  ASSERT_EQ(model.exit_code, 0);
  const nlohmann::json model_frame = nlohmann::json::parse(model.out);
  ASSERT_EQ(model_frame["joints"].size(), 2u);
  EXPECT_EQ(model_frame["joints"][0]["name"], "LeftHand");
  EXPECT_EQ(model_frame["joints"][1]["name"], "Hips");
  ASSERT_EQ(model_frame["joints"][0]["matrix"].size(), 4u);
  EXPECT_FALSE(model_frame["joints"][0].contains("translation"));
  {
    const Pose pose = reference_pose(walk, demo.skeleton, model_frame["clip_time"].get<double>());
    std::vector<glm::mat4> expected_model(demo.skeleton.joint_count());
    local_to_model(demo.skeleton, pose.local, expected_model);
    const auto names = demo.skeleton.joint_names();
    const std::size_t hand =
        std::size_t(std::find(names.begin(), names.end(), "LeftHand") - names.begin());
    ASSERT_LT(hand, names.size());
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(model_frame["joints"][0]["matrix"][3][c].get<double>(),
                  expected_model[hand][3][c], 1e-4);
    }
  }
  const CommandResult model_text = run("client watch DemoRig/walk --server " + address +
                                       " --count 1 --space model --joints LeftHand,Hips");
  ASSERT_EQ(model_text.exit_code, 0);
  EXPECT_NE(model_text.out.find("2 joints  LeftHand p("), std::string::npos) << model_text.out;
  EXPECT_NE(model_text.out.find(")  Hips p("), std::string::npos) << model_text.out;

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

// watch --composition (protocol 1.4): the frames of a blend equal what `inbetween sample
// --composition` prints for the same JSON at each frame's clip time (the composition time), an
// independent path (glTF import, the reference evaluator and the scalar reference blend).
TEST(Cli, WatchACompositionEqualsSampleOfTheSameJson) {
  const TempDir dir;
  ASSERT_EQ(run("demo --out " + dir.path().string()).exit_code, 0);
  const std::string glb = (dir.path() / "DemoRig.glb").string();
  const std::filesystem::path composition = dir.path() / "blend.json";
  std::ofstream(composition) << R"({"layers": [
      {"animation": "walk", "weight": 0.7},
      {"animation": "wave", "weight": 0.3, "time_offset": 0.1, "rate": 1.5},
      {"animation": "idle", "mode": "additive", "weight": 0.5, "mask": {"root": "Chest"}},
      {"animation": "wave", "weight": 0.4, "mask": {"joints": {"Head": 1.0, "Neck": 0.5}},
       "fade": {"start": 0.05, "duration": 0.1, "curve": "smoothstep"}}]})";
  ServeProcess serve({"--library", glb, "--listen", "127.0.0.1:0", "--tick-hz", "100",
                      "--log-level", "warn"});
  const std::string address = start(serve);
  ASSERT_FALSE(address.empty());
  const CommandResult watch = run("client watch DemoRig --composition " + composition.string() +
                                  " --server " + address + " --count 20 --json");
  ASSERT_EQ(watch.exit_code, 0);
  const std::vector<std::string> lines = lines_of(watch.out);
  ASSERT_EQ(lines.size(), 20u);
  std::vector<nlohmann::json> frames;
  std::string times;
  for (const std::string& line : lines) {
    frames.push_back(nlohmann::json::parse(line));
    char text[40];
    std::snprintf(text, sizeof text, "%.17g", frames.back()["clip_time"].get<double>());
    times += (times.empty() ? "" : ",") + std::string(text);
  }
  EXPECT_EQ(frames.front()["clip"], "DemoRig/walk");  // the first layer's clip
  EXPECT_NEAR(frames.back()["clip_time"].get<double>(), 0.19, 1e-9);  // through the fade
  const CommandResult sample = run("sample " + glb + " --composition " + composition.string() +
                                   " --loop loop --times=" + times);
  ASSERT_EQ(sample.exit_code, 0);
  const nlohmann::json samples = nlohmann::json::parse(sample.out)["samples"];
  ASSERT_EQ(samples.size(), frames.size());
  std::size_t compared = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const nlohmann::json& joints = frames[i]["joints"];
    for (const nlohmann::json& channel : samples[i]["channels"]) {
      const nlohmann::json& joint = joints[channel["node"].get<std::size_t>()];
      ASSERT_EQ(joint["name"], channel["name"]);
      const std::string path = channel["path"];
      std::vector<double> want = channel["value"].get<std::vector<double>>();
      const std::vector<double> got = joint[path].get<std::vector<double>>();
      ASSERT_EQ(got.size(), want.size());
      if (path == "rotation") {  // q and -q are one rotation
        double dot = 0.0;
        for (std::size_t c = 0; c < 4; ++c) dot += got[c] * want[c];
        if (dot < 0.0) {
          for (double& w : want) w = -w;
        }
      }
      for (std::size_t c = 0; c < want.size(); ++c) {
        EXPECT_NEAR(got[c], want[c], 1e-5)
            << channel["name"] << " " << path << " at " << frames[i]["clip_time"];
      }
      ++compared;
    }
  }
  EXPECT_GE(compared, 20u * 25u);  // 25 animated channels a sample

  // A composition the server refuses is a one-line error naming the layer.
  std::ofstream(composition, std::ios::trunc)
      << R"({"layers": [{"animation": "walk"}, {"animation": "run"}]})";
  const CommandResult refused = run("client watch DemoRig --composition " + composition.string() +
                                        " --server " + address + " --count 1",
                                    true);
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.out.find("layer 2: no clip named 'DemoRig/run'"), std::string::npos)
      << refused.out;
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(), 0);
}

TEST(Cli, ServeNamesLibraryClipsAfterTheFileStem) {
  const TempDir dir;
  const Asset robot = exportable_asset("ignored");
  ASSERT_TRUE(gltf::save_file(dir.path() / "Robot.glb", robot).ok());
  // The last column counts the morph weights and float properties: "move" has some.
  ASSERT_EQ(robot.clips[0].name(), "move");
  ASSERT_EQ(robot.clips[0].float_count(), 2u);
  ASSERT_EQ(robot.clips[1].float_count(), 0u);
  ServeProcess serve(
      {"--library", dir.path().string(), "--listen", "127.0.0.1:0", "--log-level", "error"});
  const std::string address = start(serve);
  ASSERT_FALSE(address.empty());
  const CommandResult list = run("client list --server " + address);
  ASSERT_EQ(list.exit_code, 0);
  EXPECT_EQ(lines_of(list.out),
            (std::vector<std::string>{"Robot/move\t2\t4\t2", "Robot/still\t0\t4\t0"}));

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
  EXPECT_EQ(after, (std::vector<std::string>{"Robot/move\t2\t4\t2", "Robot/pose\t0\t4\t0",
                                             "Robot/still\t0\t4\t0"}));
  serve.signal(SIGINT);
  EXPECT_EQ(serve.wait(), 0);
}

// A pretend pose server on a loopback port that plays one scripted stream: a three-joint
// skeleton (Root, Arm, Hand) with two morph weights, whose frames move the Hand a little and turn
// the Arm a lot. It answers Hello, ListClips (with `clips`), Subscribe (Subscribed, then every
// frame at once), Unsubscribe and nothing else, for each connection in turn until destroyed.
class ScriptedServer {
 public:
  static constexpr int kFrames = 5;
  static constexpr std::uint64_t kFirstTick = 100;

  explicit ScriptedServer(bool with_clips = true) : with_clips_(with_clips) {
    const LoopbackListener listener = listen_on_loopback();
    listen_fd_ = listener.fd;
    port_ = listener.port;
    thread_ = std::thread([this] { accept_loop(); });
  }
  ~ScriptedServer() {
    stop_ = true;
    thread_.join();
    ::close(listen_fd_);
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

  // The Subscribed answer and the frames, as the server sends them (request_id: the Subscribe's).
  static std::vector<std::uint8_t> subscribed(std::uint32_t request_id) {
    flatbuffers::FlatBufferBuilder b;
    const std::vector<flatbuffers::Offset<flatbuffers::String>> names = {
        b.CreateString("Root"), b.CreateString("Arm"), b.CreateString("Hand")};
    const std::vector<flatbuffers::Offset<flatbuffers::String>> float_names = {
        b.CreateString("Hand/weights/0"), b.CreateString("Hand/weights/1")};
    const std::vector<std::int32_t> parents = {-1, 0, 1};
    const std::vector<protocol::Transform> rest(3, protocol::to_wire(Transform{}));
    const std::vector<std::uint32_t> joints = {0, 1, 2};
    return protocol::encode_envelope(
        b, request_id,
        protocol::CreateSubscribedDirect(b, 1, protocol::SubscribedReason::Subscribed,
                                         "Scripted/wave", 1.0f, 0.0f, protocol::LoopMode::Loop,
                                         protocol::Space::Local, &names, &parents, &rest, &joints,
                                         &float_names, 60.0, 1.0f, false, kFirstTick));
  }
  static std::vector<std::uint8_t> frame(int k) {
    std::vector<protocol::Transform> local;
    local.push_back(protocol::to_wire(Transform{}));
    Transform arm;
    arm.rotation = glm::angleAxis(glm::radians(10.0f * float(k)), glm::vec3(0, 0, 1));
    local.push_back(protocol::to_wire(arm));
    Transform hand;
    hand.translation = glm::vec3(0.01f * float(k), 0.5f, 0.0f);
    local.push_back(protocol::to_wire(hand));
    const std::vector<float> floats = {0.1f * float(k), 1.0f - 0.1f * float(k)};
    flatbuffers::FlatBufferBuilder b;
    return protocol::encode_envelope(
        b, 0,
        protocol::CreatePoseFrameDirect(b, 1, std::uint64_t(k), kFirstTick + std::uint64_t(k),
                                        1'000'000'000 + std::int64_t(k) * 16'666'667,
                                        double(k) / 60.0, &local, nullptr, &floats));
  }

 private:
  static void send_all(int fd, std::span<const std::uint8_t> bytes) {
    for (std::size_t sent = 0; sent < bytes.size();) {
      const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return;
      sent += std::size_t(n);
    }
  }

  void accept_loop() {
    while (!stop_) {
      pollfd p{listen_fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      const int fd = ::accept(listen_fd_, nullptr, nullptr);
      if (fd < 0) continue;
      serve(fd);
      ::close(fd);
    }
  }

  void serve(int fd) {
    std::vector<std::uint8_t> buffer;
    const auto end = std::chrono::steady_clock::now() + 10s;
    while (!stop_ && std::chrono::steady_clock::now() < end) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      std::uint8_t chunk[4096];
      const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
      if (n <= 0) return;
      buffer.insert(buffer.end(), chunk, chunk + n);
      while (buffer.size() >= 4) {
        std::uint32_t size = 0;
        std::memcpy(&size, buffer.data(), 4);
        if (buffer.size() < 4 + size) break;
        const std::vector<std::uint8_t> message(buffer.begin(),
                                                buffer.begin() + std::ptrdiff_t(4 + size));
        buffer.erase(buffer.begin(), buffer.begin() + std::ptrdiff_t(4 + size));
        Result<const protocol::Envelope*> envelope = protocol::verify_envelope(message);
        if (!envelope) return;
        const std::uint32_t rid = (*envelope)->request_id();
        flatbuffers::FlatBufferBuilder b;
        switch ((*envelope)->message_type()) {
          case protocol::Message::Hello:
            send_all(fd, protocol::encode_envelope(
                             b, rid,
                             protocol::CreateWelcome(
                                 b, protocol::kProtocolMajor, protocol::kProtocolMinor,
                                 b.CreateString("scripted"), b.CreateString("0"), 60.0)));
            break;
          case protocol::Message::ListClips: {
            std::vector<flatbuffers::Offset<protocol::ClipInfo>> clips;
            if (with_clips_) {
              clips.push_back(protocol::CreateClipInfoDirect(b, "Scripted/wave", 1.0f, 3, 0.0f, 2));
            }
            send_all(fd,
                     protocol::encode_envelope(b, rid, protocol::CreateClipListDirect(b, &clips)));
            break;
          }
          case protocol::Message::Subscribe:
            send_all(fd, subscribed(rid));
            for (int k = 0; k < kFrames; ++k) send_all(fd, frame(k));
            break;
          case protocol::Message::Unsubscribe:
            send_all(fd, protocol::encode_envelope(b, rid, protocol::CreateUnsubscribed(b, 1)));
            break;
          default:
            return;
        }
      }
    }
  }

  bool with_clips_;
  int listen_fd_ = -1;
  std::uint16_t port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

TEST(Cli, WatchShowsTheJointThatMovesTheFloatsByNameAndTheTick) {
  ScriptedServer server;
  const CommandResult text =
      run("client watch Scripted/wave --server " + server.address() + " --count 5 --timeout 3");
  ASSERT_EQ(text.exit_code, 0);
  const std::vector<std::string> lines = lines_of(text.out);
  ASSERT_EQ(lines.size(), 5u) << text.out;
  // The first line has nothing to compare with and shows the first joint; later ones the Arm,
  // which turns 10° a frame while the Hand moves 1 cm and the Root not at all.
  EXPECT_EQ(lines[0],
            "Scripted/wave  seq 0  tick 100  clip 0.000 s  3 joints  Root t(0.000, 0.000, 0.000) "
            "r(0.000, 0.000, 0.000, 1.000)  floats Hand/weights/0=0.000 Hand/weights/1=1.000");
  EXPECT_EQ(lines[2],
            "Scripted/wave  seq 2  tick 102  clip 0.033 s  3 joints  Arm t(0.000, 0.000, 0.000) "
            "r(0.000, 0.000, 0.174, 0.985)  floats Hand/weights/0=0.200 Hand/weights/1=0.800");

  const CommandResult json = run("client watch Scripted/wave --server " + server.address() +
                                 " --count 5 --timeout 3 --json");
  ASSERT_EQ(json.exit_code, 0);
  const std::vector<std::string> json_lines = lines_of(json.out);
  ASSERT_EQ(json_lines.size(), 5u);
  const nlohmann::ordered_json third = nlohmann::ordered_json::parse(json_lines[2]);
  EXPECT_EQ(third["tick"].get<std::uint64_t>(), 102u);
  EXPECT_EQ(third["time_ns"].get<std::int64_t>(), 1'000'000'000 + 2 * 16'666'667);
  EXPECT_EQ(third["floats"].dump(), R"({"Hand/weights/0":0.2,"Hand/weights/1":0.8})");
  EXPECT_EQ(third["joints"][2]["translation"].dump(), "[0.02,0.5,0.0]");
}

// `client replay` prints a recording through the same printer as `client watch`: the same
// messages, recorded, replay to exactly the lines watching them printed, text and JSON.
TEST(Cli, ReplayOfAStreamPrintsWhatWatchingItPrinted) {
  const TempDir dir;
  const std::filesystem::path file = dir.path() / "scripted.inbtrec";
  {
    Result<record::RecordingWriter> writer = record::RecordingWriter::create(file);
    ASSERT_TRUE(writer.ok()) << writer.error().message;
    ASSERT_TRUE(writer->append(0, ScriptedServer::subscribed(1)).ok());
    for (int k = 0; k < ScriptedServer::kFrames; ++k) {
      ASSERT_TRUE(writer->append(k * 16'666'667, ScriptedServer::frame(k)).ok());
    }
    ASSERT_TRUE(writer->close().ok());
  }
  ScriptedServer server;
  for (const std::string json : {"", " --json"}) {
    const CommandResult watched =
        run("client watch Scripted/wave --timeout 3 --count 5 --server " + server.address() + json);
    ASSERT_EQ(watched.exit_code, 0);
    const CommandResult replayed = run("client replay " + file.string() + json);
    ASSERT_EQ(replayed.exit_code, 0);
    EXPECT_EQ(lines_of(watched.out).size(), 5u);
    EXPECT_EQ(replayed.out, watched.out);
  }
}

TEST(Cli, ListSaysWhenAServerHasNoClips) {
  ScriptedServer empty(/*with_clips=*/false);
  const CommandResult out = run("client list --server " + empty.address());
  EXPECT_EQ(out.exit_code, 0);
  EXPECT_EQ(out.out, "");
  const CommandResult both = run("client list --server " + empty.address(), true);
  EXPECT_EQ(both.out, "inbetween client: the server at " + empty.address() + " serves no clips\n");

  ScriptedServer one;
  EXPECT_EQ(run("client list --server " + one.address()).out, "Scripted/wave\t1\t3\t2\n");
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
