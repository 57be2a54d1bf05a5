// The load generator against the real server, in-process on an ephemeral loopback port, and
// against a scripted fake server that skips ticks, which only the clock can see.
#include "inbetween/load/load_generator.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <nlohmann/json.hpp>
#include <thread>

#include "inbetween/protocol/wire.h"
#include "inbetween/server/server.h"
#include "support/loopback_listener.h"
#include "support/run_command.h"
#include "support/running_server.h"

namespace inbetween::load {
namespace {

using testing::listen_on_loopback;
using testing::LoopbackListener;
using testing::RunningServer;
using namespace std::chrono_literals;
namespace proto = inbetween::protocol;

std::int64_t monotonic_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// A server that announces 100 Hz but sends a frame only every other tick, as a server that falls
// behind and skips every second tick does: the sequence numbers have no gaps, and its Pong says
// one more tick skipped per frame sent (from 1000 skipped before the run). One connection, on
// its own thread, until the client closes it or 10 s pass.
class SkippingServer {
 public:
  static constexpr double kTickHz = 100.0;
  static constexpr std::uint64_t kSkippedBefore = 1000;

  SkippingServer() {
    const LoopbackListener listener = listen_on_loopback();
    listen_fd_ = listener.fd;
    port_ = listener.port;
    thread_ = std::thread([this] { serve(); });
  }
  ~SkippingServer() {
    thread_.join();
    ::close(listen_fd_);
  }
  std::uint16_t port() const { return port_; }

 private:
  void send(int fd, std::span<const std::uint8_t> bytes) {
    for (std::size_t sent = 0; sent < bytes.size();) {
      const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return;
      sent += std::size_t(n);
    }
  }

  // Answers every whole message in buffer; false when the client said something unexpected.
  bool answer(int fd, std::vector<std::uint8_t>& buffer) {
    while (buffer.size() >= proto::kSizePrefixBytes) {
      std::uint32_t size = 0;
      std::memcpy(&size, buffer.data(), sizeof size);
      if (buffer.size() < proto::kSizePrefixBytes + size) return true;
      const std::vector<std::uint8_t> message(buffer.begin(),
                                              buffer.begin() + std::ptrdiff_t(4 + size));
      buffer.erase(buffer.begin(), buffer.begin() + std::ptrdiff_t(4 + size));
      Result<const proto::Envelope*> envelope = proto::verify_envelope(message);
      if (!envelope) return false;
      const std::uint32_t rid = (*envelope)->request_id();
      flatbuffers::FlatBufferBuilder b;
      switch ((*envelope)->message_type()) {
        case proto::Message::Hello:
          proto::finish_envelope(
              b, rid,
              proto::CreateWelcome(b, proto::kProtocolMajor, proto::kProtocolMinor,
                                   b.CreateString("fake"), b.CreateString("0"), kTickHz));
          break;
        case proto::Message::Subscribe: {
          const std::uint32_t id = std::uint32_t(sequences_.size() + 1);
          sequences_.push_back(0);
          proto::SubscribedBuilder subscribed(b);
          subscribed.add_subscription_id(id);
          subscribed.add_send_hz(kTickHz);
          proto::finish_envelope(b, rid, subscribed.Finish());
          break;
        }
        case proto::Message::Ping: {
          const auto stats =
              proto::CreateServerStats(b, 1.0, tick_, kSkippedBefore + skipped_, 10.f, 20.f, 30.f);
          proto::finish_envelope(b, rid, proto::CreatePong(b, 0, monotonic_ns(), tick_, stats));
          break;
        }
        default:
          return false;
      }
      send(fd, b.GetBufferSpan());
    }
    return true;
  }

  void serve() {
    pollfd listening{listen_fd_, POLLIN, 0};
    if (::poll(&listening, 1, 5000) <= 0) return;
    const int fd = ::accept(listen_fd_, nullptr, nullptr);
    if (fd < 0) return;
    const auto end = std::chrono::steady_clock::now() + 10s;
    const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(2.0 / kTickHz));
    auto next_frame = std::chrono::steady_clock::now();
    std::vector<std::uint8_t> buffer;
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 1) > 0) {
        std::uint8_t chunk[4096];
        const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
        if (n <= 0) break;  // the client is done
        buffer.insert(buffer.end(), chunk, chunk + n);
        if (!answer(fd, buffer)) break;
      }
      // Two ticks pass per frame, and one of them is skipped; a late frame goes out at once, so
      // the rate holds on a busy machine.
      if (!sequences_.empty() && std::chrono::steady_clock::now() >= next_frame) {
        next_frame += period;
        tick_ += 2;
        ++skipped_;
        for (std::size_t k = 0; k < sequences_.size(); ++k) {
          flatbuffers::FlatBufferBuilder b;
          proto::finish_envelope(b, 0,
                                 proto::CreatePoseFrame(b, std::uint32_t(k + 1), sequences_[k]++,
                                                        tick_, monotonic_ns(), 0.0));
          send(fd, b.GetBufferSpan());
        }
      }
    }
    ::close(fd);
  }

  int listen_fd_ = -1;
  std::uint16_t port_ = 0;
  std::thread thread_;
  std::vector<std::uint64_t> sequences_;  // per subscription id − 1
  std::uint64_t tick_ = 0;
  std::uint64_t skipped_ = 0;
};

// Pong stats come from the last completed window: make one complete within a short run.
server::ServerConfig short_stats_window() {
  server::ServerConfig config = RunningServer::on_port();
  config.stats_interval = std::chrono::milliseconds(500);
  return config;
}

TEST(LoadGenerator, CountsEveryFrameOfEverySubscription) {
  RunningServer server(short_stats_window());
  LoadOptions options;
  options.port = server.port();
  options.connections = 3;
  options.subscriptions_per_connection = 4;
  options.clips = {"DemoRig/walk", "DemoRig/wave"};
  options.seconds = 1.0;
  options.warmup_s = 0.3;
  Result<LoadReport> report = run_load(options);
  ASSERT_TRUE(report.ok()) << report.error().message;
  EXPECT_EQ(report->subscriptions, 12);
  EXPECT_EQ(report->connections, 3);
  EXPECT_EQ(report->tick_hz, 60.0);
  // 12 subscriptions × 60 Hz × 1 s, give or take a tick per subscription at the window's edges,
  // less 12 frames for every tick the server skipped: on a busy machine it can fall behind.
  ASSERT_TRUE(report->server.present);
  const double skipped = double(report->server.ticks_skipped_during_run);
  EXPECT_NEAR(double(report->frames_received) + 12.0 * skipped, 720.0, 12.0 * 2);
  EXPECT_EQ(report->frames_expected, report->frames_received + report->dropped);
  EXPECT_EQ(report->dropped, 0u);  // a dozen subscriptions on loopback never fall behind
  // The clock expects every tick's frames whatever the server did, and what it misses is what
  // the skipped ticks took.
  EXPECT_NEAR(double(report->frames_expected_by_clock), 720.0, 12.0 * 2);
  EXPECT_NEAR(double(report->missing), 12.0 * skipped, 12.0 * 2);
  EXPECT_GT(report->latency.p50_ms, 0.0);
  EXPECT_LE(report->latency.p50_ms, report->latency.p99_ms);
  EXPECT_LE(report->latency.p99_ms, report->latency.max_ms);
  EXPECT_LT(report->latency.max_ms, 1000.0);
  // Every frame carries 58 joints of 40 bytes: at least 2320 bytes per frame received.
  EXPECT_GT(report->bytes_per_second, double(report->frames_received) * 2320.0 / report->seconds);
  EXPECT_TRUE(report->server.present);
  EXPECT_GT(report->server.tick_time_max_us, 0.0);

  const nlohmann::json j = nlohmann::json::parse(to_json(*report));
  for (const char* key : {"subscriptions", "frames_expected", "frames_received", "dropped",
                          "latency_ms", "bytes_per_second"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["latency_ms"]["p99"].get<double>(), report->latency.p99_ms);
  EXPECT_EQ(j["subscriptions"].get<int>(), 12);
  EXPECT_EQ(j["frames_expected_by_clock"].get<std::uint64_t>(), report->frames_expected_by_clock);
  EXPECT_EQ(j["missing"].get<std::uint64_t>(), report->missing);
  EXPECT_EQ(j["interrupted"].get<bool>(), false);
  EXPECT_EQ(j["server"]["ticks_skipped_during_run"].get<std::uint64_t>(),
            report->server.ticks_skipped_during_run);
}

// Receiving on three threads (five connections spread over them) counts the same: every frame of
// every subscription, none dropped, one consistent report; over TCP and WebSocket alike.
TEST(LoadGenerator, CountsEveryFrameOnThreeReceivingThreads) {
  server::ServerConfig config = short_stats_window();
  config.http = true;
  config.http_port = 0;
  RunningServer server(config);
  ASSERT_NE(server.http_port(), 0);
  for (const bool websocket : {false, true}) {
    LoadOptions options;
    options.port = websocket ? server.http_port() : server.port();
    if (websocket) options.websocket_path = "/ws";
    options.connections = 5;
    options.subscriptions_per_connection = 2;
    options.threads = 3;
    options.clips = {"DemoRig/walk", "DemoRig/wave"};
    options.seconds = 1.0;
    options.warmup_s = 0.3;
    Result<LoadReport> report = run_load(options);
    ASSERT_TRUE(report.ok()) << report.error().message;
    EXPECT_EQ(report->subscriptions, 10);
    ASSERT_TRUE(report->server.present);
    const double skipped = double(report->server.ticks_skipped_during_run);
    // 10 subscriptions × 60 Hz × 1 s, give or take a tick each at the window's edges.
    EXPECT_NEAR(double(report->frames_received) + 10.0 * skipped, 600.0, 10.0 * 2)
        << (websocket ? "WebSocket" : "TCP");
    EXPECT_EQ(report->frames_expected, report->frames_received + report->dropped);
    EXPECT_EQ(report->dropped, 0u);
    EXPECT_NEAR(double(report->missing), 10.0 * skipped, 10.0 * 2);
    EXPECT_GT(report->latency.p50_ms, 0.0);
    EXPECT_LE(report->latency.p99_ms, report->latency.max_ms);
    EXPECT_LT(report->latency.max_ms, 1000.0);
    EXPECT_GT(report->bytes_per_second, double(report->frames_received) * 2320.0 / report->seconds);
  }
}

// The same fleet over the viewer port's WebSocket: every frame arrives, none dropped, and each
// costs its WebSocket header (4 bytes for a 58-joint frame, as the TCP prefix).
TEST(LoadGenerator, CountsEveryFrameOverWebSocket) {
  server::ServerConfig config = short_stats_window();
  config.http = true;
  config.http_port = 0;
  RunningServer server(config);
  ASSERT_NE(server.http_port(), 0);
  LoadOptions options;
  options.port = server.http_port();
  options.websocket_path = "/ws";
  options.connections = 3;
  options.subscriptions_per_connection = 4;
  options.clips = {"DemoRig/walk", "DemoRig/wave"};
  options.seconds = 1.0;
  options.warmup_s = 0.3;
  Result<LoadReport> report = run_load(options);
  ASSERT_TRUE(report.ok()) << report.error().message;
  EXPECT_EQ(report->subscriptions, 12);
  const double skipped = double(report->server.ticks_skipped_during_run);
  EXPECT_NEAR(double(report->frames_received) + 12.0 * skipped, 720.0, 12.0 * 2);
  EXPECT_EQ(report->frames_expected, report->frames_received + report->dropped);
  EXPECT_EQ(report->dropped, 0u);
  EXPECT_GT(report->bytes_per_second, double(report->frames_received) * 2320.0 / report->seconds);
}

TEST(LoadGenerator, AWebSocketPathWithoutAWebSocketIsAClearError) {
  server::ServerConfig config = RunningServer::on_port();
  config.http = true;
  config.http_port = 0;
  RunningServer server(config);
  LoadOptions options;
  options.port = server.http_port();
  options.websocket_path = "/not-ws";
  options.seconds = 0.2;
  Result<LoadReport> report = run_load(options);
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.error().message.find("no WebSocket at 127.0.0.1:"), std::string::npos)
      << report.error().message;
  EXPECT_NE(report.error().message.find("404"), std::string::npos) << report.error().message;
}

TEST(LoadGenerator, SkippedTicksShowAsMissingFramesAndThisRunsSkips) {
  SkippingServer server;
  LoadOptions options;
  options.port = server.port();
  options.subscriptions_per_connection = 2;
  options.clips = {"Fake/clip"};
  options.seconds = 1.0;
  options.warmup_s = 0.2;
  Result<LoadReport> report = run_load(options);
  ASSERT_TRUE(report.ok()) << report.error().message;
  // Every frame sent arrived and no sequence number was skipped: the sequence count sees nothing.
  EXPECT_EQ(report->dropped, 0u);
  EXPECT_EQ(report->frames_expected, report->frames_received);
  // 2 subscriptions × 100 Hz × 1 s should have come (less the ticks before each one's first
  // frame, a few on a busy machine); half of that did.
  EXPECT_NEAR(double(report->frames_expected_by_clock), 200.0, 2 * 5.0);
  EXPECT_NEAR(double(report->frames_received), 100.0, 2 * 5.0);
  EXPECT_EQ(report->missing, report->frames_expected_by_clock - report->frames_received);
  EXPECT_NEAR(double(report->missing), double(report->frames_expected_by_clock) / 2, 2 * 5.0);
  // The server's count grew by about 50 ticks while measuring, whatever it was before.
  ASSERT_TRUE(report->server.present);
  EXPECT_GE(report->server.ticks_skipped, SkippingServer::kSkippedBefore);
  EXPECT_NEAR(double(report->server.ticks_skipped_during_run), 50.0, 5.0);
  const std::string text = to_text(*report);
  EXPECT_NE(text.find("by the clock: " + std::to_string(report->frames_expected_by_clock) +
                      " expected, " + std::to_string(report->missing) + " missing"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("skipped " + std::to_string(report->server.ticks_skipped_during_run) +
                      " ticks (since it started"),
            std::string::npos)
      << text;
}

TEST(LoadGenerator, AStopRequestEndsTheRunWithAReportOfWhatItMeasured) {
  RunningServer server(short_stats_window());
  std::atomic<bool> stop{false};
  LoadOptions options;
  options.port = server.port();
  options.subscriptions_per_connection = 3;
  options.clips = {"DemoRig/walk"};
  options.seconds = 30.0;
  options.warmup_s = 0.2;
  options.stop = &stop;
  const auto started = std::chrono::steady_clock::now();
  std::thread stopper([&] {
    std::this_thread::sleep_for(1200ms);
    stop = true;
  });
  Result<LoadReport> report = run_load(options);
  const auto took = std::chrono::steady_clock::now() - started;
  stopper.join();
  ASSERT_TRUE(report.ok()) << report.error().message;
  EXPECT_LT(took, 5s);
  EXPECT_TRUE(report->interrupted);
  EXPECT_GT(report->seconds, 0.5);
  EXPECT_LT(report->seconds, 2.0);
  EXPECT_GT(report->frames_received, 0u);
  EXPECT_NEAR(double(report->frames_expected_by_clock), 3 * 60.0 * report->seconds, 3 * 2.0);
  EXPECT_TRUE(report->server.present);
  EXPECT_NE(to_text(*report).find("(interrupted)"), std::string::npos);
}

// `inbetween load` on SIGINT stops measuring and still prints its summary, with exit status 0.
TEST(LoadCommand, SigintPrintsTheSummaryOfTheRunSoFar) {
  RunningServer server(short_stats_window());
  const std::string tool = std::string(INBETWEEN_BINARY_DIR) + "/tools/inbetween";
  const auto started = std::chrono::steady_clock::now();
  // --foreground: without it, timeout signals the tool and then its whole process group, and
  // two SIGINTs are a user's "Ctrl-C twice", which ends the tool at once by design.
  const testing::CommandResult result = testing::run_command(
      "timeout --foreground --preserve-status -s INT 1.5 '" + tool + "' load --server " + server.address() +
      " --clips DemoRig/walk --subscriptions-per-connection 2 --seconds 30 --warmup 0.2 --json"
      " 2>/dev/null");
  EXPECT_LT(std::chrono::steady_clock::now() - started, 10s);
  ASSERT_EQ(result.exit_code, 0) << result.out;
  const nlohmann::json j = nlohmann::json::parse(result.out);
  EXPECT_EQ(j["interrupted"].get<bool>(), true);
  EXPECT_EQ(j["subscriptions"].get<int>(), 2);
  EXPECT_GT(j["frames_received"].get<std::uint64_t>(), 0u);
  EXPECT_LT(j["seconds"].get<double>(), 2.0);
}

TEST(LoadGenerator, EveryListedClipWhenNoneAreNamed) {
  RunningServer server(short_stats_window());
  LoadOptions options;
  options.port = server.port();
  options.subscriptions_per_connection = 3;
  options.seconds = 0.3;
  options.warmup_s = 0.1;
  Result<LoadReport> report = run_load(options);
  ASSERT_TRUE(report.ok()) << report.error().message;
  EXPECT_EQ(report->subscriptions, 3);
  EXPECT_GT(report->frames_received, 0u);
}

TEST(LoadGenerator, UnknownClipIsAClearError) {
  RunningServer server(short_stats_window());
  LoadOptions options;
  options.port = server.port();
  options.clips = {"DemoRig/nope"};
  options.seconds = 0.2;
  Result<LoadReport> report = run_load(options);
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.error().message.find("UnknownClip"), std::string::npos)
      << report.error().message;
}

TEST(LoadGenerator, RefusedConnectionIsAClearError) {
  std::uint16_t port = 0;
  {
    RunningServer server;  // a port that was just free: nothing listens on it afterwards
    port = server.port();
  }
  LoadOptions options;
  options.port = port;
  options.seconds = 0.2;
  options.connect_timeout_s = 2.0;
  Result<LoadReport> report = run_load(options);
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.error().message.find("cannot connect"), std::string::npos)
      << report.error().message;
}

TEST(LoadGenerator, BadOptionsAreRefused) {
  LoadOptions options;
  options.connections = 0;
  EXPECT_FALSE(run_load(options).ok());
  options.connections = 1;
  options.seconds = 0.0;
  EXPECT_FALSE(run_load(options).ok());
  options.seconds = 1.0;
  options.threads = 0;
  Result<LoadReport> refused = run_load(options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("--threads"), std::string::npos);
}

}  // namespace
}  // namespace inbetween::load
