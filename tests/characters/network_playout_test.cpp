// Networked characters over a bad network: the real server, an impaired TCP relay (delay, jitter,
// stalls) and the character driver, with the played-back pose measured against the reference
// evaluator at the playout time.
#include <cmath>
#include <thread>

#include <gtest/gtest.h>

#include "inbetween/characters/character_driver.h"
#include "inbetween/demo_rig.h"
#include "inbetween/reference_evaluator.h"
#include "inbetween/server/server.h"
#include "support/running_server.h"
#include "support/impaired_relay.h"

namespace inbetween::characters {
namespace {

using testing::RunningServer;

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

struct PlayoutErrors {
  double max_translation_m = 0.0;  // over interpolated samples
  double max_rotation_rad = 0.0;
  std::size_t interpolated = 0;
  std::size_t dry = 0;
  std::uint64_t dry_events = 0;
  std::uint64_t frames_lost = 0;
};

// Plays "DemoRig/walk" and "DemoRig/wave" through the relay for run_for at 120 Hz and compares
// each interpolated pose with the reference at the clip time the server clock says.
PlayoutErrors play(const testing::Impairment& impairment, double delay_s,
                   std::chrono::milliseconds run_for) {
  RunningServer server;
  testing::ImpairedRelay relay(server.port(), impairment);
  Result<client::Client> connected = client::Client::connect("127.0.0.1:" +
                                                             std::to_string(relay.port()));
  EXPECT_TRUE(connected.ok()) << (connected ? "" : connected.error().message);
  if (!connected) return {};
  client::Client client = std::move(*connected);
  CharacterOptions options;
  options.clips = {"DemoRig/walk", "DemoRig/wave"};
  options.delay_s = delay_s;
  Result<CharacterDriver> started = CharacterDriver::start(client, options);
  EXPECT_TRUE(started.ok()) << (started ? "" : started.error().message);
  if (!started) return {};
  CharacterDriver driver = std::move(*started);

  const Asset demo = demo::make_demo_asset();
  auto clip_named = [&](const std::string& name) -> const Clip& {
    for (const Clip& c : demo.clips) {
      if ("DemoRig/" + c.name() == name) return c;
    }
    ADD_FAILURE() << name;
    return demo.clips.front();
  };
  const double tick_hz = client.server().tick_hz;
  const double start_clock_s = double(client.server().start_clock_ns) * 1e-9;

  PlayoutErrors errors;
  Pose expected;
  const Clock::time_point end = Clock::now() + run_for;
  for (Clock::time_point t = Clock::now(); t < end; t += 1000000us / 120) {
    std::this_thread::sleep_until(t);
    const Status s = driver.update(Clock::now());
    EXPECT_TRUE(s.ok()) << (s ? "" : s.error().message);
    if (!s) break;
    for (const Character& c : driver.characters()) {
      if (c.state == PlayoutState::kDry) ++errors.dry;
      if (c.state != PlayoutState::kInterpolating) continue;
      ++errors.interpolated;
      // Subscribed with rate 1 from clip time 0 at tick `tick`, looping.
      const Clip& clip = clip_named(c.clip);
      const double first_tick_s = start_clock_s + double(c.subscription->tick) / tick_hz;
      reference::sample_clip(clip, demo.skeleton, driver.playout_time_s() - first_tick_s,
                             LoopMode::kLoop, expected);
      for (std::size_t i = 0; i < c.pose.size(); ++i) {
        const Transform& want = expected.local[c.subscription->joints[i]];
        const Transform& got = c.pose[i];
        errors.max_translation_m = std::max(
            errors.max_translation_m, double(glm::length(got.translation - want.translation)));
        const double dot = std::min(1.0, std::abs(double(glm::dot(got.rotation, want.rotation))));
        errors.max_rotation_rad = std::max(errors.max_rotation_rad, 2.0 * std::acos(dot));
      }
    }
  }
  for (const Character& c : driver.characters()) {
    errors.dry_events += c.buffer.stats().dry_events;
    errors.frames_lost += c.buffer.stats().frames_lost;
  }
  return errors;
}

TEST(NetworkPlayout, JitterIsAbsorbedAndThePoseFollowsTheReference) {
  testing::Impairment impairment;
  impairment.delay = 10ms;
  impairment.jitter = 30ms;
  impairment.stall_every = 0ms;
  const PlayoutErrors e = play(impairment, 0.1, 1500ms);
  RecordProperty("max_translation_m", std::to_string(e.max_translation_m));
  RecordProperty("max_rotation_rad", std::to_string(e.max_rotation_rad));
  EXPECT_GT(e.interpolated, 200u);
  EXPECT_EQ(e.dry_events, 0u) << "a 100 ms buffer must absorb 30 ms of jitter";
  // Interpolating 60 Hz frames of a clip keyed at 30 Hz (and cubic) is close to the clip: the
  // error comes only from key kinks falling between two frames and from float rounding.
  EXPECT_LT(e.max_translation_m, 1e-4);
  EXPECT_LT(e.max_rotation_rad, 5e-3);
}

TEST(NetworkPlayout, StallsLongerThanTheDelayRunTheBufferDryAndAreReported) {
  testing::Impairment impairment;
  impairment.delay = 5ms;
  impairment.jitter = 5ms;
  impairment.stall_every = 500ms;
  impairment.stall_for = 250ms;
  const PlayoutErrors e = play(impairment, 0.05, 1800ms);
  RecordProperty("max_translation_m", std::to_string(e.max_translation_m));
  RecordProperty("max_rotation_rad", std::to_string(e.max_rotation_rad));
  EXPECT_GE(e.dry_events, 1u) << "250 ms stalls must drain a 50 ms buffer";
  EXPECT_GT(e.dry, 0u);
  // Frames delayed by a stall still arrive (TCP loses nothing): once the stream resumes the
  // buffer interpolates again and follows the reference as closely as without stalls.
  EXPECT_GT(e.interpolated, 100u);
  EXPECT_LT(e.max_translation_m, 1e-4);
  EXPECT_LT(e.max_rotation_rad, 5e-3);
}

}  // namespace
}  // namespace inbetween::characters
