// The load generator against the real server, in-process on an ephemeral loopback port.
#include "inbetween/load/load_generator.h"

#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "inbetween/server/server.h"
#include "support/running_server.h"

namespace inbetween::load {
namespace {

using testing::RunningServer;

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
  // 12 subscriptions × 60 Hz × 1 s, give or take a tick per subscription at the window's edges.
  EXPECT_NEAR(double(report->frames_received), 720.0, 12.0 * 2);
  EXPECT_EQ(report->frames_expected, report->frames_received + report->dropped);
  EXPECT_EQ(report->dropped, 0u);  // a dozen subscriptions on loopback never fall behind
  EXPECT_GT(report->latency.p50_ms, 0.0);
  EXPECT_LE(report->latency.p50_ms, report->latency.p99_ms);
  EXPECT_LE(report->latency.p99_ms, report->latency.max_ms);
  EXPECT_LT(report->latency.max_ms, 1000.0);
  // Every frame carries 58 joints of 40 bytes, so at least 12 × 60 × 2320 bytes per second.
  EXPECT_GT(report->bytes_per_second, 12 * 60 * 2320.0 * 0.9);
  EXPECT_TRUE(report->server.present);
  EXPECT_GT(report->server.tick_time_max_us, 0.0);

  const nlohmann::json j = nlohmann::json::parse(to_json(*report));
  for (const char* key : {"subscriptions", "frames_expected", "frames_received", "dropped",
                          "latency_ms", "bytes_per_second"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["latency_ms"]["p99"].get<double>(), report->latency.p99_ms);
  EXPECT_EQ(j["subscriptions"].get<int>(), 12);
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
}

}  // namespace
}  // namespace inbetween::load
