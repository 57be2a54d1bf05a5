// The real server on a loopback port, spoken to over real sockets with the C++ client: handshake,
// list, subscriptions, frames against the reference evaluator, playback changes, unsubscribe,
// stats and shutdown.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "inbetween/demo_rig.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

class ServerTest : public ::testing::Test {
 protected:
  ServerTest() : server_(demo_and_rig()), rig_(make_test_asset("Rig")) {}

  const Clip& move() const { return rig_.clips[0]; }

  // The playback time the protocol promises for a frame of a subscription that started at
  // `start` with `rate`, not paused: start + rate · (tick − first tick) / tick_hz.
  double expected_time(const client::Frame& frame, double start, double rate) const {
    return start + rate * double(frame.tick - frame.subscription->tick) / server_.tick_hz();
  }

  TestServer server_;
  Asset rig_;
};

TEST_F(ServerTest, WelcomeDescribesTheServer) {
  ASSERT_TRUE(server_.ok());
  client::Client c = server_.connect();
  const client::ServerInfo& info = c.server();
  EXPECT_EQ(info.name, "inbetween");
  EXPECT_FALSE(info.version.empty());
  EXPECT_EQ(info.protocol_major, protocol::kProtocolMajor);
  EXPECT_EQ(info.protocol_minor, protocol::kProtocolMinor);
  EXPECT_EQ(info.tick_hz, 100.0);
  EXPECT_EQ(info.max_message_bytes, 64u * 1024u);
  EXPECT_EQ(info.max_subscriptions, 1024u);
  // Same host, same monotonic clock: the server's clock reads what ours does, give or take the
  // round trip, and tick 0 was before now.
  const std::int64_t now_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                  std::chrono::steady_clock::now().time_since_epoch())
                                  .count();
  EXPECT_LE(info.clock_ns, now_ns);
  EXPECT_GT(info.clock_ns, now_ns - std::int64_t(5e9));
  EXPECT_LE(info.start_clock_ns, info.clock_ns);
}

TEST_F(ServerTest, ListsEveryClipSortedWithItsDurationAndJointCount) {
  client::Client c = server_.connect();
  Result<std::vector<client::ClipInfo>> clips = c.list_clips();
  ASSERT_TRUE(clips.ok()) << clips.error().message;
  std::vector<std::string> names;
  for (const auto& clip : *clips) names.push_back(clip.name);
  EXPECT_EQ(names, (std::vector<std::string>{"DemoRig/idle", "DemoRig/walk", "DemoRig/wave",
                                             "Rig/move", "Rig/still"}));
  // Rig/move: keys at 0 … 2 s, four joints, two morph weights and one property.
  const client::ClipInfo& rig = (*clips)[3];
  EXPECT_EQ(rig.duration_s, 2.0);
  EXPECT_EQ(rig.start_time_s, 0.0);
  EXPECT_EQ(rig.joint_count, 4u);
  EXPECT_EQ(rig.float_count, 3u);
  // The demo's walk is a 1 s cycle on the 58-joint rig, as demo_rig.h documents.
  EXPECT_EQ((*clips)[1].duration_s, 1.0);
  EXPECT_EQ((*clips)[1].joint_count, 58u);
}

TEST_F(ServerTest, SubscribedCarriesTheWholeSkeleton) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  const client::SubscriptionInfo& info = **sub;
  EXPECT_EQ(info.clip, "Rig/move");
  EXPECT_FALSE(info.reloaded);
  EXPECT_EQ(info.duration_s, 2.0);
  EXPECT_EQ(info.loop, LoopMode::kLoop);
  EXPECT_EQ(info.space, client::Space::kLocal);
  const Skeleton& want = rig_.skeleton;
  ASSERT_EQ(info.skeleton.joint_count(), want.joint_count());
  for (std::size_t j = 0; j < want.joint_count(); ++j) {
    EXPECT_EQ(info.skeleton.joint_names()[j], want.joint_names()[j]);
    EXPECT_EQ(info.skeleton.parents()[j], want.parents()[j]);
    EXPECT_EQ(info.skeleton.rest_pose()[j].translation, want.rest_pose()[j].translation);
    EXPECT_EQ(info.skeleton.rest_pose()[j].rotation, want.rest_pose()[j].rotation);
  }
  EXPECT_EQ(info.joints, (std::vector<std::uint32_t>{0, 1, 2, 3}));
  EXPECT_EQ(info.float_names,
            (std::vector<std::string>{"spine/weights/0", "spine/weights/1", "material.glow"}));
  EXPECT_EQ(info.send_hz, 100.0);
}

TEST_F(ServerTest, FramesEqualTheReferenceEvaluatorAtTheirClipTime) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  options.start_time_s = 0.3;
  options.rate = 3.0f;  // 0.03 s of clip per tick: a 2 s loop wraps within the test
  ASSERT_TRUE(c.subscribe(options).ok());
  std::uint64_t last_tick = 0;
  std::uint64_t last_sequence = 0;
  for (int n = 0; n < 80; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (n > 0) {
      EXPECT_GT(frame->tick, last_tick);
      EXPECT_GT(frame->sequence, last_sequence);
    } else {
      EXPECT_EQ(frame->sequence, 0u);
    }
    last_tick = frame->tick;
    last_sequence = frame->sequence;
    // The clip time is the tick's playback time mapped by the loop mode.
    const double u = expected_time(*frame, 0.3, 3.0);
    EXPECT_NEAR(frame->clip_time_s, map_time(u, 0.0, 2.0, LoopMode::kLoop), 1e-9);
    // Tick N is the instant start + N / hz on the server's clock, exactly.
    EXPECT_NEAR(double(frame->time_ns),
                double(c.server().start_clock_ns) + double(frame->tick) * 1e9 / 100.0, 1.0);
    expect_frame_matches_reference(*frame, move(), rig_.skeleton);
  }
}

TEST_F(ServerTest, DemoFramesEqualTheReferenceEvaluator) {
  const Asset demo = demo::make_demo_asset();
  client::Client c = server_.connect();
  for (const char* name : {"walk", "wave", "idle"}) {
    client::SubscribeOptions options;
    options.clip = std::string("DemoRig/") + name;
    options.rate = 7.0f;  // covers most of each clip in a few frames
    ASSERT_TRUE(c.subscribe(options).ok());
  }
  int checked = 0;
  while (checked < 60) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    const std::string clip_name = frame->subscription->clip.substr(8);
    const auto clip = std::find_if(demo.clips.begin(), demo.clips.end(),
                                   [&](const Clip& c2) { return c2.name() == clip_name; });
    ASSERT_NE(clip, demo.clips.end());
    expect_frame_matches_reference(*frame, *clip, demo.skeleton);
    ++checked;
  }
}

TEST_F(ServerTest, ModelSpaceFramesAreTheReferenceLocalToModelOfTheRequestedJoints) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  options.space = client::Space::kModel;
  options.joints = {"arm", "root", "tail"};
  options.rate = 2.5f;
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  EXPECT_EQ((*sub)->joints, (std::vector<std::uint32_t>{2, 0, 3}));
  for (int n = 0; n < 30; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    ASSERT_TRUE(frame->local.empty());
    ASSERT_EQ(frame->model.size(), 3u);
    const Pose pose = reference_pose(move(), rig_.skeleton, frame->clip_time_s);
    std::vector<glm::mat4> model(4);
    local_to_model(rig_.skeleton, pose.local, model);
    for (std::size_t k = 0; k < 3; ++k) {
      for (int col = 0; col < 4; ++col) {
        for (int row = 0; row < 4; ++row) {
          EXPECT_NEAR(frame->model[k][col][row], model[(*sub)->joints[k]][col][row], 1e-4f)
              << "joint " << (*sub)->joints[k] << " element " << col << "," << row;
        }
      }
    }
  }
}

TEST_F(ServerTest, AJointSubsetStreamsThoseJointsInTheRequestedOrder) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  options.joints = {"tail", "spine"};
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  EXPECT_EQ((*sub)->joints, (std::vector<std::uint32_t>{3, 1}));
  for (int n = 0; n < 10; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    ASSERT_EQ(frame->local.size(), 2u);
    expect_frame_matches_reference(*frame, move(), rig_.skeleton);
  }
}

TEST_F(ServerTest, ASendRateBelowTheTickRateSpacesFramesEvenly) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  options.send_hz = 25.0;  // every 4th tick at 100 Hz
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok());
  EXPECT_EQ((*sub)->send_hz, 25.0);
  std::optional<client::Frame> previous = next_frame(c);
  ASSERT_TRUE(previous);
  EXPECT_EQ(previous->tick, (*sub)->tick);
  for (int n = 0; n < 6; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    EXPECT_EQ((frame->tick - previous->tick) % 4, 0u);
    EXPECT_EQ(frame->sequence, previous->sequence + (frame->tick - previous->tick) / 4);
    previous = std::move(frame);
  }
}

TEST_F(ServerTest, LoopModesMapThePlaybackTimeOntoTheClip) {
  client::Client c = server_.connect();
  struct Case {
    LoopMode loop;
    double start;
    float rate;
  };
  const Case cases[] = {{LoopMode::kClamp, 1.9, 1.0f},
                        {LoopMode::kPingPong, 1.8, 4.0f},
                        {LoopMode::kLoop, 0.1, -2.0f}};
  std::map<std::uint32_t, Case> by_id;
  for (const Case& k : cases) {
    client::SubscribeOptions options;
    options.clip = "Rig/move";
    options.loop = k.loop;
    options.start_time_s = k.start;
    options.rate = k.rate;
    Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
    ASSERT_TRUE(sub.ok());
    by_id[(*sub)->id] = k;
  }
  bool clamped_at_end = false;
  for (int n = 0; n < 90; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    const Case& k = by_id.at(frame->subscription->id);
    const double u = expected_time(*frame, k.start, k.rate);
    EXPECT_NEAR(frame->clip_time_s, map_time(u, 0.0, 2.0, k.loop), 1e-9);
    EXPECT_GE(frame->clip_time_s, 0.0);
    EXPECT_LE(frame->clip_time_s, 2.0);
    if (k.loop == LoopMode::kClamp && frame->clip_time_s == 2.0) clamped_at_end = true;
    expect_frame_matches_reference(*frame, move(), rig_.skeleton);
  }
  EXPECT_TRUE(clamped_at_end);
}

TEST_F(ServerTest, PauseSeekAndRateApplyFromTheTickTheAnswerNames) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok());
  const std::uint32_t id = (*sub)->id;
  ASSERT_TRUE(next_frame(c));

  // Collects frames from tick `from` on and checks each against time(tick).
  auto check_frames = [&](std::uint64_t from, auto time_of_tick) {
    int seen = 0;
    while (seen < 8) {
      std::optional<client::Frame> frame = next_frame(c);
      ASSERT_TRUE(frame);
      if (frame->tick < from) continue;  // sampled before the change took effect
      EXPECT_NEAR(frame->clip_time_s,
                  map_time(time_of_tick(frame->tick), 0.0, 2.0, LoopMode::kLoop), 1e-9)
          << "tick " << frame->tick;
      expect_frame_matches_reference(*frame, move(), rig_.skeleton);
      ++seen;
    }
  };

  client::PlaybackChange pause;
  pause.paused = true;
  Result<client::PlaybackState> paused = c.change_playback(id, pause);
  ASSERT_TRUE(paused.ok()) << paused.error().message;
  EXPECT_TRUE(paused->paused);
  EXPECT_EQ(paused->rate, 1.0f);
  // The time reached at the pause tick, playing at rate 1 since the subscription's first tick.
  EXPECT_NEAR(paused->time_s, double(paused->tick - (*sub)->tick) / 100.0, 1e-9);
  check_frames(paused->tick, [&](std::uint64_t) { return paused->time_s; });

  client::PlaybackChange seek;
  seek.seek_time_s = 0.25;
  Result<client::PlaybackState> sought = c.change_playback(id, seek);
  ASSERT_TRUE(sought.ok());
  EXPECT_EQ(sought->time_s, 0.25);
  EXPECT_TRUE(sought->paused);
  check_frames(sought->tick, [](std::uint64_t) { return 0.25; });

  client::PlaybackChange play;
  play.paused = false;
  play.rate = -1.5f;
  Result<client::PlaybackState> playing = c.change_playback(id, play);
  ASSERT_TRUE(playing.ok());
  EXPECT_FALSE(playing->paused);
  EXPECT_EQ(playing->rate, -1.5f);
  EXPECT_EQ(playing->time_s, 0.25);
  check_frames(playing->tick, [&](std::uint64_t tick) {
    return 0.25 - 1.5 * double(tick - playing->tick) / 100.0;
  });
}

TEST_F(ServerTest, NoFrameOfASubscriptionFollowsTheUnsubscribedAnswer) {
  // At the message level, so that the client library's own filtering cannot hide a late frame.
  Result<client::MessageStream> stream =
      client::MessageStream::connect({"127.0.0.1", server_.port()}, 3s);
  ASSERT_TRUE(stream.ok());
  auto send = [&](flatbuffers::FlatBufferBuilder& b) {
    ASSERT_TRUE(stream->send(b.GetBufferSpan(), 3s).ok());
  };
  auto receive = [&](std::chrono::milliseconds timeout) {
    Result<std::optional<client::ReceivedMessage>> m = stream->receive(timeout);
    EXPECT_TRUE(m.ok());
    return m.ok() ? std::move(*m) : std::nullopt;
  };
  flatbuffers::FlatBufferBuilder hello = hello_message();
  send(hello);
  ASSERT_TRUE(receive(3s));
  for (std::uint32_t rid : {10u, 11u}) {
    flatbuffers::FlatBufferBuilder b;
    protocol::finish_envelope(b, rid, protocol::CreateSubscribe(b, b.CreateString("DemoRig/walk")));
    send(b);
  }
  // Let frames of both flow, then end subscription 1 while its frames are in flight.
  int frames = 0;
  while (frames < 10) {
    std::optional<client::ReceivedMessage> m = receive(3s);
    ASSERT_TRUE(m);
    frames += m->type() == protocol::Message::PoseFrame;
  }
  flatbuffers::FlatBufferBuilder unsubscribe;
  protocol::finish_envelope(unsubscribe, 12, protocol::CreateUnsubscribe(unsubscribe, 1));
  send(unsubscribe);
  bool answered = false;
  int later_frames_of_2 = 0;
  const auto until = std::chrono::steady_clock::now() + 400ms;
  while (std::chrono::steady_clock::now() < until) {
    std::optional<client::ReceivedMessage> m = receive(100ms);
    if (!m) continue;
    if (m->type() == protocol::Message::Unsubscribed) {
      EXPECT_EQ(m->request_id(), 12u);
      EXPECT_EQ(m->envelope().message_as_Unsubscribed()->subscription_id(), 1u);
      answered = true;
    } else if (m->type() == protocol::Message::PoseFrame) {
      const std::uint32_t sub = m->envelope().message_as_PoseFrame()->subscription_id();
      if (answered) {
        EXPECT_NE(sub, 1u) << "a frame of subscription 1 after its Unsubscribed";
        later_frames_of_2 += sub == 2;
      }
    }
  }
  EXPECT_TRUE(answered);
  EXPECT_GT(later_frames_of_2, 10);  // the other subscription streams on
}

TEST_F(ServerTest, PongCarriesTheServersStats) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  ASSERT_TRUE(c.subscribe(options).ok());
  for (int n = 0; n < 20; ++n) ASSERT_TRUE(next_frame(c));
  Result<client::PingResult> pong = c.ping();
  ASSERT_TRUE(pong.ok()) << pong.error().message;
  ASSERT_TRUE(pong->stats.has_value());
  const client::ServerStats& s = *pong->stats;
  EXPECT_GE(s.ticks, 20u);
  EXPECT_EQ(s.connections, 1u);
  EXPECT_EQ(s.subscriptions, 1u);
  EXPECT_GE(s.frames_sent, 20u);
  EXPECT_GE(s.bytes_sent, s.frames_sent * 4 * 40);  // at least the transforms of each frame
  EXPECT_GT(s.tick_time_p50_us, 0.0);
  EXPECT_GE(s.tick_time_p99_us, s.tick_time_p50_us);
  EXPECT_GE(s.tick_time_max_us, s.tick_time_p99_us);
  EXPECT_GT(s.uptime_s, 0.0);
  EXPECT_GE(pong->tick, 20u);
  EXPECT_GT(pong->round_trip.count(), 0);
}

TEST_F(ServerTest, StopSendsShuttingDownAndClosesEveryConnection) {
  client::Client a = server_.connect("a");
  client::Client b = server_.connect("b");
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  ASSERT_TRUE(a.subscribe(options).ok());
  server_.server().stop();
  for (client::Client* c : {&a, &b}) {
    bool told = false;
    for (int n = 0; n < 1000 && !told; ++n) {
      Result<std::optional<client::Event>> event = c->next_event(3s);
      ASSERT_TRUE(event.ok()) << event.error().message;
      ASSERT_TRUE(event->has_value());
      if ((*event)->kind != client::Event::Kind::kServerError) continue;
      EXPECT_EQ((*event)->error.code, protocol::ErrorCode::ShuttingDown);
      EXPECT_TRUE((*event)->error.fatal);
      told = true;
    }
    EXPECT_TRUE(told);
    EXPECT_FALSE(c->is_open());
  }
  server_.stop();  // run() has returned
}

TEST(ServerThreads, APassOnAPoolOfTwoThreadsGivesTheReferenceFramesForEverySubscription) {
  server::ServerConfig config = test_config();
  config.threads = 2;
  TestServer server(demo_and_rig(), config);
  const Asset rig = make_test_asset("Rig");
  const Asset demo = demo::make_demo_asset();
  client::Client c = server.connect();
  // Many instances of a few clips at different times, local and model space mixed.
  for (int i = 0; i < 24; ++i) {
    client::SubscribeOptions options;
    options.clip = i % 2 ? "Rig/move" : "DemoRig/walk";
    options.start_time_s = 0.07 * i;
    options.rate = 0.5f + 0.25f * float(i % 5);
    options.space = i % 3 == 0 ? client::Space::kModel : client::Space::kLocal;
    ASSERT_TRUE(c.subscribe(options).ok());
  }
  for (int n = 0; n < 120; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    const bool is_rig = frame->subscription->clip == "Rig/move";
    const Clip& clip = is_rig ? rig.clips[0] : demo.clips[0];
    const Skeleton& skeleton = is_rig ? rig.skeleton : demo.skeleton;
    if (frame->subscription->space == client::Space::kLocal) {
      expect_frame_matches_reference(*frame, clip, skeleton);
      continue;
    }
    const Pose pose = reference_pose(clip, skeleton, frame->clip_time_s);
    std::vector<glm::mat4> model(skeleton.joint_count());
    local_to_model(skeleton, pose.local, model);
    ASSERT_EQ(frame->model.size(), skeleton.joint_count());
    for (std::size_t j = 0; j < model.size(); ++j) {
      for (int col = 0; col < 4; ++col) {
        for (int row = 0; row < 3; ++row) {
          EXPECT_NEAR(frame->model[j][col][row], model[j][col][row], 1e-4f);
        }
      }
    }
  }
  EXPECT_TRUE(server.log().contains("(2 evaluation threads)"));
}

TEST(ServerLog, APeriodicStatsLineSummarisesTheWindow) {
  server::ServerConfig config = test_config();
  config.stats_interval = 200ms;
  TestServer server(demo_and_rig(), config);
  client::Client c = server.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  ASSERT_TRUE(c.subscribe(options).ok());
  const auto deadline = std::chrono::steady_clock::now() + 3s;
  while (!server.log().contains("1 subscriptions, frames") &&
         std::chrono::steady_clock::now() < deadline) {
    ASSERT_TRUE(next_frame(c));
  }
  const std::string log = server.log().all();
  EXPECT_NE(log.find("stats: tick p50 "), std::string::npos) << log;
  EXPECT_NE(log.find(" ms p99 "), std::string::npos) << log;
  EXPECT_NE(log.find("1 connections, 1 subscriptions, frames "), std::string::npos) << log;
  EXPECT_NE(log.find(" MB/s out"), std::string::npos) << log;
  // Connections and subscriptions are logged too.
  EXPECT_NE(log.find("hello from 'test-client', protocol 1." + std::to_string(protocol::kProtocolMinor)),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("subscription 1 to Rig/move (4 joints, local, loop, rate 1)"),
            std::string::npos)
      << log;
}

}  // namespace
}  // namespace inbetween::testing
