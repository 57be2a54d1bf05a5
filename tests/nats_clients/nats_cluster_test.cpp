// The NATS client against the real `inbetween serve --nats`: a cluster of one nats-server and two
// pose servers on loopback (the demo library). A character created through the queue group
// streams frames of its clip's skeleton; a second create of its name is refused; removed, its
// subjects go silent; when its owner is killed, the other server takes it over and the watch
// carries on with its sequence numbers continuing; `inbetween load --nats` counts every watcher's
// frames and removes its characters. Skipped without nats-server.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <nats/nats.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "inbetween/nats/nats_client.h"
#include "inbetween/protocol/wire.h"
#include "nats_clients/nats_server_process.h"
#include "support/run_command.h"

namespace inbetween::testing {
namespace {

using namespace std::chrono_literals;
using nats::Duration;

// `inbetween serve --nats URL` with its output discarded; SIGKILLed when the object goes.
class ServeNats {
 public:
  explicit ServeNats(const std::string& url) {
    std::vector<std::string> args = {INBETWEEN_TOOL,  "serve", "--listen",    "127.0.0.1:0",
                                     "--http-listen", "off",   "--nats",      url,
                                     "--nats-prefix", "e2e",   "--log-level", "error"};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    EXPECT_EQ(posix_spawn(&pid_, INBETWEEN_TOOL, &actions, nullptr, argv.data(), environ), 0);
    posix_spawn_file_actions_destroy(&actions);
  }
  ~ServeNats() { kill(); }
  void kill() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

 private:
  pid_t pid_ = -1;
};

class NatsClusterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!NatsServerProcess::available()) {
      GTEST_SKIP() << "nats-server not found at " << kNatsServerPath
                   << " (Debian package nats-server; scripts/setup installs it)";
    }
    nats_ = std::make_unique<NatsServerProcess>();
    ASSERT_TRUE(nats_->ready());
    nats::NatsOptions o;
    o.servers = nats_->url();
    o.prefix = "e2e";
    o.request_timeout = Duration(2000);
    Result<nats::NatsClient> c = nats::NatsClient::connect(o);
    ASSERT_TRUE(c) << c.error().message;
    client_.emplace(std::move(*c));
  }

  // Waits until some server answers on e2e.clips.
  void wait_for_a_server() {
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (std::chrono::steady_clock::now() < deadline) {
      if (client_->list_clips()) return;
      std::this_thread::sleep_for(100ms);
    }
    FAIL() << "no pose server answered on e2e.clips within 20 s";
  }

  std::unique_ptr<NatsServerProcess> nats_;
  std::optional<nats::NatsClient> client_;
};

TEST_F(NatsClusterTest, ACharacterStreamsRemovesAndIsTakenOverWhenItsOwnerDies) {
  auto first = std::make_unique<ServeNats>(nats_->url());
  wait_for_a_server();
  Result<std::vector<client::ClipInfo>> clips = client_->list_clips();
  ASSERT_TRUE(clips) << clips.error().message;
  ASSERT_EQ(clips->size(), 3u);  // the demo library: idle, walk, wave
  EXPECT_EQ((*clips)[1].name, "DemoRig/walk");
  EXPECT_EQ((*clips)[1].joint_count, 58u);

  client::SubscribeOptions o;
  o.clip = "DemoRig/walk";
  Result<nats::Character> hero = client_->create(o, "hero");
  ASSERT_TRUE(hero) << hero.error().message;
  EXPECT_EQ(hero->name, "hero");
  EXPECT_EQ(hero->subscription->skeleton.joint_count(), 58u);
  // The name is live now: a second create of it is refused.
  Result<nats::Character> again = client_->create(o, "hero");
  ASSERT_FALSE(again);
  EXPECT_EQ(client_->last_failure(), nats::RequestFailure::kRefused);

  Result<nats::CharacterWatch> watch = client_->watch("hero");
  ASSERT_TRUE(watch) << watch.error().message;
  std::uint64_t last_sequence = 0;
  for (int k = 0; k < 10; ++k) {
    Result<client::Frame> f = watch->next_frame(Duration(3000));
    ASSERT_TRUE(f) << f.error().message;
    ASSERT_EQ(f->local.size(), 58u);
    if (k > 0) {
      EXPECT_EQ(f->sequence, last_sequence + 1);  // one watcher, no gap on loopback
    }
    last_sequence = f->sequence;
  }

  // A second server joins; the first dies. The second takes the character over.
  ServeNats second(nats_->url());
  std::this_thread::sleep_for(1500ms);  // its heartbeats are seen by then
  first->kill();
  const auto killed_at = std::chrono::steady_clock::now();
  std::optional<std::chrono::steady_clock::duration> resumed_after;
  // The frames queued while the second server started come first; then the new owner's
  // Subscribed (Reloaded) and its frames: ten of them are read.
  int after_takeover = 0;
  while (after_takeover < 10 && std::chrono::steady_clock::now() - killed_at < 10s) {
    Result<client::Frame> f = watch->next_frame(Duration(5000));
    ASSERT_TRUE(f) << f.error().message;
    if (watch->resubscriptions() > 0) {
      if (!resumed_after) resumed_after = std::chrono::steady_clock::now() - killed_at;
      ++after_takeover;
    }
    EXPECT_GT(f->sequence, last_sequence);  // sequence numbers continue across the takeover
    last_sequence = f->sequence;
  }
  ASSERT_TRUE(resumed_after) << "no Subscribed (Reloaded) came after the owner was killed";
  EXPECT_LT(*resumed_after, 3s);
  EXPECT_EQ(watch->subscription()->skeleton.joint_count(), 58u);

  ASSERT_TRUE(client_->remove("hero")) << "the new owner did not remove the character";
  // Gone: its describe subject has no owner any more.
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  Result<nats::Character> gone = client_->describe("hero");
  while (gone && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(100ms);
    gone = client_->describe("hero");
  }
  ASSERT_FALSE(gone);
  EXPECT_EQ(client_->last_failure(), nats::RequestFailure::kNoResponders);
}

// `inbetween load --nats`: 2 characters × 3 watchers at the server's 60 Hz, every frame counted,
// and the characters removed at the end.
TEST_F(NatsClusterTest, LoadOverNatsCountsEveryWatchersFrames) {
  ServeNats server(nats_->url());
  wait_for_a_server();
  CommandResult load =
      run_command(std::string("timeout 30 '") + INBETWEEN_TOOL + "' load --nats " + nats_->url() +
                  " --nats-prefix e2e --characters 2 --watchers-per-character 3 "
                  "--connections 2 --clips DemoRig/idle --seconds 2 --warmup 0.5 "
                  "--json");
  ASSERT_EQ(load.exit_code, 0) << load.out;
  const nlohmann::json report = nlohmann::json::parse(load.out);
  EXPECT_EQ(report["subscriptions"], 6);
  EXPECT_EQ(report["connections"], 2);
  EXPECT_EQ(report["tick_hz"], 60.0);
  EXPECT_EQ(report["dropped"], 0);
  // 6 watchers × 60 frames/s, within what a loaded machine's scheduling moves.
  EXPECT_NEAR(report["frames_per_second"].get<double>(), 360.0, 60.0);
  // Removed at the end: the server's next heartbeat lists no character.
  natsConnection* nc = nullptr;
  ASSERT_EQ(natsConnection_ConnectTo(&nc, nats_->url().c_str()), NATS_OK);
  natsSubscription* heartbeats = nullptr;
  ASSERT_EQ(natsConnection_SubscribeSync(&heartbeats, nc, "e2e.heartbeat"), NATS_OK);
  natsMsg* msg = nullptr;
  ASSERT_EQ(natsSubscription_NextMsg(&msg, heartbeats, 2000), NATS_OK);
  std::vector<std::uint8_t> buffer;
  Result<const protocol::Envelope*> e =
      nats::read_nats_message({reinterpret_cast<const std::uint8_t*>(natsMsg_GetData(msg)),
                               std::size_t(natsMsg_GetDataLength(msg))},
                              1u << 20, buffer, "e2e.heartbeat");
  natsMsg_Destroy(msg);
  natsSubscription_Destroy(heartbeats);
  natsConnection_Destroy(nc);
  ASSERT_TRUE(e) << e.error().message;
  const protocol::Heartbeat* heartbeat = (*e)->message_as_Heartbeat();
  ASSERT_NE(heartbeat, nullptr);
  EXPECT_TRUE(heartbeat->characters() == nullptr || heartbeat->characters()->size() == 0);
}

}  // namespace
}  // namespace inbetween::testing
