// Test support for everything that talks to a live server: an in-process server on an ephemeral
// loopback port (its own thread, stopped and joined at the end), a log capture, a hand-built
// asset with every kind of channel, raw sockets with deadlines for byte-level abuse, and a
// comparison of frames against the reference evaluator. Shared by tests/server and tests/clients.
#pragma once

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "inbetween/client/client.h"
#include "inbetween/pose.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/reference_evaluator.h"
#include "inbetween/server/server.h"
#include "support/temp_dir.h"

namespace inbetween::testing {

using namespace std::chrono_literals;

// A rig of four joints (root → spine → arm, root → tail) with a clip "move" that drives every
// channel kind: linear translation, SLERP rotation (keys 170° apart), cubic rotation, step scale,
// two morph weights and a named float property; and a clip "still" with a single key per track.
// Key values are chosen by hand; `variant` shifts them so two versions of a file differ.
inline Asset make_test_asset(const std::string& name = "Rig", float variant = 0.0f,
                             bool extra_joint = false) {
  std::vector<std::string> names = {"root", "spine", "arm", "tail"};
  std::vector<std::int32_t> parents = {kNoParent, 0, 1, 0};
  std::vector<Transform> rest(4);
  rest[1].translation = glm::vec3(0.0f, 1.0f, 0.0f);
  rest[2].translation = glm::vec3(0.5f, 0.25f, 0.0f);
  rest[3].translation = glm::vec3(0.0f, -0.5f, -0.25f);
  if (extra_joint) {
    names.push_back("hand");
    parents.push_back(2);
    rest.push_back(Transform{glm::vec3(0.3f, 0.0f, 0.0f), glm::quat(1, 0, 0, 0), glm::vec3(1)});
  }
  Result<Skeleton> skeleton = Skeleton::make(names, parents, rest);
  EXPECT_TRUE(skeleton.ok()) << skeleton.error().message;

  const std::vector<float> times = {0.0f, 0.5f, 1.25f, 2.0f};
  const std::vector<glm::vec3> positions = {glm::vec3(0, 0, 0), glm::vec3(1 + variant, 0.5f, 0),
                                            glm::vec3(2, 0.25f, -1), glm::vec3(3, 0, variant)};
  const float half = 85.0f * 3.14159265f / 180.0f;  // 170° rotations about Y, as half angles
  const std::vector<glm::quat> rotations = {
      glm::quat(1, 0, 0, 0), glm::quat(std::cos(half), 0, std::sin(half), 0),
      glm::quat(std::cos(half + variant), std::sin(half + variant), 0, 0), glm::quat(1, 0, 0, 0)};
  const std::vector<glm::vec3> scales = {glm::vec3(1), glm::vec3(2), glm::vec3(0.5f),
                                         glm::vec3(1 + variant)};
  const std::vector<float> weights = {0, 1, 1, 0.25f, 0.5f, 0.5f, 0, 1};  // 2 targets × 4 keys
  const std::vector<float> property = {0, 10, -5, 2 + variant};

  std::vector<Channel> move;
  auto add = [&move](std::int32_t joint, TargetPath path, Result<Track> track,
                     std::string property_name = {}) {
    EXPECT_TRUE(track.ok()) << track.error().message;
    Channel channel;
    channel.target = {joint, path, std::move(property_name)};
    channel.track = std::move(*track);
    move.push_back(std::move(channel));
  };
  add(0, TargetPath::kTranslation, make_track<glm::vec3>(Interpolation::kLinear, times, positions));
  add(2, TargetPath::kRotation, make_track<glm::quat>(Interpolation::kLinear, times, rotations));
  add(1, TargetPath::kRotation,
      Track::make_catmull_rom(ValueType::kQuat, times, flatten(std::span(rotations)),
                              EndTangents::kZero));
  add(3, TargetPath::kScale, make_track<glm::vec3>(Interpolation::kStep, times, scales));
  add(1, TargetPath::kWeights,
      Track::make(ValueType::kFloat, Interpolation::kLinear, times, weights, 2));
  add(3, TargetPath::kProperty,
      Track::make(ValueType::kFloat, Interpolation::kLinear, times, property), "material.glow");

  std::vector<Channel> still;
  {
    const std::vector<float> one_time = {0.0f};
    Channel channel;
    channel.target = {0, TargetPath::kTranslation, {}};
    Result<Track> track = make_track<glm::vec3>(Interpolation::kLinear, one_time,
                                                std::vector<glm::vec3>{glm::vec3(0, 2, 0)});
    EXPECT_TRUE(track.ok());
    channel.track = std::move(*track);
    still.push_back(std::move(channel));
  }

  Asset asset;
  asset.name = name;
  asset.skeleton = std::move(*skeleton);
  const std::size_t joints = asset.skeleton.joint_count();
  Result<Clip> move_clip = Clip::make("move", std::move(move), joints);
  EXPECT_TRUE(move_clip.ok()) << move_clip.error().message;
  Result<Clip> still_clip = Clip::make("still", std::move(still), joints);
  EXPECT_TRUE(still_clip.ok()) << still_clip.error().message;
  asset.clips.push_back(std::move(*move_clip));
  asset.clips.push_back(std::move(*still_clip));
  return asset;
}

// The test asset without its property channel, which core glTF cannot express: what a glTF file
// written from it holds.
inline Asset exportable_asset(const std::string& name, float variant = 0.0f,
                              bool extra_joint = false) {
  Asset asset = make_test_asset(name, variant, extra_joint);
  for (Clip& clip : asset.clips) {
    std::vector<Channel> channels;
    for (const Channel& c : clip.channels()) {
      if (c.target.path != TargetPath::kProperty) channels.push_back(c);
    }
    Result<Clip> rebuilt =
        Clip::make(clip.name(), std::move(channels), asset.skeleton.joint_count());
    EXPECT_TRUE(rebuilt.ok());
    clip = std::move(*rebuilt);
  }
  return asset;
}

// A library holding the given assets as built-in sources.
inline server::ClipLibrary library_of(std::vector<Asset> assets) {
  server::ClipLibrary library;
  for (Asset& asset : assets) {
    Result<std::shared_ptr<const server::LibraryFile>> file =
        server::build_library_file(std::move(asset), {}, {});
    EXPECT_TRUE(file.ok()) << file.error().message;
    std::vector<std::string> problems;
    (void)library.replace(std::move(*file), problems);
    EXPECT_TRUE(problems.empty());
  }
  return library;
}

// Captures the server's log lines.
class LogCapture {
 public:
  LogCapture()
      : sink_(std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(4096)),
        logger_(std::make_shared<spdlog::logger>("test-server", sink_)) {
    logger_->set_level(spdlog::level::debug);
  }
  std::shared_ptr<spdlog::logger> logger() const { return logger_; }
  bool contains(const std::string& text) const {
    for (const std::string& line : sink_->last_formatted()) {
      if (line.find(text) != std::string::npos) return true;
    }
    return false;
  }
  std::string all() const {
    std::string text;
    for (const std::string& line : sink_->last_formatted()) text += line;
    return text;
  }

 private:
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> sink_;
  std::shared_ptr<spdlog::logger> logger_;
};

// Settings that keep tests fast: a quick tick and short timeouts.
inline server::ServerConfig test_config() {
  server::ServerConfig config;
  config.host = "127.0.0.1";
  config.port = 0;
  config.tick_hz = 100.0;
  config.idle_timeout = 2s;
  config.handshake_timeout = 2s;
  config.linger_timeout = 500ms;
  config.stats_interval = 500ms;
  return config;
}

// The real server on an ephemeral loopback port, running on its own thread.
class TestServer {
 public:
  explicit TestServer(server::ClipLibrary library, server::ServerConfig config = test_config())
      : tick_hz_(config.tick_hz) {
    config.logger = log_.logger();
    Result<std::unique_ptr<server::Server>> created =
        server::Server::create(std::move(config), std::move(library));
    if (!created) {
      ADD_FAILURE() << created.error().message;
      return;
    }
    server_ = std::move(*created);
    thread_ = std::thread([this] { server_->run(); });
  }
  ~TestServer() { stop(); }

  void stop() {
    if (server_ && thread_.joinable()) {
      server_->stop();
      thread_.join();
    }
  }

  bool ok() const { return server_ != nullptr; }
  server::Server& server() { return *server_; }
  std::uint16_t port() const { return server_->port(); }
  std::string address() const { return "127.0.0.1:" + std::to_string(port()); }
  double tick_hz() const { return tick_hz_; }
  const LogCapture& log() const { return log_; }

  client::Client connect(const std::string& name = "test-client") const {
    client::ClientOptions options;
    options.client_name = name;
    options.connect_timeout = 3s;
    options.request_timeout = 3s;
    Result<client::Client> connected = client::Client::connect(address(), options);
    if (!connected) throw std::runtime_error(connected.error().message);
    return std::move(*connected);
  }

  // Waits (at most timeout) until pred(snapshot) holds.
  template <class Pred>
  bool wait_for(Pred pred, std::chrono::milliseconds timeout = 3s) const {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      if (pred(server_->snapshot())) return true;
      std::this_thread::sleep_for(5ms);
    }
    return pred(server_->snapshot());
  }

 private:
  LogCapture log_;
  double tick_hz_;
  std::unique_ptr<server::Server> server_;
  std::thread thread_;
};

// A plain blocking socket with a deadline on every receive, for byte-level tests (partial
// messages, garbage, resets) and for playing a client built on other generated code.
class RawSocket {
 public:
  // source: the local address to connect from, another loopback address ("127.0.0.2") to play a
  // second peer (the server's per-address limits); empty for the system's choice.
  explicit RawSocket(std::uint16_t port, int receive_buffer_bytes = 0,
                     const char* source = nullptr) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    if (receive_buffer_bytes > 0) {
      ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer_bytes, sizeof receive_buffer_bytes);
    }
    if (source != nullptr) {
      sockaddr_in local{};
      local.sin_family = AF_INET;
      ::inet_pton(AF_INET, source, &local.sin_addr);
      if (::bind(fd_, reinterpret_cast<sockaddr*>(&local), sizeof local) != 0) return;
    }
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(port);
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  }
  ~RawSocket() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;

  bool connected() const { return connected_; }
  bool send(std::span<const std::uint8_t> bytes) {
    std::size_t sent = 0;
    while (sent < bytes.size()) {
      const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return false;
      sent += std::size_t(n);
    }
    return true;
  }
  bool send(const flatbuffers::FlatBufferBuilder& builder) { return send(builder.GetBufferSpan()); }

  // Receives exactly n bytes, or fewer when the peer closes or the deadline passes.
  std::vector<std::uint8_t> receive_exactly(std::size_t n, std::chrono::milliseconds timeout) {
    std::vector<std::uint8_t> out;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (out.size() < n) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) break;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, int(left.count())) <= 0) break;
      std::uint8_t buffer[65536];
      const ssize_t got = ::recv(fd_, buffer, std::min(sizeof buffer, n - out.size()), 0);
      if (got <= 0) {
        closed_by_peer_ = true;
        break;
      }
      out.insert(out.end(), buffer, buffer + got);
    }
    return out;
  }

  // The next whole message (prefix included), or empty on timeout or close.
  std::vector<std::uint8_t> receive_message(std::chrono::milliseconds timeout = 3s) {
    std::vector<std::uint8_t> prefix = receive_exactly(4, timeout);
    if (prefix.size() < 4) return {};
    std::uint32_t size = 0;
    std::memcpy(&size, prefix.data(), 4);
    std::vector<std::uint8_t> body = receive_exactly(size, timeout);
    if (body.size() < size) return {};
    prefix.insert(prefix.end(), body.begin(), body.end());
    return prefix;
  }

  // True once the peer closed (receive returned 0 or a reset) within timeout.
  bool closed_by_peer(std::chrono::milliseconds timeout = 3s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!closed_by_peer_ && std::chrono::steady_clock::now() < deadline) {
      (void)receive_exactly(1 << 16, 50ms);
    }
    return closed_by_peer_;
  }

  // Closes with a reset (SO_LINGER 0) instead of an orderly FIN.
  void reset() {
    linger l{1, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_LINGER, &l, sizeof l);
    ::close(fd_);
    fd_ = -1;
  }

 private:
  int fd_ = -1;
  bool connected_ = false;
  bool closed_by_peer_ = false;
};

// Builders for raw requests.
inline flatbuffers::FlatBufferBuilder hello_message(std::uint16_t major = protocol::kProtocolMajor,
                                                    std::uint16_t minor = protocol::kProtocolMinor,
                                                    std::uint32_t rid = 1) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, rid,
                            protocol::CreateHello(b, major, minor, b.CreateString("raw-test")));
  return b;
}

// Verifies a raw message with the current schema (fails the test when it does not verify).
inline const protocol::Envelope* envelope_of(const std::vector<std::uint8_t>& message) {
  Result<const protocol::Envelope*> envelope = protocol::verify_envelope(message);
  if (!envelope) {
    ADD_FAILURE() << "bad message from the server: " << envelope.error().message;
    return nullptr;
  }
  return *envelope;
}

// The demo library and the hand-built test rig ("Rig/move", "Rig/still") in one library.
inline server::ClipLibrary demo_and_rig() {
  server::ClipLibrary library = server::ClipLibrary::demo();
  auto file = server::build_library_file(make_test_asset("Rig"), {}, {});
  EXPECT_TRUE(file.ok());
  std::vector<std::string> problems;
  (void)library.replace(std::move(*file), problems);
  return library;
}

// Tolerances of the batch evaluator against the reference (runtime/include/inbetween/batch).
inline constexpr float kPositionTolerance = 1e-5f;
inline constexpr float kRotationTolerance = 5e-5f;

// The reference pose of a clip at a frame's clip time.
inline Pose reference_pose(const Clip& clip, const Skeleton& skeleton, double clip_time_s) {
  Pose pose;
  reference::sample_clip(clip, skeleton, clip_time_s, LoopMode::kClamp, pose);
  return pose;
}

// Checks a local-space frame's joints against a pose (one transform per skeleton joint).
inline void expect_local_pose_near(const client::Frame& frame, const Pose& pose) {
  const client::SubscriptionInfo& sub = *frame.subscription;
  ASSERT_EQ(frame.local.size(), sub.joints.size());
  for (std::size_t k = 0; k < sub.joints.size(); ++k) {
    const Transform& got = frame.local[k];
    const Transform& want = pose.local[sub.joints[k]];
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(got.translation[c], want.translation[c], kPositionTolerance)
          << "joint " << sub.joints[k] << " at t=" << frame.clip_time_s;
      EXPECT_NEAR(got.scale[c], want.scale[c], kPositionTolerance)
          << "joint " << sub.joints[k] << " at t=" << frame.clip_time_s;
    }
    for (int c = 0; c < 4; ++c) {
      EXPECT_NEAR(got.rotation[c], want.rotation[c], kRotationTolerance)
          << "joint " << sub.joints[k] << " at t=" << frame.clip_time_s;
    }
  }
}

// Checks a local-space frame against the reference evaluator at the frame's clip time.
inline void expect_frame_matches_reference(const client::Frame& frame, const Clip& clip,
                                           const Skeleton& skeleton) {
  const Pose pose = reference_pose(clip, skeleton, frame.clip_time_s);
  expect_local_pose_near(frame, pose);
  ASSERT_EQ(frame.floats.size(), pose.floats.size());
  for (std::size_t i = 0; i < pose.floats.size(); ++i) {
    EXPECT_NEAR(frame.floats[i], pose.floats[i], kPositionTolerance) << "float " << i;
  }
}

// The next frame, failing the test on error.
inline std::optional<client::Frame> next_frame(client::Client& c,
                                               std::chrono::milliseconds timeout = 3s) {
  Result<client::Frame> frame = c.next_frame(timeout);
  if (!frame) {
    ADD_FAILURE() << frame.error().message;
    return std::nullopt;
  }
  return std::move(*frame);
}

}  // namespace inbetween::testing
