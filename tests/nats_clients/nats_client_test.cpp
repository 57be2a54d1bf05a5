// NatsClient and CharacterWatch against a real nats-server on loopback and a scripted owner (a
// cnats connection answering the cluster's subjects with messages built by the protocol's own
// encoders), and `inbetween client list|watch --nats` against the same. Skipped when nats-server
// is not installed.
#include "inbetween/nats/nats_client.h"

#include <gtest/gtest.h>
#include <nats/nats.h>

#include <atomic>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "inbetween/protocol/pose_codec.h"
#include "inbetween/protocol/wire.h"
#include "nats_clients/nats_server_process.h"
#include "support/run_command.h"

namespace inbetween::testing {
namespace {

using nats::Duration;
using protocol::Message;

std::span<const std::uint8_t> body_of(const flatbuffers::FlatBufferBuilder& b) {
  return b.GetBufferSpan().subspan(protocol::kSizePrefixBytes);
}

// A skeleton of `joints` joints in a chain, joint k at (k, 0, 0) from its parent.
struct FakeSkeleton {
  std::vector<std::string> names;
  std::vector<std::int32_t> parents;
  std::vector<Transform> rest;
  std::vector<std::uint32_t> frame_joints;
  explicit FakeSkeleton(int joints) {
    for (int k = 0; k < joints; ++k) {
      names.push_back("joint" + std::to_string(k));
      parents.push_back(k - 1);
      Transform t;
      t.translation = glm::vec3(float(k), 0.0f, 0.0f);
      rest.push_back(t);
      frame_joints.push_back(std::uint32_t(k));
    }
  }
};

// A pose server's NATS side, scripted: one character, "hero", owned by it.
class FakeOwner {
 public:
  FakeOwner(const std::string& url, std::string prefix) : prefix_(std::move(prefix)) {
    EXPECT_EQ(natsConnection_ConnectTo(&nc_, url.c_str()), NATS_OK);
    subscribe(prefix_ + ".clips", true, &FakeOwner::on_clips);
    subscribe(prefix_ + ".create", true, &FakeOwner::on_create);
    subscribe(prefix_ + ".character.hero.describe", false, &FakeOwner::on_describe);
    subscribe(prefix_ + ".character.hero.control", false, &FakeOwner::on_control);
    // Listens and never answers: a request here times out.
    subscribe(prefix_ + ".character.mute.describe", false, &FakeOwner::on_nothing);
    EXPECT_EQ(natsConnection_Flush(nc_), NATS_OK);
  }
  ~FakeOwner() {
    for (natsSubscription* s : subscriptions_) {
      natsSubscription_Unsubscribe(s);
      natsSubscription_Destroy(s);
    }
    natsConnection_Close(nc_);
    natsConnection_Destroy(nc_);
  }

  // The character's subscription as the owner describes it from now on.
  void set_subscription(std::uint32_t id, int joints) {
    const std::lock_guard lock(mutex_);
    id_ = id;
    skeleton_ = FakeSkeleton(joints);
  }

  std::vector<std::uint8_t> subscribed(std::uint32_t request_id,
                                       protocol::SubscribedReason reason) const {
    const std::lock_guard lock(mutex_);
    flatbuffers::FlatBufferBuilder b;
    protocol::SubscribedContent c;
    c.subscription_id = id_;
    c.reason = reason;
    c.clip = clip_;
    c.duration_s = 1.5f;
    c.joint_names = skeleton_.names;
    c.parents = skeleton_.parents;
    c.rest_pose = skeleton_.rest;
    c.joints = skeleton_.frame_joints;
    c.send_hz = 60.0;
    c.rate = 1.0f;
    protocol::encode_subscribed(b, request_id, c);
    const auto body = body_of(b);
    return {body.begin(), body.end()};
  }

  // Publishes a frame of subscription id whose joint k has translation (k + value, 0, 0).
  void publish_frame(std::uint32_t id, std::uint64_t sequence, int joints, float value) {
    std::vector<Transform> pose(static_cast<std::size_t>(joints));
    for (int k = 0; k < joints; ++k) {
      pose[static_cast<std::size_t>(k)].translation = glm::vec3(float(k) + value, 0.0f, 0.0f);
    }
    flatbuffers::FlatBufferBuilder b;
    const protocol::FrameHeader header{id, sequence, 100 + sequence, 5000 + std::int64_t(sequence),
                                       double(value)};
    protocol::encode_pose_frame(b, header, std::span<const Transform>(pose), {}, {});
    publish_raw(body_of(b));
  }
  void publish_subscribed_reloaded() {
    publish_raw(subscribed(0, protocol::SubscribedReason::Reloaded));
  }
  void publish_raw(std::span<const std::uint8_t> bytes) {
    EXPECT_EQ(natsConnection_Publish(nc_, (prefix_ + ".character.hero.frames").c_str(),
                                     bytes.data(), int(bytes.size())),
              NATS_OK);
    EXPECT_EQ(natsConnection_Flush(nc_), NATS_OK);
  }

  std::string created_name() const {
    const std::lock_guard lock(mutex_);
    return created_name_;
  }
  std::string created_clip() const {
    const std::lock_guard lock(mutex_);
    return clip_;
  }
  int removes() const { return removes_; }

 private:
  using Handler = void (FakeOwner::*)(natsMsg*, const protocol::Envelope&);
  struct Route {
    FakeOwner* owner;
    Handler handler;
  };

  void subscribe(const std::string& subject, bool queue, Handler handler) {
    routes_.push_back(std::make_unique<Route>(Route{this, handler}));
    natsSubscription* s = nullptr;
    const natsStatus status =
        queue ? natsConnection_QueueSubscribe(&s, nc_, subject.c_str(),
                                              (prefix_ + ".servers").c_str(), &FakeOwner::dispatch,
                                              routes_.back().get())
              : natsConnection_Subscribe(&s, nc_, subject.c_str(), &FakeOwner::dispatch,
                                         routes_.back().get());
    EXPECT_EQ(status, NATS_OK) << subject;
    subscriptions_.push_back(s);
  }

  static void dispatch(natsConnection*, natsSubscription*, natsMsg* msg, void* closure) {
    const Route& route = *static_cast<Route*>(closure);
    std::vector<std::uint8_t> buffer;
    const auto* data = reinterpret_cast<const std::uint8_t*>(natsMsg_GetData(msg));
    Result<const protocol::Envelope*> e = nats::read_nats_message(
        {data, std::size_t(natsMsg_GetDataLength(msg))}, 1u << 20, buffer, natsMsg_GetSubject(msg));
    EXPECT_TRUE(e) << (e ? "" : e.error().message);
    if (e) (route.owner->*route.handler)(msg, **e);
    natsMsg_Destroy(msg);
  }

  void reply(natsMsg* msg, std::span<const std::uint8_t> bytes) {
    EXPECT_EQ(natsConnection_Publish(nc_, natsMsg_GetReply(msg), bytes.data(), int(bytes.size())),
              NATS_OK);
  }

  void on_clips(natsMsg* msg, const protocol::Envelope& e) {
    EXPECT_EQ(e.message_type(), Message::ListClips);
    flatbuffers::FlatBufferBuilder b;
    const auto clips = b.CreateVector(
        std::vector{protocol::CreateClipInfo(b, b.CreateString("Rig/walk"), 1.5f, 3, 0.0f, 0),
                    protocol::CreateClipInfo(b, b.CreateString("Rig/run"), 0.75f, 3, 0.0f, 2)});
    protocol::finish_envelope(b, e.request_id(), protocol::CreateClipList(b, clips));
    reply(msg, body_of(b));
  }

  void on_create(natsMsg* msg, const protocol::Envelope& e) {
    ASSERT_EQ(e.message_type(), Message::Subscribe);
    const protocol::Subscribe& s = *e.message_as_Subscribe();
    const std::string name = s.character() ? s.character()->str() : "";
    if (name == "taken") {
      flatbuffers::FlatBufferBuilder b;
      protocol::finish_envelope(
          b, e.request_id(),
          protocol::CreateError(b, protocol::ErrorCode::BadRequest,
                                b.CreateString("character 'taken' is live in the cluster")));
      reply(msg, body_of(b));
      return;
    }
    {
      const std::lock_guard lock(mutex_);
      created_name_ = name;
      clip_ = s.clip() ? s.clip()->str() : "";
    }
    reply(msg, subscribed(e.request_id(), protocol::SubscribedReason::Subscribed));
  }

  void on_describe(natsMsg* msg, const protocol::Envelope& e) {
    reply(msg, subscribed(e.request_id(), protocol::SubscribedReason::Subscribed));
  }

  void on_control(natsMsg* msg, const protocol::Envelope& e) {
    flatbuffers::FlatBufferBuilder b;
    if (e.message_type() == Message::ChangePlayback) {
      const protocol::ChangePlayback& c = *e.message_as_ChangePlayback();
      protocol::finish_envelope(
          b, e.request_id(),
          protocol::CreatePlaybackChanged(b, id_, 42, c.seek_time().value_or(-1.0),
                                          c.rate().value_or(1.0f), c.paused().value_or(false)));
    } else {
      EXPECT_EQ(e.message_type(), Message::Unsubscribe);
      ++removes_;
      protocol::finish_envelope(b, e.request_id(), protocol::CreateUnsubscribed(b, id_));
    }
    reply(msg, body_of(b));
  }

  void on_nothing(natsMsg*, const protocol::Envelope&) {}

  std::string prefix_;
  natsConnection* nc_ = nullptr;
  std::vector<std::unique_ptr<Route>> routes_;
  std::vector<natsSubscription*> subscriptions_;
  mutable std::mutex mutex_;
  std::uint32_t id_ = 7;
  FakeSkeleton skeleton_{2};
  std::string clip_ = "Rig/walk";
  std::string created_name_;
  std::atomic<int> removes_{0};
};

class NatsClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!NatsServerProcess::available()) {
      GTEST_SKIP() << "nats-server not found at " << kNatsServerPath
                   << " (Debian package nats-server; scripts/setup installs it)";
    }
    nats_ = std::make_unique<NatsServerProcess>();
    ASSERT_TRUE(nats_->ready()) << "nats-server did not listen on port " << nats_->port();
    owner_ = std::make_unique<FakeOwner>(nats_->url(), "test");
  }

  nats::NatsClient connect(const std::string& prefix = "test") {
    nats::NatsOptions o;
    o.servers = nats_->url();
    o.prefix = prefix;
    o.request_timeout = Duration(1000);
    Result<nats::NatsClient> c = nats::NatsClient::connect(o);
    EXPECT_TRUE(c) << (c ? "" : c.error().message);
    return std::move(*c);
  }

  std::unique_ptr<NatsServerProcess> nats_;
  std::unique_ptr<FakeOwner> owner_;
};

TEST_F(NatsClientTest, ListsTheClipsOfWhicheverServerAnswers) {
  nats::NatsClient client = connect();
  Result<std::vector<client::ClipInfo>> clips = client.list_clips();
  ASSERT_TRUE(clips) << clips.error().message;
  ASSERT_EQ(clips->size(), 2u);
  EXPECT_EQ((*clips)[0].name, "Rig/walk");
  EXPECT_FLOAT_EQ(float((*clips)[0].duration_s), 1.5f);
  EXPECT_EQ((*clips)[1].name, "Rig/run");
  EXPECT_EQ((*clips)[1].float_count, 2u);
}

TEST_F(NatsClientTest, CreateSendsTheNameAndClipAndReadsTheSkeleton) {
  nats::NatsClient client = connect();
  client::SubscribeOptions o;
  o.clip = "Rig/run";
  Result<nats::Character> c = client.create(o, "hero");
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(owner_->created_name(), "hero");
  EXPECT_EQ(owner_->created_clip(), "Rig/run");
  EXPECT_EQ(c->name, "hero");
  EXPECT_EQ(c->subscription->id, 7u);
  ASSERT_EQ(c->subscription->skeleton.joint_count(), 2u);
  EXPECT_EQ(c->subscription->skeleton.joint_names()[1], "joint1");
}

TEST_F(NatsClientTest, ARefusalNamesTheErrorCodeAndMessage) {
  nats::NatsClient client = connect();
  client::SubscribeOptions o;
  o.clip = "Rig/walk";
  Result<nats::Character> c = client.create(o, "taken");
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("BadRequest: character 'taken' is live"), std::string::npos)
      << c.error().message;
  EXPECT_EQ(client.last_failure(), nats::RequestFailure::kRefused);
  ASSERT_TRUE(client.last_server_error());
  EXPECT_EQ(client.last_server_error()->code, protocol::ErrorCode::BadRequest);
}

TEST_F(NatsClientTest, NoServerOnThePrefixIsNoResponders) {
  nats::NatsClient client = connect("elsewhere");
  Result<std::vector<client::ClipInfo>> clips = client.list_clips();
  ASSERT_FALSE(clips);
  EXPECT_EQ(client.last_failure(), nats::RequestFailure::kNoResponders);
  EXPECT_NE(clips.error().message.find("no responders on elsewhere.clips"), std::string::npos)
      << clips.error().message;
  // An unknown character: nobody owns its subjects either.
  nats::NatsClient here = connect();
  Result<nats::Character> ghost = here.describe("ghost");
  ASSERT_FALSE(ghost);
  EXPECT_EQ(here.last_failure(), nats::RequestFailure::kNoResponders);
}

TEST_F(NatsClientTest, ASilentListenerTimesOutWithinTheRequestTimeout) {
  nats::NatsClient client = connect();
  const auto start = std::chrono::steady_clock::now();
  Result<nats::Character> c = client.describe("mute");
  const auto waited = std::chrono::steady_clock::now() - start;
  ASSERT_FALSE(c);
  EXPECT_EQ(client.last_failure(), nats::RequestFailure::kTimeout);
  EXPECT_NE(c.error().message.find("within 1000 ms"), std::string::npos) << c.error().message;
  EXPECT_GE(waited, std::chrono::milliseconds(900));
  EXPECT_LT(waited, std::chrono::milliseconds(3000));
}

TEST_F(NatsClientTest, NamesThatAreNotSubjectTokensAreRefusedBeforeSending) {
  nats::NatsClient client = connect();
  for (const char* bad : {"a.b", "", "x*", "sp ace", ">"}) {
    Result<nats::Character> c = client.describe(bad);
    ASSERT_FALSE(c) << bad;
    EXPECT_NE(c.error().message.find("not a subject token"), std::string::npos) << bad;
  }
  nats::NatsOptions o;
  o.servers = nats_->url();
  o.prefix = "bad..prefix";
  Result<nats::NatsClient> c = nats::NatsClient::connect(o);
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("'bad..prefix' is not a subject"), std::string::npos);
}

TEST_F(NatsClientTest, NoNatsServerThereIsAClearConnectError) {
  nats::NatsOptions o;
  o.servers = "nats://127.0.0.1:" + std::to_string(free_loopback_port());
  o.connect_timeout = Duration(500);
  Result<nats::NatsClient> c = nats::NatsClient::connect(o);
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("cannot connect to NATS at " + o.servers), std::string::npos)
      << c.error().message;
}

TEST_F(NatsClientTest, AListOfUrlsConnectsToOneThatIsUp) {
  nats::NatsOptions o;
  o.servers = "nats://127.0.0.1:" + std::to_string(free_loopback_port()) + ", " + nats_->url();
  o.prefix = "test";
  Result<nats::NatsClient> c = nats::NatsClient::connect(o);
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->connected_url(), nats_->url());
  EXPECT_TRUE(c->list_clips());
}

TEST_F(NatsClientTest, WatchDecodesFramesAndFollowsATakeover) {
  nats::NatsClient client = connect();
  Result<nats::CharacterWatch> watch = client.watch("hero");
  ASSERT_TRUE(watch) << watch.error().message;
  EXPECT_EQ(watch->subscription()->id, 7u);
  for (std::uint64_t seq = 10; seq < 13; ++seq) owner_->publish_frame(7, seq, 2, float(seq));
  for (std::uint64_t seq = 10; seq < 13; ++seq) {
    Result<client::Frame> f = watch->next_frame(Duration(2000));
    ASSERT_TRUE(f) << f.error().message;
    EXPECT_EQ(f->sequence, seq);
    EXPECT_EQ(f->tick, 100 + seq);
    EXPECT_EQ(f->time_ns, 5000 + std::int64_t(seq));
    ASSERT_EQ(f->local.size(), 2u);
    EXPECT_FLOAT_EQ(f->local[1].translation.x, 1.0f + float(seq));
  }
  // A new owner: Subscribed (Reloaded) with its own id and a 3-joint skeleton; a frame the old
  // owner still sends with the old id is skipped, the new owner's decode with the new skeleton.
  owner_->set_subscription(9, 3);
  owner_->publish_subscribed_reloaded();
  owner_->publish_frame(7, 13, 2, 13.0f);
  owner_->publish_frame(9, 14, 3, 14.0f);
  Result<client::Frame> f = watch->next_frame(Duration(2000));
  ASSERT_TRUE(f) << f.error().message;
  EXPECT_EQ(f->sequence, 14u);
  EXPECT_EQ(f->subscription->id, 9u);
  ASSERT_EQ(f->local.size(), 3u);
  EXPECT_FLOAT_EQ(f->local[2].translation.x, 16.0f);
  EXPECT_EQ(watch->resubscriptions(), 1u);
  EXPECT_EQ(watch->frames_skipped(), 1u);
}

TEST_F(NatsClientTest, WatchRejectsMalformedAndMismatchedFrames) {
  nats::NatsClient client = connect();
  Result<nats::CharacterWatch> watch = client.watch("hero");
  ASSERT_TRUE(watch) << watch.error().message;
  const std::vector<std::uint8_t> garbage = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  owner_->publish_raw(garbage);
  Result<client::Frame> f = watch->next_frame(Duration(2000));
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("malformed message on the frames of character 'hero'"),
            std::string::npos)
      << f.error().message;
  // Three transforms for a subscription of two joints.
  owner_->publish_frame(7, 1, 3, 0.0f);
  f = watch->next_frame(Duration(2000));
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("carries 3 local transforms, expected 2"), std::string::npos)
      << f.error().message;
  // Nothing more: a timeout naming the character.
  f = watch->next_frame(Duration(200));
  ASSERT_FALSE(f);
  EXPECT_NE(f.error().message.find("no frame of character 'hero' within 200 ms"),
            std::string::npos);
}

TEST_F(NatsClientTest, PlaybackAndRemoveGoToTheOwner) {
  nats::NatsClient client = connect();
  client::PlaybackChange change;
  change.seek_time_s = 0.25;
  change.rate = 2.0f;
  Result<client::PlaybackState> p = client.change_playback("hero", change);
  ASSERT_TRUE(p) << p.error().message;
  EXPECT_EQ(p->tick, 42u);
  EXPECT_DOUBLE_EQ(p->time_s, 0.25);
  EXPECT_FLOAT_EQ(p->rate, 2.0f);
  EXPECT_FALSE(p->paused);
  ASSERT_TRUE(client.remove("hero"));
  EXPECT_EQ(owner_->removes(), 1);
}

// `inbetween client list|watch --nats`, the real executable.
TEST_F(NatsClientTest, CliListsAndWatchesOverNats) {
  const std::string tool = INBETWEEN_TOOL;
  CommandResult list =
      run_command(tool + " client list --nats " + nats_->url() + " --nats-prefix test --timeout 2");
  ASSERT_EQ(list.exit_code, 0);
  EXPECT_EQ(list.out, "Rig/walk\t1.5\t3\t0\nRig/run\t0.75\t3\t2\n");

  // The watcher starts, then frames are published until it has printed its three.
  std::atomic<bool> done{false};
  CommandResult watch;
  std::thread watcher([&] {
    watch = run_command(tool + " client watch hero --nats " + nats_->url() +
                        " --nats-prefix test --create Rig/run --count 3 --json --timeout 5");
    done = true;
  });
  for (std::uint64_t seq = 0; !done && seq < 200; ++seq) {
    owner_->publish_frame(7, seq, 2, 0.5f);
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  watcher.join();
  ASSERT_EQ(watch.exit_code, 0);
  EXPECT_EQ(owner_->created_name(), "hero");
  EXPECT_EQ(owner_->created_clip(), "Rig/run");
  EXPECT_EQ(owner_->removes(), 1);  // --create removes what it created
  std::istringstream lines(watch.out);
  std::string line;
  std::vector<nlohmann::json> frames;
  while (std::getline(lines, line)) frames.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(frames.size(), 3u) << watch.out;
  for (std::size_t k = 1; k < 3; ++k) {
    EXPECT_EQ(frames[k]["sequence"].get<std::uint64_t>(),
              frames[k - 1]["sequence"].get<std::uint64_t>() + 1);
  }
  EXPECT_EQ(frames[0]["clip"], "Rig/run");

  CommandResult both =
      run_command(tool + " client list --nats " + nats_->url() + " --server 127.0.0.1:1 2>&1");
  EXPECT_NE(both.exit_code, 0);
  EXPECT_NE(both.out.find("excludes"), std::string::npos) << both.out;
}

}  // namespace
}  // namespace inbetween::testing
