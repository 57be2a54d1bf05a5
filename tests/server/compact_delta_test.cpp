// Compact delta frames end to end (issue 11): the real server, the real C++ client (which
// acknowledges every decoded Compact frame) and, between them, a loopback proxy that records the
// bytes the server sent, so the test sees each frame's compact_base. Checked: an acknowledging
// subscription mostly gets deltas against a recent acknowledged frame, with a key frame at least
// every key_interval frames; every frame it decodes equals, bit for bit, the key frame a
// non-acknowledging subscription gets at the same clip time, and is within the codec's bounds of
// the reference evaluator; lockstep subscribers share delta bodies; a subscription that never
// acknowledges gets key frames only; bogus Acks change nothing.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <map>
#include <mutex>
#include <new>

#include "inbetween/demo_rig.h"
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/server/compact_deltas.h"
#include "inbetween/server/frame_encoder.h"
#include "inbetween/server/shared_frame.h"
#include "inbetween/server/tick_scheduler.h"
#include "server/raw_session.h"
#include "server/server_test_support.h"

#include "server/counting_allocator.h"

namespace inbetween::testing {
namespace {

// Forwards one connection between a client and the server on loopback, recording what the server
// sends. Stops when either side closes, at stop(), or after 60 s at most.
class RecordingProxy {
 public:
  explicit RecordingProxy(std::uint16_t server_port) : server_port_(server_port) {
    listener_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof address;
    EXPECT_EQ(::bind(listener_, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
    EXPECT_EQ(::listen(listener_, 1), 0);
    EXPECT_EQ(::getsockname(listener_, reinterpret_cast<sockaddr*>(&address), &length), 0);
    port_ = ntohs(address.sin_port);
    thread_ = std::thread([this] { run(); });
  }
  ~RecordingProxy() { stop(); }

  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  void stop() {
    stopping_ = true;
    if (thread_.joinable()) thread_.join();
    if (listener_ >= 0) ::close(listener_);
    listener_ = -1;
  }
  // Every whole message the server sent so far, prefix included.
  std::vector<std::vector<std::uint8_t>> messages() const {
    std::lock_guard lock(mutex_);
    std::vector<std::vector<std::uint8_t>> out;
    std::size_t at = 0;
    while (at + 4 <= recorded_.size()) {
      std::uint32_t size = 0;
      std::memcpy(&size, recorded_.data() + at, 4);
      if (at + 4 + size > recorded_.size()) break;
      out.emplace_back(recorded_.begin() + std::ptrdiff_t(at),
                       recorded_.begin() + std::ptrdiff_t(at + 4 + size));
      at += 4 + size;
    }
    return out;
  }

 private:
  void run() {
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    pollfd accept_poll{listener_, POLLIN, 0};
    while (!stopping_ && ::poll(&accept_poll, 1, 50) == 0) {
    }
    if (stopping_) return;
    const int client = ::accept(listener_, nullptr, nullptr);
    const int server = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in to_server{};
    to_server.sin_family = AF_INET;
    to_server.sin_port = htons(server_port_);
    to_server.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(server, reinterpret_cast<sockaddr*>(&to_server), sizeof to_server) != 0) {
      ADD_FAILURE() << "the proxy could not reach the server";
      ::close(server);
      ::close(client);
      return;
    }
    // As the clients and the server do: no Nagle delay (an Ack held back is a later base).
    const int one = 1;
    for (const int fd : {client, server}) {
      ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    }
    pollfd fds[2] = {{client, POLLIN, 0}, {server, POLLIN, 0}};
    std::uint8_t buffer[65536];
    while (!stopping_ && std::chrono::steady_clock::now() < deadline) {
      if (::poll(fds, 2, 50) <= 0) continue;
      bool closed = false;
      for (int i = 0; i < 2; ++i) {
        if ((fds[i].revents & (POLLIN | POLLHUP | POLLERR)) == 0) continue;
        const ssize_t got = ::recv(fds[i].fd, buffer, sizeof buffer, 0);
        if (got <= 0) {
          closed = true;
          break;
        }
        if (i == 1) {
          std::lock_guard lock(mutex_);
          recorded_.insert(recorded_.end(), buffer, buffer + got);
        }
        const int to = i == 0 ? server : client;
        for (ssize_t sent = 0; sent < got;) {
          const ssize_t n = ::send(to, buffer + sent, std::size_t(got - sent), MSG_NOSIGNAL);
          if (n <= 0) {
            closed = true;
            break;
          }
          sent += n;
        }
      }
      if (closed) break;
    }
    ::close(server);
    ::close(client);
  }

  std::uint16_t server_port_;
  int listener_ = -1;
  std::uint16_t port_ = 0;
  std::atomic<bool> stopping_{false};
  mutable std::mutex mutex_;
  std::vector<std::uint8_t> recorded_;
  std::thread thread_;
};

// A PoseFrame as the proxy saw it.
struct WireFrame {
  std::uint32_t subscription_id = 0;
  std::uint64_t sequence = 0;
  std::optional<std::uint64_t> compact_base;
  double clip_time_s = 0.0;
  std::vector<std::uint8_t> bytes;
};

std::vector<WireFrame> frames_of(const std::vector<std::vector<std::uint8_t>>& messages) {
  std::vector<WireFrame> out;
  for (const std::vector<std::uint8_t>& m : messages) {
    const protocol::Envelope* e = envelope_of(m);
    if (e == nullptr || e->message_type() != protocol::Message::PoseFrame) continue;
    const protocol::PoseFrame* f = e->message_as_PoseFrame();
    WireFrame w{f->subscription_id(), f->sequence(), std::nullopt, f->clip_time(), m};
    if (f->compact_base()) w.compact_base = *f->compact_base();
    out.push_back(std::move(w));
  }
  return out;
}

// In double throughout: a float dot product near 1 is off by an ulp, 0.001 rad of angle.
double angle_between_rad(const glm::quat& a, const glm::quat& b) {
  const glm::dvec4 x = glm::normalize(glm::dvec4(a.x, a.y, a.z, a.w));
  const glm::dvec4 y = glm::normalize(glm::dvec4(b.x, b.y, b.z, b.w));
  return 2.0 * std::acos(std::min(1.0, std::fabs(glm::dot(x, y))));
}

bool same_bits(const Transform& a, const Transform& b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

client::Client connect_to(const std::string& address, bool acknowledge) {
  client::ClientOptions options;
  options.connect_timeout = 3s;
  options.request_timeout = 3s;
  options.acknowledge_compact_frames = acknowledge;
  Result<client::Client> connected = client::Client::connect(address, options);
  if (!connected) throw std::runtime_error(connected.error().message);
  return std::move(*connected);
}

client::SubscribeOptions compact_walk() {
  client::SubscribeOptions options;
  options.clip = "DemoRig/walk";
  options.encoding = client::Encoding::kCompact;
  return options;
}

class CompactDeltaTest : public ::testing::Test {
 protected:
  CompactDeltaTest() : server_(demo_and_rig()), demo_(demo::make_demo_asset()) {}
  TestServer server_;
  Asset demo_;
};

TEST_F(CompactDeltaTest, AnAcknowledgingClientGetsDeltasThatDecodeToTheKeyFramesBitForBit) {
  RecordingProxy acking_proxy(server_.port()), plain_proxy(server_.port());
  client::Client acking = connect_to(acking_proxy.address(), true);
  client::Client plain = connect_to(plain_proxy.address(), false);
  Result<std::shared_ptr<const client::SubscriptionInfo>> a = acking.subscribe(compact_walk());
  ASSERT_TRUE(a.ok()) << a.error().message;
  Result<std::shared_ptr<const client::SubscriptionInfo>> p = plain.subscribe(compact_walk());
  ASSERT_TRUE(p.ok()) << p.error().message;
  const protocol::CompactScheme& scheme = *(*a)->compact;
  ASSERT_EQ(scheme.key_interval, protocol::kCompactKeyInterval);

  // Read in turn, so neither falls behind; the two subscriptions' frames meet at clip times.
  std::map<std::uint64_t, client::Frame> acked_frames;  // by sequence
  std::map<double, client::Frame> plain_by_time;
  constexpr int kFrames = 300;
  for (int n = 0; n < kFrames; ++n) {
    std::optional<client::Frame> f = next_frame(acking);
    ASSERT_TRUE(f);
    acked_frames.emplace(f->sequence, std::move(*f));
    std::optional<client::Frame> g = next_frame(plain);
    ASSERT_TRUE(g);
    plain_by_time.emplace(g->clip_time_s, std::move(*g));
  }
  acking_proxy.stop();
  plain_proxy.stop();

  const std::vector<WireFrame> wire = frames_of(acking_proxy.messages());
  ASSERT_GE(wire.size(), std::size_t(kFrames));
  std::size_t deltas = 0;
  std::uint64_t last_key = 0;
  for (const WireFrame& w : wire) {
    if (!w.compact_base) {
      EXPECT_LE(w.sequence - last_key, scheme.key_interval) << "frame " << w.sequence;
      last_key = w.sequence;
      continue;
    }
    ++deltas;
    EXPECT_LT(*w.compact_base, w.sequence);
    EXPECT_LT(w.sequence - *w.compact_base, protocol::kCompactBaseWindow);
    EXPECT_LT(w.sequence - last_key, scheme.key_interval) << "frame " << w.sequence;
  }
  EXPECT_EQ(wire.front().compact_base, std::nullopt);
  // Most frames after the first few (the record starts at the first Ack) are deltas; at most
  // one in key_interval is a key frame once they begin.
  EXPECT_GE(deltas, wire.size() * 8 / 10) << deltas << " deltas in " << wire.size() << " frames";
  for (const WireFrame& w : frames_of(plain_proxy.messages())) {
    EXPECT_EQ(w.compact_base, std::nullopt)
        << "the non-acknowledging subscription's frame " << w.sequence << " is a delta";
  }

  const double rotation_bound =
      protocol::rotation_error_bound_rad(scheme.rotation_bits) + 2.0 * kRotationTolerance;
  std::size_t compared = 0, compared_deltas = 0;
  for (const WireFrame& w : wire) {
    const auto mine = acked_frames.find(w.sequence);
    if (mine == acked_frames.end()) continue;
    const client::Frame& f = mine->second;
    ASSERT_EQ(f.clip_time_s, w.clip_time_s);
    const Pose pose = reference_pose(demo_.clips[0], demo_.skeleton, f.clip_time_s);
    ASSERT_EQ(f.local.size(), pose.local.size());
    for (std::size_t j = 0; j < pose.local.size(); ++j) {
      EXPECT_LE(angle_between_rad(f.local[j].rotation, pose.local[j].rotation), rotation_bound)
          << "frame " << f.sequence << " joint " << j;
      const double bound_t =
          protocol::axis_error_bound(scheme.translation[j], scheme.translation_bits) +
          kPositionTolerance;
      EXPECT_LE(glm::length(glm::dvec3(f.local[j].translation - pose.local[j].translation)),
                bound_t)
          << "frame " << f.sequence << " joint " << j;
    }
    const auto key = plain_by_time.find(f.clip_time_s);
    if (key == plain_by_time.end()) continue;
    ++compared;
    compared_deltas += w.compact_base ? 1 : 0;
    ASSERT_EQ(key->second.local.size(), f.local.size());
    for (std::size_t j = 0; j < f.local.size(); ++j) {
      EXPECT_TRUE(same_bits(f.local[j], key->second.local[j]))
          << "frame " << f.sequence << " (clip time " << f.clip_time_s << ") joint " << j;
    }
  }
  // The two subscriptions' clip times coincide (both start at 0 and advance a tick at a time).
  EXPECT_GE(compared, std::size_t(kFrames / 2));
  EXPECT_GE(compared_deltas, compared * 7 / 10);
  EXPECT_GE(server_.server().snapshot().compact_delta_frames, deltas);
}

TEST_F(CompactDeltaTest, LockstepSubscribersShareTheirDeltaBodies) {
  client::Client c = connect_to(server_.address(), true);
  // Two subscriptions that start on one tick are in lockstep (the same clip time every tick).
  std::uint32_t ids[2] = {0, 0};
  bool lockstep = false;
  for (int attempt = 0; attempt < 20 && !lockstep; ++attempt) {
    Result<std::shared_ptr<const client::SubscriptionInfo>> first = c.subscribe(compact_walk());
    Result<std::shared_ptr<const client::SubscriptionInfo>> second = c.subscribe(compact_walk());
    ASSERT_TRUE(first.ok() && second.ok());
    ids[0] = (*first)->id;
    ids[1] = (*second)->id;
    lockstep = (*first)->tick == (*second)->tick;
    if (!lockstep) {
      ASSERT_TRUE(c.unsubscribe(ids[0]).ok());
      ASSERT_TRUE(c.unsubscribe(ids[1]).ok());
    }
  }
  ASSERT_TRUE(lockstep) << "no two subscriptions began on one tick in 20 attempts";
  const server::ServerSnapshot before = server_.server().snapshot();
  std::map<std::uint32_t, std::vector<client::Frame>> frames;
  for (int n = 0; n < 400; ++n) {
    std::optional<client::Frame> f = next_frame(c);
    ASSERT_TRUE(f);
    frames[f->subscription->id].push_back(std::move(*f));
  }
  const server::ServerSnapshot after = server_.server().snapshot();
  const std::uint64_t delta_frames = after.compact_delta_frames - before.compact_delta_frames;
  const std::uint64_t bodies = after.compact_delta_bodies - before.compact_delta_bodies;
  EXPECT_GE(delta_frames, 250u);
  // Two members of every frame: perfect sharing is one body per two deltas; a member whose Ack
  // had not arrived yet has an older base, and a body of its own.
  EXPECT_LE(bodies * 10, delta_frames * 7) << bodies << " bodies for " << delta_frames;
  // Both streams decode to the same poses at the same clip times (lockstep).
  const std::vector<client::Frame>& x = frames[ids[0]];
  const std::vector<client::Frame>& y = frames[ids[1]];
  ASSERT_GE(std::min(x.size(), y.size()), 150u);
  for (std::size_t i = 0; i < std::min(x.size(), y.size()); ++i) {
    ASSERT_EQ(x[i].clip_time_s, y[i].clip_time_s);
    for (std::size_t j = 0; j < x[i].local.size(); ++j) {
      EXPECT_TRUE(same_bits(x[i].local[j], y[i].local[j])) << "frame " << i << " joint " << j;
    }
  }
}

TEST_F(CompactDeltaTest, ASubscriptionThatNeverAcknowledgesGetsSharedKeyFramesOnly) {
  client::Client c = connect_to(server_.address(), false);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(c.subscribe(compact_walk()).ok());
  for (int n = 0; n < 150; ++n) ASSERT_TRUE(next_frame(c));
  const server::ServerSnapshot s = server_.server().snapshot();
  EXPECT_EQ(s.compact_delta_frames, 0u);
  EXPECT_EQ(s.compact_delta_bodies, 0u);
  EXPECT_EQ(s.compact_cached_frames, 0u);
}

flatbuffers::FlatBufferBuilder ack(std::uint32_t subscription_id, std::uint64_t sequence) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, 0, protocol::CreateAck(b, subscription_id, sequence));
  return b;
}

// The next PoseFrame of the session (skipping other messages), or nullopt after 3 s.
std::optional<WireFrame> next_wire_frame(RawSession& session) {
  for (int i = 0; i < 100; ++i) {
    std::vector<std::uint8_t> m = session.socket().receive_message();
    if (m.empty()) return std::nullopt;
    std::vector<WireFrame> f = frames_of({m});
    if (!f.empty()) return f.front();
  }
  return std::nullopt;
}

TEST_F(CompactDeltaTest, AcksOfFramesNeverSentChangeNothingAndARealOneStartsDeltas) {
  RawSession session(server_.port());
  flatbuffers::FlatBufferBuilder b;
  const auto clip = b.CreateString("DemoRig/walk");
  protocol::SubscribeBuilder s(b);
  s.add_clip(clip);
  s.add_rate(1.0f);
  s.add_encoding(protocol::Encoding::Compact);
  protocol::finish_envelope(b, 1, s.Finish());
  const std::vector<std::uint8_t> reply = session.exchange(b);
  const protocol::Envelope* e = envelope_of(reply);
  ASSERT_TRUE(e && e->message_type() == protocol::Message::Subscribed);
  const std::uint32_t id = e->message_as_Subscribed()->subscription_id();

  std::optional<WireFrame> first = next_wire_frame(session);
  ASSERT_TRUE(first);
  // The first Ack starts the record; then Acks of frames not sent yet, of another subscription,
  // and far in the future.
  for (const auto& [sub, sequence] : std::vector<std::pair<std::uint32_t, std::uint64_t>>{
           {id, first->sequence},
           {id, first->sequence + 1000},
           {id + 7, first->sequence},
           {id, ~std::uint64_t(0)},
           {id, first->sequence + protocol::kCompactBaseWindow}}) {
    ASSERT_TRUE(session.socket().send(ack(sub, sequence)));
  }
  for (int n = 0; n < 40; ++n) {
    std::optional<WireFrame> f = next_wire_frame(session);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->compact_base, std::nullopt) << "frame " << f->sequence;
  }
  expect_usable(session);
  // An Ack of a frame just received: later frames are deltas against it (or a newer one).
  std::optional<WireFrame> base = next_wire_frame(session);
  ASSERT_TRUE(base);
  ASSERT_TRUE(session.socket().send(ack(id, base->sequence)));
  std::optional<std::uint64_t> based_on;
  for (int n = 0; n < 20 && !based_on; ++n) {
    std::optional<WireFrame> f = next_wire_frame(session);
    ASSERT_TRUE(f);
    based_on = f->compact_base;
  }
  ASSERT_TRUE(based_on) << "no delta after acknowledging frame " << base->sequence;
  EXPECT_EQ(*based_on, base->sequence);
}

// A cache too small for any frame keeps nothing: acknowledged or not, every frame is a key frame.
TEST(CompactDeltaCacheTest, ABaseTheCacheNoLongerHoldsMeansAKeyFrame) {
  server::ServerConfig config = test_config();
  config.compact_base_cache_bytes = 64;  // fewer than one demo frame's integers
  TestServer server(demo_and_rig(), config);
  client::Client c = connect_to(server.address(), true);
  ASSERT_TRUE(c.subscribe(compact_walk()).ok());
  for (int n = 0; n < 100; ++n) ASSERT_TRUE(next_frame(c));
  const server::ServerSnapshot s = server.server().snapshot();
  EXPECT_EQ(s.compact_delta_frames, 0u);
  EXPECT_EQ(s.compact_cached_frames, 0u);
}

// --- The pieces, white-box ---

std::vector<protocol::QuantizedJoint> joints_numbered(std::uint32_t n, std::size_t count) {
  std::vector<protocol::QuantizedJoint> joints(count);
  for (std::size_t k = 0; k < count; ++k) {
    joints[k].translation[0] = n;
    joints[k].translation[1] = std::uint32_t(k);
    joints[k].rotation[2] = std::uint16_t(n * 7u + k);
  }
  return joints;
}

server::QuantizedKey key_numbered(std::uint32_t n) { return {nullptr, n, nullptr, 0}; }

TEST(QuantizedFrameCacheTest, KeepsTheNewestFramesWithinItsCapOldestOutFirst) {
  // Room for ten frames of four joints.
  server::QuantizedFrameCache cache(10 * 4 * sizeof(protocol::QuantizedJoint));
  std::vector<std::uint64_t> ids;
  for (std::uint32_t n = 0; n < 25; ++n) {
    ids.push_back(cache.insert(key_numbered(n), joints_numbered(n, 4), n));
    ASSERT_NE(ids.back(), 0u);
  }
  for (std::uint32_t n = 0; n < 25; ++n) {
    const auto found = cache.find(ids[n]);
    if (n < 15) {
      EXPECT_TRUE(found.empty()) << "frame " << n << " should have made room";
    } else {
      const auto want = joints_numbered(n, 4);
      EXPECT_TRUE(std::equal(found.begin(), found.end(), want.begin(), want.end())) << n;
    }
  }
  EXPECT_EQ(cache.entries(), 10u);
  EXPECT_EQ(cache.arena_bytes(), 10 * 4 * sizeof(protocol::QuantizedJoint));
  // More than the cap is not kept at all.
  EXPECT_EQ(cache.insert(key_numbered(99), joints_numbered(99, 41), 30), 0u);
  EXPECT_TRUE(cache.find(0).empty());
}

TEST(QuantizedFrameCacheTest, AKeyFindsItsEntryOnlyWithTheSameIntegersAndWhileYoung) {
  server::QuantizedFrameCache cache;
  const std::uint64_t a = cache.insert(key_numbered(1), joints_numbered(1, 3), 0);
  EXPECT_EQ(cache.insert(key_numbered(1), joints_numbered(1, 3), 10), a);
  // The same key with other integers (a freed scheme's address reused) is another entry.
  const std::uint64_t b = cache.insert(key_numbered(1), joints_numbered(2, 3), 11);
  EXPECT_NE(b, a);
  EXPECT_NE(cache.insert(key_numbered(2), joints_numbered(2, 3), 12), b);
  // Half the age limit on, the same frame is stored again, so entries leave in order.
  const std::uint64_t half = server::QuantizedFrameCache::kMaxAgeTicks / 2;
  EXPECT_NE(cache.insert(key_numbered(1), joints_numbered(1, 3), half), a);
  cache.expire(server::QuantizedFrameCache::kMaxAgeTicks - 1);
  EXPECT_FALSE(cache.find(a).empty());
  cache.expire(server::QuantizedFrameCache::kMaxAgeTicks);
  EXPECT_TRUE(cache.find(a).empty());
  EXPECT_FALSE(cache.find(b).empty());  // stored on tick 11
}

TEST(QuantizedFrameCacheTest, RandomSizesAndAgesKeepEveryLiveEntryWholeAndTheMemoryCapped) {
  constexpr std::size_t kCapJoints = 100;
  server::QuantizedFrameCache cache(kCapJoints * sizeof(protocol::QuantizedJoint));
  std::mt19937 random(11);
  std::map<std::uint64_t, std::vector<protocol::QuantizedJoint>> inserted;
  std::uint64_t tick = 0;
  for (std::uint32_t n = 0; n < 5000; ++n) {
    tick += random() % 8 == 0 ? random() % 40 : 0;
    if (random() % 4 == 0) cache.expire(tick);
    std::vector<protocol::QuantizedJoint> joints = joints_numbered(n, 1 + random() % 30);
    const std::uint64_t id = cache.insert(key_numbered(n), joints, tick);
    ASSERT_NE(id, 0u);
    inserted[id] = std::move(joints);
    // The live entries are the newest ids, each holding what was stored, within the cap.
    std::size_t live_joints = 0;
    bool live = true;
    for (auto it = inserted.rbegin(); it != inserted.rend(); ++it) {
      const auto found = cache.find(it->first);
      if (found.empty()) {
        live = false;
        continue;
      }
      ASSERT_TRUE(live) << "entry " << it->first << " outlived a newer one";
      ASSERT_TRUE(std::equal(found.begin(), found.end(), it->second.begin(), it->second.end()));
      live_joints += found.size();
    }
    ASSERT_FALSE(cache.find(id).empty());
    ASSERT_LE(live_joints, kCapJoints);
    ASSERT_LE(cache.arena_bytes(), kCapJoints * sizeof(protocol::QuantizedJoint));
    if (inserted.size() > 64) inserted.erase(inserted.begin());
  }
}

TEST(CompactAcksTest, TheBaseIsTheNewestAcknowledgedFrameInTheWindowWithinTheKeyInterval) {
  server::QuantizedFrameCache cache;
  server::CompactAcks acks;
  std::vector<std::uint64_t> entries;
  for (std::uint32_t n = 0; n < 100; ++n) {
    entries.push_back(cache.insert(key_numbered(n), joints_numbered(n, 2), 0));
  }
  EXPECT_FALSE(acks.acknowledge(0));  // nothing sent yet
  acks.sent(0, entries[0], true);
  EXPECT_EQ(acks.base_for(1, 60, cache), std::nullopt);  // nothing acknowledged
  EXPECT_TRUE(acks.acknowledge(0));
  EXPECT_FALSE(acks.acknowledge(1));  // not sent
  for (std::uint64_t s = 1; s < 10; ++s) acks.sent(s, entries[s], false);
  ASSERT_TRUE(acks.base_for(10, 60, cache));
  EXPECT_EQ(acks.base_for(10, 60, cache)->sequence, 0u);
  EXPECT_TRUE(acks.acknowledge(7));
  EXPECT_TRUE(acks.acknowledge(5));
  EXPECT_EQ(acks.base_for(10, 60, cache)->sequence, 7u);
  EXPECT_EQ(acks.base_for(10, 60, cache)->entry, entries[7]);
  // The window: 7 is a base for frames up to 38, not 39 (32 back).
  EXPECT_TRUE(acks.base_for(38, 60, cache));
  EXPECT_EQ(acks.base_for(39, 60, cache), std::nullopt);
  for (std::uint64_t s = 10; s < 40; ++s) acks.sent(s, entries[s], false);
  EXPECT_EQ(acks.base_for(40, 60, cache), std::nullopt);  // 7 and 5 overwritten or too old
  // The key interval: 60 frames after the key frame at 0, the next must be a key.
  acks.acknowledge(39);
  EXPECT_TRUE(acks.base_for(59, 60, cache));
  EXPECT_EQ(acks.base_for(60, 60, cache), std::nullopt);
  // An acknowledgement of a frame recorded with no integers kept (entry 0) is no base.
  acks.sent(40, 0, true);
  EXPECT_FALSE(acks.acknowledge(40));
}

TEST(CompactDeltaPatchTest, ADeltaPatchedForAnotherSubscriberIsTheDeltaEncodedForIt) {
  const Asset rig = make_test_asset("Rig");
  protocol::CompactRangeBuilder ranges(rig.skeleton.joint_count());
  std::vector<Pose> poses;
  for (const double t : {0.0, 0.4, 0.9}) {
    poses.push_back(reference_pose(rig.clips[0], rig.skeleton, t));
    ranges.add(poses.back().local);
  }
  const protocol::CompactScheme scheme = ranges.build();
  std::vector<protocol::QuantizedJoint> base(scheme.joint_count()), now(scheme.joint_count());
  protocol::quantize_pose(scheme, poses[0].local, {}, base);
  protocol::quantize_pose(scheme, poses[2].local, {}, now);
  flatbuffers::FlatBufferBuilder shared, mine;
  protocol::encode_compact_pose_frame(shared, {0, 0, 9, 99, 0.9, nullptr}, scheme, now, {},
                                      {0, base});
  protocol::encode_compact_pose_frame(mine, {5, 77, 9, 99, 0.9, nullptr}, scheme, now, {},
                                      {70, base});
  std::vector<std::uint8_t> patched(shared.GetBufferPointer(),
                                    shared.GetBufferPointer() + shared.GetSize());
  const std::optional<protocol::FrameHeaderOffsets> at = protocol::locate_frame_header(patched);
  ASSERT_TRUE(at);
  ASSERT_NE(at->compact_base, 0u);
  protocol::patch_frame_header(patched, *at, 5, 77, 70);
  EXPECT_EQ(patched, std::vector<std::uint8_t>(mine.GetBufferPointer(),
                                               mine.GetBufferPointer() + mine.GetSize()));
  // A key frame has no compact_base to patch.
  flatbuffers::FlatBufferBuilder key;
  protocol::encode_compact_pose_frame(key, {0, 0, 9, 99, 0.9, nullptr}, scheme, now, {});
  const auto key_at = protocol::locate_frame_header(key.GetBufferSpan());
  ASSERT_TRUE(key_at);
  EXPECT_EQ(key_at->compact_base, 0u);
}

// The tick's delta work, driven as run_tick() drives it (choose bases, encode the key frame and
// the group's deltas, record, hand out heads, acknowledge), allocates nothing once warmed up.
TEST(TickAllocationTest, TheDeltaPassAllocatesNothingOnceWarm) {
  const Asset rig = make_test_asset("Rig");
  protocol::CompactRangeBuilder ranges(rig.skeleton.joint_count());
  std::vector<Pose> poses;
  constexpr std::uint64_t kTicks = 400;
  for (std::uint64_t t = 0; t < kTicks; ++t) {
    poses.push_back(reference_pose(rig.clips[0], rig.skeleton, double(t % 100) * 0.01));
    ranges.add(poses.back().local);
  }
  const auto scheme = std::make_shared<const protocol::CompactScheme>(ranges.build());
  server::SubscriptionTable table;
  std::vector<server::SubscriptionRef> refs;
  for (int i = 0; i < 4; ++i) {
    server::Subscription sub;
    sub.compact = scheme;
    sub.acks = std::make_unique<server::CompactAcks>();
    refs.push_back(table.add(std::move(sub)));
  }
  const std::vector<std::uint32_t> joints = {0, 1, 2, 3};
  server::CompactDeltas deltas;
  server::BufferPool pool, heads;
  server::SharedFramePool frames;
  server::TickPlan plan;
  std::vector<protocol::QuantizedJoint> quantized(scheme->joint_count());
  std::vector<server::Message> sent;
  sent.reserve(8);
  std::size_t warm_allocations = 0;
  std::uint64_t warm_deltas = 0, warm_bodies = 0;
  for (std::uint64_t tick = 0; tick < kTicks; ++tick) {
    if (tick == kTicks / 2) {
      warm_deltas = deltas.delta_frames();
      warm_bodies = deltas.delta_bodies();
      g_allocations = 0;
      g_count_allocations = true;
    }
    server::TickPlan::Group group;
    group.clip_time_s = double(tick % 100) * 0.01;
    group.compact = scheme.get();
    group.leader = refs[0];
    group.joints = &joints;
    group.members = std::uint32_t(refs.size());
    plan.groups.clear();
    plan.groups.push_back(group);
    plan.due.clear();
    plan.acking.clear();
    for (const server::SubscriptionRef ref : refs) {
      plan.acking.push_back(std::uint32_t(plan.due.size()));
      plan.due.push_back({ref, 1, 0, server::CompactDeltas::kKeyFrame, 0});
    }
    deltas.choose_bases(plan, table, tick);
    const server::FrameFields fields{tick,   0,    group.clip_time_s, protocol::Space::Local,
                                     joints, true, scheme.get(),      nullptr};
    server::SharedFrame& key = frames.acquire();
    server::encode_shared_frame({poses[tick].local, {}, {}}, fields, pool, quantized, key);
    deltas.encode_group(0, fields, quantized, {}, pool, frames);
    deltas.record_sent(plan, table);
    for (const server::TickPlan::Due& due : plan.due) {
      server::Subscription& sub = *table.find(due.ref);
      server::SharedFrame* delta = deltas.frame_of(due.delta);
      sent.push_back(delta ? delta->head_for(sub.id, sub.sequence, due.compact_base, heads)
                           : key.head_for(sub.id, sub.sequence, heads));
      sent.push_back(delta ? delta->tail_view() : key.tail_view());
      sub.acks->acknowledge(sub.sequence++);  // the client decoded it
    }
    sent.clear();  // written: the views go back
    key.release();
    deltas.release_frames();
  }
  g_count_allocations = false;
  warm_allocations = g_allocations;
  EXPECT_EQ(warm_allocations, 0u);
  // It did the work: deltas after the first frames, one body for the four members of each.
  const std::uint64_t delta_frames = deltas.delta_frames() - warm_deltas;
  const std::uint64_t bodies = deltas.delta_bodies() - warm_bodies;
  EXPECT_GE(delta_frames, 4 * (kTicks / 2) * 9 / 10);
  EXPECT_EQ(bodies * 4, delta_frames);
  EXPECT_GT(deltas.cache().entries(), 0u);
  EXPECT_LE(deltas.cache().entries(), server::QuantizedFrameCache::kMaxAgeTicks);
}

}  // namespace
}  // namespace inbetween::testing
