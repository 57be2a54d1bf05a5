// The networked-characters state machine (protocol 1.4): characters move idle → walk → wave →
// idle by crossfades they ask the in-process server for, on schedule; the poses they play out
// follow the reference blend (blend::reference_sample_composition on the demo asset) of the
// layers each CompositionChanged reported, at the composition time the pose shows.
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "inbetween/blend/composition.h"
#include "inbetween/blend/reference_blend.h"
#include "inbetween/characters/character_driver.h"
#include "inbetween/demo_rig.h"
#include "support/running_server.h"

namespace inbetween::characters {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

// The client's layers as a composition of the demo asset, for the reference.
blend::Composition reference_of(const std::vector<client::CompositionLayer>& layers,
                                const Asset& asset) {
  std::vector<blend::LayerSpec> specs;
  for (const client::CompositionLayer& layer : layers) {
    blend::LayerSpec spec;
    spec.animation = layer.clip.substr(layer.clip.find('/') + 1);
    spec.weight = layer.weight;
    spec.time_offset_s = layer.time_offset_s;
    spec.rate = layer.rate;
    spec.loop = layer.loop;
    if (layer.fade) {
      spec.fade = blend::Fade{
          layer.fade->start_s, layer.fade->duration_s, layer.fade->from, layer.fade->to,
          layer.fade->smoothstep ? blend::FadeCurve::kSmoothstep : blend::FadeCurve::kLinear};
    }
    specs.push_back(std::move(spec));
  }
  Result<blend::Composition> composition = blend::resolve(specs, asset);
  EXPECT_TRUE(composition.ok()) << composition.error().message;
  return std::move(*composition);
}

TEST(StateMachine, CharactersCrossfadeThroughTheirStatesOnScheduleAndFramesFollow) {
  testing::RunningServer server;
  Result<client::Client> connected =
      client::Client::connect("127.0.0.1:" + std::to_string(server.port()));
  ASSERT_TRUE(connected.ok()) << connected.error().message;
  client::Client client = std::move(*connected);
  CharacterOptions options;
  const double hold_s = 0.35;
  options.states = {{"DemoRig/idle", hold_s}, {"DemoRig/walk", hold_s}, {"DemoRig/wave", hold_s}};
  options.characters = 2;
  options.crossfade_s = 0.2;
  options.delay_s = 0.05;
  Result<CharacterDriver> started = CharacterDriver::start(client, options);
  ASSERT_TRUE(started.ok()) << started.error().message;
  CharacterDriver driver = std::move(*started);
  ASSERT_EQ(driver.characters().size(), 2u);
  EXPECT_EQ(driver.characters()[0].clip, "DemoRig/idle");
  EXPECT_EQ(driver.characters()[1].clip, "DemoRig/walk");  // staggered

  const Asset demo = demo::make_demo_asset();
  // The composition each character started with: its first state's clip alone.
  std::vector<blend::Composition> initial;
  for (const Character& c : driver.characters()) {
    initial.push_back(reference_of(c.subscription->composition, demo));
  }
  double max_translation_m = 0.0, max_rotation_rad = 0.0;
  std::size_t compared = 0, compared_in_fades = 0;
  blend::ComposedPose want;
  const Clock::time_point end = Clock::now() + 1600ms;
  for (Clock::time_point t = Clock::now(); t < end; t += 1000000us / 120) {
    std::this_thread::sleep_until(t);
    const Status s = driver.update(Clock::now());
    ASSERT_TRUE(s.ok()) << s.error().message;
    for (std::size_t k = 0; k < driver.characters().size(); ++k) {
      const Character& c = driver.characters()[k];
      if (c.state != PlayoutState::kInterpolating) continue;
      // The layers in effect at the pose's composition time: the last crossfade started by then.
      const Transition* in_effect = nullptr;
      for (const Transition& tr : c.transitions) {
        if (tr.changed.time_s <= c.clip_time_s) in_effect = &tr;
      }
      // A pose between the last frame before a crossfade and its first frame mixes the two.
      if (!c.transitions.empty() && c.transitions.back().changed.time_s > c.clip_time_s &&
          c.transitions.back().changed.time_s - c.clip_time_s < 0.05) {
        continue;
      }
      const blend::Composition composition =
          in_effect ? reference_of(in_effect->changed.layers, demo) : initial[k];
      blend::reference_sample_composition(composition, demo, c.clip_time_s, want);
      for (std::size_t i = 0; i < c.pose.size(); ++i) {
        const Transform& w = want.local[c.subscription->joints[i]];
        max_translation_m =
            std::max(max_translation_m, double(glm::length(c.pose[i].translation - w.translation)));
        const double dot =
            std::min(1.0, std::abs(double(glm::dot(c.pose[i].rotation, w.rotation))));
        max_rotation_rad = std::max(max_rotation_rad, 2.0 * std::acos(dot));
      }
      ++compared;
      if (in_effect && c.clip_time_s < in_effect->changed.time_s + options.crossfade_s) {
        ++compared_in_fades;
      }
    }
  }
  RecordProperty("max_translation_m", std::to_string(max_translation_m));
  RecordProperty("max_rotation_rad", std::to_string(max_rotation_rad));
  EXPECT_GT(compared, 200u);
  EXPECT_GT(compared_in_fades, 20u);
  // Interpolated 60 Hz frames of a blend whose weights ramp: the error is the interpolation's.
  EXPECT_LT(max_translation_m, 1e-3);
  EXPECT_LT(max_rotation_rad, 1e-2);

  const std::size_t states = options.states.size();
  for (std::size_t k = 0; k < driver.characters().size(); ++k) {
    const Character& c = driver.characters()[k];
    // 1.6 s of 0.35 s states: at least three crossfades, each to the next state, on schedule.
    ASSERT_GE(c.transitions.size(), 3u) << "character " << k;
    double since = 0.0;
    for (std::size_t n = 0; n < c.transitions.size(); ++n) {
      const Transition& tr = c.transitions[n];
      EXPECT_EQ(tr.from, (k + n) % states);
      EXPECT_EQ(tr.to, (k + n + 1) % states);
      // Asked for once the latest frame showed the hold was over: at most a few ticks late.
      EXPECT_GE(tr.changed.time_s, since + hold_s - 1e-9);
      EXPECT_LE(tr.changed.time_s, since + hold_s + 0.1);
      since = tr.changed.time_s;
      // The incoming layer fades in from the crossfade's start; faded-out layers are pruned.
      const client::CompositionLayer& incoming = tr.changed.layers.back();
      EXPECT_EQ(incoming.clip, options.states[tr.to].clip);
      ASSERT_TRUE(incoming.fade.has_value());
      EXPECT_EQ(incoming.fade->start_s, tr.changed.time_s);
      EXPECT_EQ(incoming.fade->duration_s, options.crossfade_s);
      EXPECT_TRUE(incoming.fade->smoothstep);
      // restart: the clip is at its start when the fade starts.
      EXPECT_NEAR(incoming.time_offset_s + incoming.rate * tr.changed.time_s, 0.0, 1e-9);
      EXPECT_LE(tr.changed.layers.size(), 2u);
    }
  }
}

}  // namespace
}  // namespace inbetween::characters
