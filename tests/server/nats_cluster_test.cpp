// Failover and drain on a real cluster: three nats-server processes routed into one NATS cluster
// on loopback, three `inbetween serve --nats` processes (the built binary), one per NATS node, and
// a watcher on every node. A server killed with SIGKILL mid-stream: each of its characters
// resumes on another server within 500 ms on the same subject, its clip time continuous (no jump
// back; forward by at most rate · gap) and its sequence numbers going on, with no watcher
// reconnecting. A server sent SIGTERM: it drains (heartbeat draining), its characters move
// with a gap no longer than a failover's (500 ms), and it exits 0. The measured takeover times are printed.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "server/nats_support.h"
#include "support/temp_dir.h"

namespace inbetween::testing {
namespace {

constexpr const char* kPrefix = "c";
constexpr int kServers = 3;
constexpr int kCharacters = 9;
constexpr float kRate = 0.8f;

std::vector<std::uint8_t> create_request(const std::string& name, std::uint32_t request_id) {
  flatbuffers::FlatBufferBuilder b;
  const auto clip = b.CreateString("DemoRig/walk");
  const auto character = b.CreateString(name);
  protocol::SubscribeBuilder s(b);
  s.add_clip(clip);
  s.add_rate(kRate);
  s.add_character(character);
  protocol::finish_envelope(b, request_id, s.Finish());
  return without_prefix(b);
}

// One frame as a watcher saw it.
struct SeenFrame {
  SteadyClock::time_point at;
  std::uint64_t sequence = 0;
  double clip_time = 0;
};

// What a watcher saw on one character's frames subject.
struct Stream {
  std::vector<SeenFrame> frames;
  std::vector<SteadyClock::time_point> reloaded;  // Subscribed (Reloaded) arrivals
};

std::map<std::string, Stream> streams_of(std::vector<NatsReceived> messages) {
  std::map<std::string, Stream> streams;
  for (NatsReceived& m : messages) {
    // c.character.NAME.frames
    const std::string name = m.subject.substr(std::strlen(kPrefix) + 11,
                                              m.subject.size() - std::strlen(kPrefix) - 11 - 7);
    VerifiedMessage v = verify_nats_message(m.data);
    if (v.envelope == nullptr) continue;
    if (const protocol::PoseFrame* f = v.envelope->message_as_PoseFrame()) {
      streams[name].frames.push_back({m.at, f->sequence(), f->clip_time()});
    } else if (const protocol::Subscribed* s = v.envelope->message_as_Subscribed()) {
      EXPECT_EQ(s->reason(), protocol::SubscribedReason::Reloaded);
      streams[name].reloaded.push_back(m.at);
    }
  }
  return streams;
}

class NatsClusterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (nats_server_program().empty()) {
      GTEST_SKIP() << "nats-server is not installed (Debian package nats-server; scripts/setup "
                      "installs it)";
    }
    std::vector<std::uint16_t> cluster_ports;
    for (int i = 0; i < kServers; ++i) cluster_ports.push_back(free_port());
    for (int i = 0; i < kServers; ++i) {
      std::vector<std::uint16_t> routes;
      for (int j = 0; j < kServers; ++j) {
        if (j != i) routes.push_back(cluster_ports[j]);
      }
      nats_.push_back(start_nats_server(dir_.path(), "nats" + std::to_string(i), cluster_ports[i],
                                        routes));
      ASSERT_NE(nats_.back(), nullptr);
    }
    for (int i = 0; i < kServers; ++i) {
      watchers_.push_back(std::make_unique<NatsTestClient>(nats_[i]->url()));
      ASSERT_TRUE(watchers_.back()->ok());
    }
    wait_for_routes();
    for (int i = 0; i < kServers; ++i) {
      serves_.push_back(std::make_unique<ChildProcess>(
          std::vector<std::string>{INBETWEEN_BIN, "serve", "--listen", "127.0.0.1:0",
                                   "--http-listen", "off", "--tick-hz", "60", "--nats",
                                   nats_[i]->url(), "--nats-prefix", kPrefix},
          dir_.path() / ("serve" + std::to_string(i) + ".log")));
      ASSERT_TRUE(serves_.back()->wait_for_output("listening on", 10s))
          << serves_.back()->output();
    }
    // Every server hears the others before characters are made.
    heartbeats_ = watchers_[0]->subscribe(std::string(kPrefix) + ".heartbeat");
    ASSERT_TRUE(wait_for_servers(kServers, 5s)) << "three servers never all heartbeat";
    std::this_thread::sleep_for(150ms);
    for (int i = 0; i < kServers; ++i) {
      frames_.push_back(watchers_[i]->subscribe(std::string(kPrefix) + ".character.*.frames"));
    }
    for (int c = 0; c < kCharacters; ++c) {
      const std::string name = "ch" + std::to_string(c);
      std::optional<std::vector<std::uint8_t>> reply =
          watchers_[std::size_t(c % kServers)]->request(std::string(kPrefix) + ".create",
                                                        create_request(name, 1 + std::uint32_t(c)));
      ASSERT_TRUE(reply) << "no reply to the create of " << name;
      VerifiedMessage v = verify_nats_message(*reply);
      ASSERT_NE(v.envelope, nullptr);
      const protocol::Subscribed* s = v.envelope->message_as_Subscribed();
      ASSERT_NE(s, nullptr) << protocol::message_name(v.envelope->message_type());
      duration_ = s->duration();
    }
  }

  // Publishes on one node until a subscriber on each other node hears it.
  void wait_for_routes() {
    for (int i = 0; i < kServers; ++i) {
      const std::size_t sub = watchers_[std::size_t(i)]->subscribe("probe." + std::to_string(i));
      const int from = (i + 1) % kServers;
      const auto deadline = SteadyClock::now() + 10s;
      bool heard = false;
      const std::vector<std::uint8_t> ping = {1};
      while (!heard && SteadyClock::now() < deadline) {
        watchers_[std::size_t(from)]->publish("probe." + std::to_string(i), ping);
        heard = watchers_[std::size_t(i)]->next(sub, 50ms).has_value();
      }
      ASSERT_TRUE(heard) << "the NATS cluster did not form (node " << from << " → " << i << ")";
    }
  }

  // The latest heartbeat of each server seen so far (server id → its characters).
  struct Beat {
    std::set<std::string> characters;
    bool draining = false;
    SteadyClock::time_point at;
  };
  void read_heartbeats() {
    for (NatsReceived& m : watchers_[0]->take_all(heartbeats_)) {
      VerifiedMessage v = verify_nats_message(m.data);
      if (v.envelope == nullptr || v.envelope->message_as_Heartbeat() == nullptr) continue;
      const protocol::Heartbeat* h = v.envelope->message_as_Heartbeat();
      Beat beat;
      beat.draining = h->draining();
      beat.at = m.at;
      for (const protocol::CharacterState* c : *h->characters()) beat.characters.insert(c->name()->str());
      beats_[h->server()->str()] = beat;
    }
  }
  bool wait_for_servers(std::size_t n, std::chrono::milliseconds timeout) {
    const auto deadline = SteadyClock::now() + timeout;
    while (SteadyClock::now() < deadline) {
      std::this_thread::sleep_for(60ms);
      read_heartbeats();
      if (beats_.size() >= n) return true;
    }
    return false;
  }
  // The serve process whose server id (HOST-PID-RANDOM) is id.
  int serve_of(const std::string& id) const {
    for (int i = 0; i < kServers; ++i) {
      if (id.find("-" + std::to_string(serves_[std::size_t(i)]->pid()) + "-") != std::string::npos) {
        return i;
      }
    }
    return -1;
  }
  // The server holding the most characters now, its index and characters.
  std::pair<int, std::set<std::string>> busiest() {
    std::this_thread::sleep_for(120ms);
    read_heartbeats();
    std::pair<int, std::set<std::string>> best{-1, {}};
    for (const auto& [id, beat] : beats_) {
      if (SteadyClock::now() - beat.at > 150ms) continue;  // gone
      if (beat.characters.size() > best.second.size()) best = {serve_of(id), beat.characters};
    }
    return best;
  }

  // Checks each moved character across the event at `at`; returns the takeover times (ms).
  std::vector<double> check_continuity(const std::set<std::string>& moved,
                                       SteadyClock::time_point at, double max_gap_ms) {
    std::vector<double> takeovers;
    for (int w = 0; w < kServers; ++w) {
      std::map<std::string, Stream> streams = streams_of(watchers_[std::size_t(w)]->take_all(frames_[std::size_t(w)]));
      EXPECT_EQ(streams.size(), std::size_t(kCharacters)) << "watcher " << w;
      for (const std::string& name : moved) {
        const Stream& s = streams[name];
        // The last frame before the event, and the first after the largest gap that follows it.
        std::size_t last = 0;
        while (last + 1 < s.frames.size() && s.frames[last + 1].at < at) ++last;
        if (last + 1 >= s.frames.size()) {
          ADD_FAILURE() << name << ": no frame after the event (watcher " << w << ")";
          continue;
        }
        std::size_t resumed = last + 1;
        double gap_ms = 0;
        for (std::size_t k = last; k + 1 < s.frames.size(); ++k) {
          const double g =
              std::chrono::duration<double, std::milli>(s.frames[k + 1].at - s.frames[k].at).count();
          if (g > gap_ms) {
            gap_ms = g;
            resumed = k + 1;
          }
        }
        const SeenFrame& before = s.frames[resumed - 1];
        const SeenFrame& after = s.frames[resumed];
        const double takeover_ms = std::chrono::duration<double, std::milli>(after.at - at).count();
        if (w == 0) takeovers.push_back(takeover_ms);
        if (w == 0) gaps_ms_.push_back(gap_ms);
        EXPECT_LT(gap_ms, max_gap_ms) << name << " (watcher " << w << ")";
        // The clip time goes on (modulo the loop): forward by at most rate · gap, never back.
        const double forward = std::fmod(after.clip_time - before.clip_time + 2.0 * duration_,
                                         double(duration_));
        EXPECT_LE(forward, kRate * gap_ms * 1e-3 + 0.05)
            << name << ": clip time " << before.clip_time << " → " << after.clip_time
            << " across a gap of " << gap_ms << " ms (watcher " << w << ")";
        EXPECT_GT(after.sequence, before.sequence) << name << " (watcher " << w << ")";
        // And every frame after keeps on: nothing stops once it has moved.
        EXPECT_GT(s.frames.back().at, at + 700ms) << name << " stopped (watcher " << w << ")";
      }
    }
    return takeovers;
  }

  TempDir dir_{"nats_cluster"};
  std::vector<std::unique_ptr<NatsServerProcess>> nats_;
  std::vector<std::unique_ptr<NatsTestClient>> watchers_;
  std::vector<std::unique_ptr<ChildProcess>> serves_;
  std::vector<std::size_t> frames_;
  std::size_t heartbeats_ = 0;
  std::map<std::string, Beat> beats_;
  float duration_ = 1.0f;
  // The largest gap between two frames of each moved character after the event (watcher 0).
  std::vector<double> gaps_ms_;
};

std::string describe(const std::vector<double>& ms) {
  std::string text;
  for (const double t : ms) text += (text.empty() ? "" : ", ") + std::to_string(int(std::lround(t)));
  return text + " ms";
}

TEST_F(NatsClusterTest, AKilledServersCharactersResumeElsewhereWithin500ms) {
  if (IsSkipped()) return;
  const auto [victim, moved] = busiest();
  ASSERT_GE(victim, 0);
  ASSERT_FALSE(moved.empty());
  std::this_thread::sleep_for(300ms);
  for (int w = 0; w < kServers; ++w) (void)watchers_[std::size_t(w)]->take_all(frames_[std::size_t(w)]);
  std::this_thread::sleep_for(300ms);
  const SteadyClock::time_point killed = SteadyClock::now();
  serves_[std::size_t(victim)]->signal(SIGKILL);
  std::this_thread::sleep_for(1500ms);
  const std::vector<double> takeovers = check_continuity(moved, killed, 500.0);
  std::printf("[ takeover ] SIGKILL of a server with %zu characters: frames resumed %s after the "
              "kill (largest gaps %s)\n",
              moved.size(), describe(takeovers).c_str(), describe(gaps_ms_).c_str());
  for (const double t : takeovers) EXPECT_LT(t, 500.0);
}

TEST_F(NatsClusterTest, ADrainingServerHandsItsCharactersOverAndExits) {
  if (IsSkipped()) return;
  const auto [victim, moved] = busiest();
  ASSERT_GE(victim, 0);
  ASSERT_FALSE(moved.empty());
  std::this_thread::sleep_for(300ms);
  for (int w = 0; w < kServers; ++w) (void)watchers_[std::size_t(w)]->take_all(frames_[std::size_t(w)]);
  std::this_thread::sleep_for(300ms);
  const SteadyClock::time_point terminated = SteadyClock::now();
  serves_[std::size_t(victim)]->signal(SIGTERM);
  const std::optional<int> status = serves_[std::size_t(victim)]->wait_exit(5s);
  ASSERT_TRUE(status) << "the draining server did not exit within 5 s";
  EXPECT_TRUE(WIFEXITED(*status) && WEXITSTATUS(*status) == 0) << "status " << *status;
  const double exit_ms =
      std::chrono::duration<double, std::milli>(SteadyClock::now() - terminated).count();
  std::this_thread::sleep_for(1000ms);
  (void)check_continuity(moved, terminated, 500.0);
  std::printf("[ drain    ] SIGTERM of a server with %zu characters: exited after %.0f ms; "
              "largest gap between frames per character %s\n",
              moved.size(), exit_ms, describe(gaps_ms_).c_str());
  EXPECT_NE(serves_[std::size_t(victim)]->output().find("handed over"), std::string::npos)
      << serves_[std::size_t(victim)]->output();
  if (HasFailure()) {
    for (const auto& serve : serves_) std::printf("---\n%s\n", serve->output().c_str());
  }
}

}  // namespace
}  // namespace inbetween::testing
