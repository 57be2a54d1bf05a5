// The server as a node of a NATS cluster (schema/README.md, "A cluster on NATS"), in-process
// against a real nats-server on a free loopback port, with cnats as the client: list, create,
// frames checked against the reference evaluator, playback changes, describe, removal, budgets,
// heartbeats, and malformed requests answered with an Error.
#include <gtest/gtest.h>

#include "inbetween/server/metrics.h"
#include "server/nats_support.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

constexpr const char* kPrefix = "t";

std::vector<std::uint8_t> subscribe_request(const std::string& clip, const std::string& character,
                                            std::uint32_t request_id, float rate = 1.0f) {
  flatbuffers::FlatBufferBuilder b;
  const auto clip_name = b.CreateString(clip);
  const auto name = character.empty() ? flatbuffers::Offset<flatbuffers::String>()
                                      : b.CreateString(character);
  protocol::SubscribeBuilder s(b);
  s.add_clip(clip_name);
  s.add_rate(rate);
  s.add_character(name);
  protocol::finish_envelope(b, request_id, s.Finish());
  return without_prefix(b);
}

template <class Build>
std::vector<std::uint8_t> message(std::uint32_t request_id, Build build) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, request_id, build(b));
  return without_prefix(b);
}

class NatsNodeTest : public ::testing::Test {
 protected:
  void start(server::ServerConfig config = test_config()) {
    if (nats_server_program().empty()) {
      GTEST_SKIP() << "nats-server is not installed (Debian package nats-server; scripts/setup "
                      "installs it)";
    }
    nats_ = start_nats_server(dir_.path(), "single");
    ASSERT_NE(nats_, nullptr);
    config.nats_servers = {nats_->url()};
    config.nats_prefix = kPrefix;
    asset_ = make_test_asset();
    server_ = std::make_unique<TestServer>(library_of({make_test_asset()}), config);
    ASSERT_TRUE(server_->ok());
    client_ = std::make_unique<NatsTestClient>(nats_->url());
    ASSERT_TRUE(client_->ok());
    // The server's first heartbeat follows its subscriptions.
    const std::size_t heartbeats = client_->subscribe("t.heartbeat");
    ASSERT_TRUE(client_->next(heartbeats, 3s)) << "no heartbeat from the server";
  }

  // A request whose reply must verify; the reply's envelope.
  VerifiedMessage ask(const std::string& subject, const std::vector<std::uint8_t>& data) {
    std::optional<std::vector<std::uint8_t>> reply = client_->request(subject, data);
    if (!reply) {
      ADD_FAILURE() << "no reply on " << subject;
      return {};
    }
    return verify_nats_message(*reply);
  }

  void expect_error(const std::string& subject, const std::vector<std::uint8_t>& data,
                    protocol::ErrorCode code, const std::string& text) {
    VerifiedMessage reply = ask(subject, data);
    ASSERT_NE(reply.envelope, nullptr);
    const protocol::Error* error = reply.envelope->message_as_Error();
    ASSERT_NE(error, nullptr) << "on " << subject << ": "
                              << protocol::message_name(reply.envelope->message_type());
    EXPECT_EQ(error->code(), code) << error->message()->str();
    EXPECT_NE(error->message()->str().find(text), std::string::npos) << error->message()->str();
  }

  TempDir dir_{"nats"};
  Asset asset_;
  std::unique_ptr<NatsServerProcess> nats_;
  std::unique_ptr<TestServer> server_;
  std::unique_ptr<NatsTestClient> client_;
};

TEST_F(NatsNodeTest, ListsClips) {
  start();
  if (IsSkipped()) return;
  VerifiedMessage reply = ask("t.clips", message(7, [](auto& b) {
                                return protocol::CreateListClips(b);
                              }));
  ASSERT_NE(reply.envelope, nullptr);
  EXPECT_EQ(reply.envelope->request_id(), 7u);
  const protocol::ClipList* list = reply.envelope->message_as_ClipList();
  ASSERT_NE(list, nullptr);
  ASSERT_EQ(list->clips()->size(), 2u);
  EXPECT_EQ(list->clips()->Get(0)->name()->str(), "Rig/move");
  EXPECT_EQ(list->clips()->Get(0)->joint_count(), 4u);
}

TEST_F(NatsNodeTest, CreatesWatchesChangesAndRemovesACharacter) {
  start();
  if (IsSkipped()) return;
  const std::size_t frames = client_->subscribe("t.character.hero.frames");
  VerifiedMessage created = ask("t.create", subscribe_request("Rig/move", "hero", 3));
  ASSERT_NE(created.envelope, nullptr);
  EXPECT_EQ(created.envelope->request_id(), 3u);
  const protocol::Subscribed* subscribed = created.envelope->message_as_Subscribed();
  ASSERT_NE(subscribed, nullptr) << protocol::message_name(created.envelope->message_type());
  ASSERT_NE(subscribed->character(), nullptr);
  EXPECT_EQ(subscribed->character()->str(), "hero");
  EXPECT_EQ(subscribed->clip()->str(), "Rig/move");
  EXPECT_EQ(subscribed->joints()->size(), 4u);
  const std::uint32_t id = subscribed->subscription_id();

  // Frames: the reference evaluator's pose at each frame's clip time, sequences one by one,
  // clip time advancing by whole ticks (100 Hz, rate 1).
  const Clip& clip = asset_.clips[0];
  std::optional<std::uint64_t> last_sequence;
  double last_time = -1.0;
  for (int i = 0; i < 30; ++i) {
    std::optional<NatsReceived> frame = client_->next(frames);
    ASSERT_TRUE(frame) << "frame " << i << " did not arrive";
    VerifiedMessage m = verify_nats_message(frame->data);
    ASSERT_NE(m.envelope, nullptr);
    const protocol::PoseFrame* pose = m.envelope->message_as_PoseFrame();
    ASSERT_NE(pose, nullptr) << protocol::message_name(m.envelope->message_type());
    EXPECT_EQ(pose->subscription_id(), id);
    if (last_sequence) {
      EXPECT_EQ(pose->sequence(), *last_sequence + 1);
      // A whole number of ticks (a loaded machine may skip one), at least one.
      const double ticks = (pose->clip_time() - last_time) / 0.01;
      EXPECT_GE(ticks, 1.0 - 1e-6);
      EXPECT_NEAR(ticks, std::round(ticks), 1e-6);
    }
    last_sequence = pose->sequence();
    last_time = pose->clip_time();
    const Pose want = reference_pose(clip, asset_.skeleton, pose->clip_time());
    ASSERT_EQ(pose->local()->size(), 4u);
    for (std::uint32_t j = 0; j < 4; ++j) {
      const Transform got = protocol::from_wire(*pose->local()->Get(j));
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(got.translation[c], want.local[j].translation[c], kPositionTolerance);
        EXPECT_NEAR(got.scale[c], want.local[j].scale[c], kPositionTolerance);
      }
      for (int c = 0; c < 4; ++c) {
        EXPECT_NEAR(got.rotation[c], want.local[j].rotation[c], kRotationTolerance);
      }
    }
  }

  // A watcher that joins late asks describe (with anything, even nothing).
  VerifiedMessage described = ask("t.character.hero.describe", {});
  ASSERT_NE(described.envelope, nullptr);
  ASSERT_NE(described.envelope->message_as_Subscribed(), nullptr);
  EXPECT_EQ(described.envelope->message_as_Subscribed()->character()->str(), "hero");

  // Pause and seek: the clip time holds at the seek time.
  VerifiedMessage changed = ask("t.character.hero.control", message(9, [](auto& b) {
                                  protocol::ChangePlaybackBuilder c(b);
                                  c.add_paused(true);
                                  c.add_seek_time(0.75);
                                  return c.Finish();
                                }));
  ASSERT_NE(changed.envelope, nullptr);
  const protocol::PlaybackChanged* playback = changed.envelope->message_as_PlaybackChanged();
  ASSERT_NE(playback, nullptr) << protocol::message_name(changed.envelope->message_type());
  EXPECT_EQ(changed.envelope->request_id(), 9u);
  EXPECT_TRUE(playback->paused());
  EXPECT_DOUBLE_EQ(playback->time(), 0.75);
  std::this_thread::sleep_for(50ms);
  (void)client_->take_all(frames);
  for (int i = 0; i < 5; ++i) {
    std::optional<NatsReceived> frame = client_->next(frames);
    ASSERT_TRUE(frame);
    VerifiedMessage m = verify_nats_message(frame->data);
    ASSERT_NE(m.envelope, nullptr);
    ASSERT_NE(m.envelope->message_as_PoseFrame(), nullptr);
    EXPECT_DOUBLE_EQ(m.envelope->message_as_PoseFrame()->clip_time(), 0.75);
  }
  expect_error("t.character.hero.control", message(10, [](auto& b) {
                 return protocol::CreateChangePlayback(b, 0);
               }),
               protocol::ErrorCode::BadRequest, "changes nothing");

  // /metrics counts it and the frames published for it.
  {
    const server::ServerSnapshot s = server_->server().snapshot();
    EXPECT_TRUE(s.nats);
    EXPECT_EQ(s.characters, 1u);
    EXPECT_GE(s.nats_frames_published, 30u);
    EXPECT_EQ(s.nats_takeovers, 0u);
    const std::string text = server::render_metrics(s);
    EXPECT_NE(text.find("\ninbetween_characters 1\n"), std::string::npos) << text;
    EXPECT_NE(text.find("inbetween_nats_frames_published_total "), std::string::npos);
  }
  // A second character of the same name is refused; removal ends the frames.
  expect_error("t.create", subscribe_request("Rig/move", "hero", 4), protocol::ErrorCode::BadRequest,
               "already live");
  VerifiedMessage removed = ask("t.character.hero.control", message(11, [](auto& b) {
                                  return protocol::CreateUnsubscribe(b, 0);
                                }));
  ASSERT_NE(removed.envelope, nullptr);
  ASSERT_NE(removed.envelope->message_as_Unsubscribed(), nullptr)
      << protocol::message_name(removed.envelope->message_type());
  std::this_thread::sleep_for(50ms);
  (void)client_->take_all(frames);
  EXPECT_FALSE(client_->next(frames, 300ms)) << "a frame after the character ended";
  EXPECT_EQ(server_->server().snapshot().subscriptions, 0u);
  EXPECT_EQ(server_->server().snapshot().characters, 0u);
  // And the name is free again.
  VerifiedMessage again = ask("t.create", subscribe_request("Rig/still", "hero", 5));
  ASSERT_NE(again.envelope, nullptr);
  EXPECT_NE(again.envelope->message_as_Subscribed(), nullptr);
}

TEST_F(NatsNodeTest, NamesACharacterWhenAskedTo) {
  start();
  if (IsSkipped()) return;
  VerifiedMessage created = ask("t.create", subscribe_request("Rig/move", "", 1));
  ASSERT_NE(created.envelope, nullptr);
  const protocol::Subscribed* subscribed = created.envelope->message_as_Subscribed();
  ASSERT_NE(subscribed, nullptr);
  ASSERT_NE(subscribed->character(), nullptr);
  const std::string name = subscribed->character()->str();
  EXPECT_FALSE(name.empty());
  const std::size_t frames = client_->subscribe("t.character." + name + ".frames");
  EXPECT_TRUE(client_->next(frames)) << "no frame on " << name;
}

TEST_F(NatsNodeTest, AnswersBadRequestsWithErrors) {
  start();
  if (IsSkipped()) return;
  const std::vector<std::uint8_t> garbage = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  expect_error("t.create", garbage, protocol::ErrorCode::MalformedMessage, "not a valid Envelope");
  expect_error("t.clips", {}, protocol::ErrorCode::MalformedMessage, "not a valid Envelope");
  expect_error("t.create", message(1, [](auto& b) { return protocol::CreateListClips(b); }),
               protocol::ErrorCode::BadRequest, "takes Subscribe");
  expect_error("t.create", subscribe_request("nope", "x", 2), protocol::ErrorCode::UnknownClip,
               "no clip named 'nope'");
  expect_error("t.create", subscribe_request("Rig/move", "a.b", 3), protocol::ErrorCode::BadRequest,
               "character name 'a.b'");
  expect_error("t.create", subscribe_request("Rig/move", "fast", 4, 5000.0f),
               protocol::ErrorCode::BadRate, "playback rate");
  // A body over the message limit is refused before it is read.
  expect_error("t.create", std::vector<std::uint8_t>(70 * 1024, 0),
               protocol::ErrorCode::MessageTooLarge, "over this server's limit");
  // A character's control subject: garbage and a message it does not take.
  VerifiedMessage created = ask("t.create", subscribe_request("Rig/move", "c1", 5));
  ASSERT_NE(created.envelope, nullptr);
  ASSERT_NE(created.envelope->message_as_Subscribed(), nullptr);
  expect_error("t.character.c1.control", garbage, protocol::ErrorCode::MalformedMessage,
               "not a valid Envelope");
  expect_error("t.character.c1.control",
               message(6, [](auto& b) { return protocol::CreateListClips(b); }),
               protocol::ErrorCode::BadRequest, "takes ChangePlayback or Unsubscribe");
  // The server still serves.
  const std::size_t frames = client_->subscribe("t.character.c1.frames");
  EXPECT_TRUE(client_->next(frames));
}

// `serve --listen off --nats URL`: no TCP port at all, and the cluster works as before.
TEST_F(NatsNodeTest, ANodeWithoutATcpPortServesThroughNatsAlone) {
  server::ServerConfig config = test_config();
  config.tcp = false;
  start(config);
  if (IsSkipped()) return;
  EXPECT_EQ(server_->server().port(), 0);
  EXPECT_TRUE(server_->server().loopback_only());
  const std::size_t frames = client_->subscribe("t.character.solo.frames");
  VerifiedMessage created = ask("t.create", subscribe_request("Rig/move", "solo", 1));
  ASSERT_NE(created.envelope, nullptr);
  ASSERT_NE(created.envelope->message_as_Subscribed(), nullptr)
      << protocol::message_name(created.envelope->message_type());
  std::optional<NatsReceived> frame = client_->next(frames);
  ASSERT_TRUE(frame);
  VerifiedMessage m = verify_nats_message(frame->data);
  ASSERT_NE(m.envelope, nullptr);
  EXPECT_NE(m.envelope->message_as_PoseFrame(), nullptr);
}

TEST(NatsConfig, NoTcpPortAndNoClusterIsRefusedSayingWhy) {
  server::ServerConfig config = test_config();
  config.tcp = false;
  Result<std::unique_ptr<server::Server>> created =
      server::Server::create(config, library_of({make_test_asset()}));
  ASSERT_FALSE(created.ok());
  EXPECT_NE(created.error().message.find("--listen off"), std::string::npos)
      << created.error().message;
  EXPECT_NE(created.error().message.find("--nats"), std::string::npos);
}

TEST_F(NatsNodeTest, CharactersCountAgainstTheBudgets) {
  server::ServerConfig config = test_config();
  config.max_joints_per_tick = 6;  // one 4-joint character fits, two do not
  start(config);
  if (IsSkipped()) return;
  VerifiedMessage first = ask("t.create", subscribe_request("Rig/move", "one", 1));
  ASSERT_NE(first.envelope, nullptr);
  EXPECT_NE(first.envelope->message_as_Subscribed(), nullptr);
  expect_error("t.create", subscribe_request("Rig/move", "two", 2), protocol::ErrorCode::OverBudget,
               "max_joints_per_tick");
}

TEST_F(NatsNodeTest, HeartbeatsCarryEachCharactersState) {
  start();
  if (IsSkipped()) return;
  const std::size_t heartbeats = client_->subscribe("t.heartbeat");
  const std::size_t frames = client_->subscribe("t.character.hb.frames");
  VerifiedMessage created = ask("t.create", subscribe_request("Rig/move", "hb", 1, 0.5f));
  ASSERT_NE(created.envelope, nullptr);
  ASSERT_NE(created.envelope->message_as_Subscribed(), nullptr);
  ASSERT_TRUE(client_->next(frames));
  std::this_thread::sleep_for(60ms);
  (void)client_->take_all(heartbeats);
  std::optional<NatsReceived> beat = client_->next(heartbeats, 500ms);
  ASSERT_TRUE(beat) << "no heartbeat within 500 ms (every 50 ms expected)";
  std::optional<NatsReceived> next_beat = client_->next(heartbeats, 500ms);
  ASSERT_TRUE(next_beat);
  const double period_ms =
      std::chrono::duration<double, std::milli>(next_beat->at - beat->at).count();
  EXPECT_NEAR(period_ms, 50.0, 30.0);
  VerifiedMessage m = verify_nats_message(next_beat->data);
  ASSERT_NE(m.envelope, nullptr);
  const protocol::Heartbeat* heartbeat = m.envelope->message_as_Heartbeat();
  ASSERT_NE(heartbeat, nullptr);
  EXPECT_FALSE(heartbeat->draining());
  ASSERT_EQ(heartbeat->characters()->size(), 1u);
  const protocol::CharacterState* state = heartbeat->characters()->Get(0);
  EXPECT_EQ(state->name()->str(), "hb");
  EXPECT_FLOAT_EQ(state->rate(), 0.5f);
  EXPECT_FALSE(state->paused());
  // The state's time is the clip time at its wall clock: compare with a frame's time_ns there.
  timespec now{};
  clock_gettime(CLOCK_REALTIME, &now);
  const double age_s = double(std::int64_t(now.tv_sec) * 1'000'000'000 + now.tv_nsec -
                              heartbeat->wall_clock_ns()) * 1e-9;
  EXPECT_GT(age_s, -0.05);
  EXPECT_LT(age_s, 0.5);
  // The request it carries is the Subscribe it was made from.
  VerifiedMessage request = verify_nats_message(
      std::vector<std::uint8_t>(state->request()->begin(), state->request()->end()));
  ASSERT_NE(request.envelope, nullptr);
  ASSERT_NE(request.envelope->message_as_Subscribe(), nullptr);
  EXPECT_EQ(request.envelope->message_as_Subscribe()->clip()->str(), "Rig/move");
  EXPECT_GT(state->sequence(), 0u);
  EXPECT_GT(state->time(), 0.0);
}

}  // namespace
}  // namespace inbetween::testing
