// ReconnectingClient against a real server that is stopped and started again on the same port.
#include "inbetween/client/reconnecting_client.h"

#include <cmath>
#include <thread>

#include <gtest/gtest.h>

#include "inbetween/server/server.h"
#include "support/running_server.h"

namespace inbetween::client {
namespace {

using testing::RunningServer;

TEST(ReconnectingClient, ResubscribesAfterTheServerRestartsAndKeepsHandles) {
  auto server = std::make_unique<RunningServer>();
  const std::uint16_t port = server->port();
  ASSERT_NE(port, 0);
  ReconnectOptions options;
  options.client.connect_timeout = Duration(1000);
  Result<ReconnectingClient> connected = ReconnectingClient::connect({"127.0.0.1", port}, options);
  ASSERT_TRUE(connected.ok()) << connected.error().message;
  ReconnectingClient client = std::move(*connected);
  SubscribeOptions walk;
  walk.clip = "DemoRig/walk";
  SubscribeOptions wave;
  wave.clip = "DemoRig/wave";
  Result<std::uint32_t> walk_handle = client.subscribe(walk);
  Result<std::uint32_t> wave_handle = client.subscribe(wave);
  ASSERT_TRUE(walk_handle.ok() && wave_handle.ok());

  double last_walk_time = -1.0;
  for (int n = 0; n < 20; ++n) {
    Result<HandleFrame> f = client.next_frame(Duration(2000));
    ASSERT_TRUE(f.ok()) << f.error().message;
    EXPECT_TRUE(f->handle == *walk_handle || f->handle == *wave_handle);
    if (f->handle == *walk_handle) last_walk_time = f->frame.clip_time_s;
  }
  ASSERT_GE(last_walk_time, 0.0);

  // The server goes away and comes back on the same port a little later.
  server.reset();
  std::thread restart([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    server = std::make_unique<RunningServer>(RunningServer::on_port(port));
  });
  bool saw_walk = false, saw_wave = false;
  double resumed_walk_time = -1.0;
  for (int n = 0; n < 20 && !(saw_walk && saw_wave); ++n) {
    Result<HandleFrame> f = client.next_frame(Duration(5000));
    ASSERT_TRUE(f.ok()) << f.error().message;
    if (f->handle == *walk_handle && !saw_walk) resumed_walk_time = f->frame.clip_time_s;
    saw_walk |= f->handle == *walk_handle;
    saw_wave |= f->handle == *wave_handle;
  }
  restart.join();
  EXPECT_TRUE(saw_walk && saw_wave);
  EXPECT_EQ(client.reconnects(), 1u);
  // Resumed where it stopped (the last frames before the stop may not have been read: within a
  // few ticks of a 1 s loop), not from clip time 0 of a fresh subscription.
  const double gap = std::fmod(resumed_walk_time - last_walk_time + 1.0, 1.0);
  EXPECT_LT(gap, 0.2) << "last " << last_walk_time << " resumed " << resumed_walk_time;
}

TEST(ReconnectingClient, GivesUpWithAClearErrorWhenTheServerStaysAway) {
  auto server = std::make_unique<RunningServer>();
  const std::uint16_t port = server->port();
  ReconnectOptions options;
  options.client.connect_timeout = Duration(500);
  options.max_attempts = 3;
  options.initial_backoff = Duration(10);
  Result<ReconnectingClient> connected = ReconnectingClient::connect({"127.0.0.1", port}, options);
  ASSERT_TRUE(connected.ok());
  SubscribeOptions walk;
  walk.clip = "DemoRig/walk";
  ASSERT_TRUE(connected->subscribe(walk).ok());
  server.reset();
  Result<HandleFrame> f(Error{});
  for (int n = 0; n < 200; ++n) {  // frames already buffered come first
    f = connected->next_frame(Duration(5000));
    if (!f) break;
  }
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().message.find("gave up reconnecting"), std::string::npos)
      << f.error().message;
}

TEST(ReconnectingClient, FirstConnectionFailureIsImmediate) {
  std::uint16_t port = 0;
  { port = RunningServer().port(); }
  ReconnectOptions options;
  options.client.connect_timeout = Duration(500);
  Result<ReconnectingClient> connected = ReconnectingClient::connect({"127.0.0.1", port}, options);
  EXPECT_FALSE(connected.ok());
}

}  // namespace
}  // namespace inbetween::client
