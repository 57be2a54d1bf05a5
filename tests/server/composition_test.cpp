// Composition subscriptions (protocol 1.4) end to end: the real server, the C++ client, and the
// scalar double-precision reference (blend::reference_sample_composition: every layer sampled by
// the reference evaluator at its clip time, then blend::reference_blend) at each frame's
// composition time. Also ChangeComposition (weights from the next tick, crossfade ramps), the
// errors of malformed requests, budgets, and clients that never name a composition.
#include "inbetween/blend/composition.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "inbetween/blend/reference_blend.h"
#include "inbetween/demo_rig.h"
#include "server_test_support.h"

namespace inbetween::testing {
namespace {

constexpr float kTolerance = 1e-5f;

// The layer of the demo rig's clip (named within the asset for the reference, "DemoRig/NAME" on
// the wire).
struct TestLayer {
  TestLayer(std::string animation_name, float layer_weight = 1.0f, bool is_additive = false,
            double offset_s = 0.0, float layer_rate = 1.0f, LoopMode loop_mode = LoopMode::kLoop,
            std::optional<std::string> root = std::nullopt)
      : animation(std::move(animation_name)),
        weight(layer_weight),
        additive(is_additive),
        time_offset_s(offset_s),
        rate(layer_rate),
        loop(loop_mode),
        mask_root(std::move(root)) {}

  std::string animation;
  float weight = 1.0f;
  bool additive = false;
  double time_offset_s = 0.0;
  float rate = 1.0f;
  LoopMode loop = LoopMode::kLoop;
  std::optional<std::string> mask_root;
  std::optional<blend::Fade> fade;
};

client::CompositionLayer wire_layer(const TestLayer& t) {
  client::CompositionLayer l;
  l.clip = std::string(demo::kDemoAssetName) + "/" + t.animation;
  l.weight = t.weight;
  l.additive = t.additive;
  l.time_offset_s = t.time_offset_s;
  l.rate = t.rate;
  l.loop = t.loop;
  l.mask_root = t.mask_root;
  if (t.fade) {
    l.fade = client::LayerFade{t.fade->start_s, t.fade->duration_s, t.fade->from, t.fade->to,
                               t.fade->curve == blend::FadeCurve::kSmoothstep};
  }
  return l;
}

blend::Composition reference_composition(const std::vector<TestLayer>& layers, const Asset& asset) {
  std::vector<blend::LayerSpec> specs;
  for (const TestLayer& t : layers) {
    blend::LayerSpec s;
    s.animation = t.animation;
    s.weight = t.weight;
    s.mode = t.additive ? blend::BlendMode::kAdditive : blend::BlendMode::kOverride;
    s.time_offset_s = t.time_offset_s;
    s.rate = t.rate;
    s.loop = t.loop;
    s.mask_root = t.mask_root;
    s.fade = t.fade;
    specs.push_back(std::move(s));
  }
  Result<blend::Composition> composition = blend::resolve(specs, asset);
  EXPECT_TRUE(composition.ok()) << composition.error().message;
  return std::move(*composition);
}

client::SubscribeOptions composition_options(const std::vector<TestLayer>& layers) {
  client::SubscribeOptions options;
  for (const TestLayer& t : layers) options.composition.push_back(wire_layer(t));
  return options;
}

// A local-space frame of every joint against the reference blend at its composition time.
void expect_frame_is_reference_blend(const client::Frame& frame,
                                     const blend::Composition& composition, const Asset& asset) {
  blend::ComposedPose want;
  blend::reference_sample_composition(composition, asset, frame.clip_time_s, want);
  const client::SubscriptionInfo& sub = *frame.subscription;
  ASSERT_EQ(frame.local.size(), sub.joints.size());
  for (std::size_t k = 0; k < sub.joints.size(); ++k) {
    const Transform& got = frame.local[k];
    const Transform& ref = want.local[sub.joints[k]];
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(got.translation[c], ref.translation[c], kTolerance)
          << "joint " << sub.joints[k] << " at t=" << frame.clip_time_s;
      EXPECT_NEAR(got.scale[c], ref.scale[c], kTolerance)
          << "joint " << sub.joints[k] << " at t=" << frame.clip_time_s;
    }
    for (int c = 0; c < 4; ++c) {
      EXPECT_NEAR(got.rotation[c], ref.rotation[c], kTolerance)
          << "joint " << sub.joints[k] << " at t=" << frame.clip_time_s;
    }
  }
  EXPECT_TRUE(frame.floats.empty());
}

// The largest difference between a frame and the reference blend of a composition, for telling
// which of two compositions a frame was evaluated with.
double distance_to(const client::Frame& frame, const blend::Composition& composition,
                   const Asset& asset) {
  blend::ComposedPose want;
  blend::reference_sample_composition(composition, asset, frame.clip_time_s, want);
  double worst = 0.0;
  for (std::size_t k = 0; k < frame.local.size(); ++k) {
    const Transform& ref = want.local[frame.subscription->joints[k]];
    for (int c = 0; c < 4; ++c) {
      worst = std::max(worst, double(std::fabs(frame.local[k].rotation[c] - ref.rotation[c])));
    }
    for (int c = 0; c < 3; ++c) {
      worst =
          std::max(worst, double(std::fabs(frame.local[k].translation[c] - ref.translation[c])));
    }
  }
  return worst;
}

class CompositionTest : public ::testing::Test {
 protected:
  CompositionTest() : server_(demo_and_rig()), demo_(demo::make_demo_asset()) {}

  // A joint of the demo rig with children (the mask of an additive layer).
  std::string upper_body_joint() const {
    for (const std::string& name : demo_.skeleton.joint_names()) {
      if (name.find("Spine") != std::string::npos || name.find("spine") != std::string::npos) {
        return name;
      }
    }
    return demo_.skeleton.joint_names()[1];
  }

  // Subscribes and expects a refusal with code.
  void expect_refused(client::Client& c, const client::SubscribeOptions& options,
                      protocol::ErrorCode code, const std::string& text) {
    Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
    ASSERT_FALSE(sub.ok());
    ASSERT_TRUE(c.last_server_error().has_value()) << sub.error().message;
    EXPECT_EQ(c.last_server_error()->code, code) << c.last_server_error()->message;
    EXPECT_NE(c.last_server_error()->message.find(text), std::string::npos)
        << c.last_server_error()->message;
  }

  TestServer server_;
  Asset demo_;
};

TEST_F(CompositionTest, FramesAreTheReferenceBlendOfTheLayers) {
  const std::vector<TestLayer> layers = {
      {"walk", 0.7f},
      {"wave", 0.3f, false, 0.1, 1.0f, LoopMode::kLoop},
      {"idle", 0.5f, true, 0.0, 1.0f, LoopMode::kLoop, upper_body_joint()},
  };
  const blend::Composition reference = reference_composition(layers, demo_);
  client::Client c = server_.connect();
  client::SubscribeOptions options = composition_options(layers);
  options.rate = 1.25f;
  options.start_time_s = 0.3;
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  // Subscribed echoes the layers with the server's names and defaults.
  ASSERT_EQ((*sub)->composition.size(), 3u);
  EXPECT_EQ((*sub)->composition[0].clip, "DemoRig/walk");
  EXPECT_EQ((*sub)->composition[1].time_offset_s, 0.1);
  EXPECT_TRUE((*sub)->composition[2].additive);
  EXPECT_EQ((*sub)->composition[2].mask_root, upper_body_joint());
  EXPECT_EQ((*sub)->clip, "DemoRig/walk");
  EXPECT_EQ((*sub)->joints.size(), demo_.skeleton.joint_count());
  EXPECT_TRUE((*sub)->float_names.empty());
  double first_time = -1.0;
  for (int n = 0; n < 40; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (n == 0) first_time = frame->clip_time_s;
    expect_frame_is_reference_blend(*frame, reference, demo_);
    // The composition's own time line: start_time + rate · ticks / tick_hz, never loop-mapped.
    EXPECT_NEAR(frame->clip_time_s,
                0.3 + 1.25 * double(frame->tick - (*sub)->tick) / server_.tick_hz(), 1e-9);
  }
  EXPECT_NEAR(first_time, 0.3, 1e-9);
}

TEST_F(CompositionTest, ModelSpaceAndJointSelectionsOfABlend) {
  const std::vector<TestLayer> layers = {{"walk", 0.5f}, {"wave", 0.5f}};
  const blend::Composition reference = reference_composition(layers, demo_);
  client::Client c = server_.connect();
  client::SubscribeOptions model = composition_options(layers);
  model.space = client::Space::kModel;
  ASSERT_TRUE(c.subscribe(model).ok());
  client::SubscribeOptions some = composition_options(layers);
  some.joints = {demo_.skeleton.joint_names()[3], demo_.skeleton.joint_names()[0]};
  ASSERT_TRUE(c.subscribe(some).ok());
  int model_frames = 0, selected_frames = 0;
  for (int n = 0; n < 40; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    blend::ComposedPose want;
    blend::reference_sample_composition(reference, demo_, frame->clip_time_s, want);
    if (frame->subscription->space == client::Space::kModel) {
      ++model_frames;
      std::vector<glm::mat4> matrices(want.local.size());
      local_to_model(demo_.skeleton, want.local, matrices);
      ASSERT_EQ(frame->model.size(), matrices.size());
      for (std::size_t j = 0; j < matrices.size(); ++j) {
        for (int col = 0; col < 4; ++col) {
          for (int row = 0; row < 3; ++row) {
            EXPECT_NEAR(frame->model[j][col][row], matrices[j][col][row], 1e-4f) << "joint " << j;
          }
        }
      }
    } else {
      ++selected_frames;
      expect_frame_is_reference_blend(*frame, reference, demo_);
      ASSERT_EQ(frame->subscription->joints, (std::vector<std::uint32_t>{3, 0}));
    }
  }
  EXPECT_GT(model_frames, 5);
  EXPECT_GT(selected_frames, 5);
}

TEST_F(CompositionTest, CompactFramesOfABlendDecodeNearTheReference) {
  const std::vector<TestLayer> layers = {{"walk", 0.6f}, {"wave", 0.4f}};
  const blend::Composition reference = reference_composition(layers, demo_);
  client::Client c = server_.connect();
  client::SubscribeOptions options = composition_options(layers);
  options.encoding = client::Encoding::kCompact;
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  ASSERT_EQ((*sub)->encoding, client::Encoding::kCompact);
  const protocol::CompactScheme& scheme = *(*sub)->compact;
  const double rotation_bound = protocol::rotation_error_bound_rad(scheme.rotation_bits) + 1e-4;
  for (int n = 0; n < 30; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    blend::ComposedPose want;
    blend::reference_sample_composition(reference, demo_, frame->clip_time_s, want);
    for (std::size_t j = 0; j < want.local.size(); ++j) {
      // In double: a float dot product alone rounds to an angle of 1e-3 rad near 1.
      const glm::dquat got(frame->local[j].rotation), ref(want.local[j].rotation);
      const double dot = std::fabs(glm::dot(got, ref)) / (glm::length(got) * glm::length(ref));
      EXPECT_LE(2.0 * std::acos(std::min(1.0, dot)), rotation_bound) << "joint " << j;
      // An override blend stays inside the union of its layers' ranges: a quantisation step.
      for (int a = 0; a < 3; ++a) {
        const double step =
            double(scheme.translation[j].extent[a]) / double((1u << scheme.translation_bits) - 1);
        EXPECT_NEAR(frame->local[j].translation[a], want.local[j].translation[a], step + kTolerance)
            << "joint " << j;
      }
    }
  }
}

TEST_F(CompositionTest, SetLayerWeightTakesEffectFromTheNextTick) {
  std::vector<TestLayer> layers = {{"walk", 1.0f}, {"wave", 0.0f}};
  const blend::Composition before = reference_composition(layers, demo_);
  layers[1].weight = 0.5f;
  const blend::Composition after = reference_composition(layers, demo_);
  client::Client c = server_.connect();
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub =
      c.subscribe(composition_options({{"walk", 1.0f}, {"wave", 0.0f}}));
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  ASSERT_TRUE(next_frame(c));
  Result<client::CompositionState> changed =
      c.change_composition((*sub)->id, client::CompositionChange::set_weight(1, 0.5f));
  ASSERT_TRUE(changed.ok()) << changed.error().message;
  ASSERT_EQ(changed->layers.size(), 2u);
  EXPECT_EQ(changed->layers[1].weight, 0.5f);
  int new_frames = 0;
  for (int n = 0; n < 60 && new_frames < 20; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (frame->tick < changed->tick) {
      expect_frame_is_reference_blend(*frame, before, demo_);
    } else {
      if (frame->tick == changed->tick) {
        EXPECT_NEAR(frame->clip_time_s, changed->time_s, 1e-9);
      }
      ++new_frames;
      expect_frame_is_reference_blend(*frame, after, demo_);
    }
  }
  EXPECT_EQ(new_frames, 20);
  // The two blends differ, so the checks above tell them apart.
  std::optional<client::Frame> frame = next_frame(c);
  ASSERT_TRUE(frame);
  EXPECT_GT(distance_to(*frame, before, demo_), 1e-3);
}

TEST_F(CompositionTest, CrossfadeWeightsFollowTheRamp) {
  client::Client c = server_.connect();
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub =
      c.subscribe(composition_options({{"walk", 1.0f}}));
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  ASSERT_TRUE(next_frame(c));
  const double duration = 0.5;
  client::CompositionLayer wave = wire_layer({"wave"});
  Result<client::CompositionState> changed = c.change_composition(
      (*sub)->id, client::CompositionChange::crossfade_to(wave, duration, /*smoothstep=*/true));
  ASSERT_TRUE(changed.ok()) << changed.error().message;
  const double t0 = changed->time_s;
  ASSERT_EQ(changed->layers.size(), 2u);
  ASSERT_TRUE(changed->layers[0].fade && changed->layers[1].fade);
  EXPECT_EQ(changed->layers[0].fade->from, 1.0f);
  EXPECT_EQ(changed->layers[0].fade->to, 0.0f);
  EXPECT_EQ(changed->layers[1].fade->from, 0.0f);
  EXPECT_EQ(changed->layers[1].fade->start_s, t0);
  const blend::Fade out{t0, duration, 1.0f, 0.0f, blend::FadeCurve::kSmoothstep};
  const blend::Fade in{t0, duration, 0.0f, 1.0f, blend::FadeCurve::kSmoothstep};
  TestLayer walk_out{"walk"};
  walk_out.fade = out;
  TestLayer wave_in{"wave"};
  wave_in.fade = in;
  const blend::Composition ramp = reference_composition({walk_out, wave_in}, demo_);
  // Independently of blend::Fade: smoothstep's weights at the start, middle and end.
  EXPECT_EQ(in.weight_at(t0), 0.0f);
  EXPECT_FLOAT_EQ(in.weight_at(t0 + duration / 2), 0.5f);
  EXPECT_FLOAT_EQ(in.weight_at(t0 + duration / 4), 0.15625f);  // 3/16 − 2/64
  EXPECT_EQ(in.weight_at(t0 + duration), 1.0f);
  const blend::Composition walk_only = reference_composition({{"walk"}}, demo_);
  const blend::Composition wave_only = reference_composition({{"wave"}}, demo_);
  bool saw_start = false, saw_middle = false, saw_end = false;
  const double tick_s = 1.0 / server_.tick_hz();
  for (int n = 0; n < 200 && !saw_end; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (frame->tick < changed->tick) continue;
    const double t = frame->clip_time_s;
    expect_frame_is_reference_blend(*frame, ramp, demo_);
    if (std::fabs(t - t0) < tick_s / 2) {
      saw_start = true;
      EXPECT_LT(distance_to(*frame, walk_only, demo_), kTolerance);
    }
    if (std::fabs(t - (t0 + duration / 2)) < tick_s / 2) saw_middle = true;
    if (t >= t0 + duration) {
      saw_end = true;
      EXPECT_LT(distance_to(*frame, wave_only, demo_), kTolerance);
    }
  }
  EXPECT_TRUE(saw_start && saw_middle && saw_end);

  // A second crossfade removes the layer the first one faded out: walk back in, wave out.
  Result<client::CompositionState> back = c.change_composition(
      (*sub)->id, client::CompositionChange::crossfade_to(wire_layer({"walk"}), 0.2));
  ASSERT_TRUE(back.ok()) << back.error().message;
  ASSERT_EQ(back->layers.size(), 2u);
  EXPECT_EQ(back->layers[0].clip, "DemoRig/wave");
  EXPECT_EQ(back->layers[1].clip, "DemoRig/walk");
}

TEST_F(CompositionTest, AddAndRemoveLayers) {
  client::Client c = server_.connect();
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub =
      c.subscribe(composition_options({{"walk", 1.0f}}));
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  Result<client::CompositionState> added = c.change_composition(
      (*sub)->id, client::CompositionChange::add_layer(wire_layer({"wave", 0.4f})));
  ASSERT_TRUE(added.ok()) << added.error().message;
  ASSERT_EQ(added->layers.size(), 2u);
  const blend::Composition both = reference_composition({{"walk", 1.0f}, {"wave", 0.4f}}, demo_);
  for (int n = 0; n < 30; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (frame->tick >= added->tick) expect_frame_is_reference_blend(*frame, both, demo_);
  }
  Result<client::CompositionState> removed =
      c.change_composition((*sub)->id, client::CompositionChange::remove_layer(0));
  ASSERT_TRUE(removed.ok()) << removed.error().message;
  ASSERT_EQ(removed->layers.size(), 1u);
  EXPECT_EQ(removed->layers[0].clip, "DemoRig/wave");
  const blend::Composition wave = reference_composition({{"wave", 0.4f}}, demo_);
  int checked = 0;
  for (int n = 0; n < 60 && checked < 10; ++n) {
    std::optional<client::Frame> frame = next_frame(c);
    ASSERT_TRUE(frame);
    if (frame->tick < removed->tick) continue;
    expect_frame_is_reference_blend(*frame, wave, demo_);
    ++checked;
  }
  EXPECT_EQ(checked, 10);
}

TEST_F(CompositionTest, MalformedCompositionsGetErrorsNamingWhatIsWrong) {
  using protocol::ErrorCode;
  client::Client c = server_.connect();
  expect_refused(c, composition_options({{"walk"}, {"run"}}), ErrorCode::UnknownClip,
                 "layer 2: no clip named 'DemoRig/run'");
  expect_refused(c, composition_options({{"walk", 1.5f}}), ErrorCode::BadRequest,
                 "layer 1: weight 1.5 is outside [0, 1]");
  expect_refused(c, composition_options({{"walk", -0.0001f}}), ErrorCode::BadRequest,
                 "outside [0, 1]");
  expect_refused(c, composition_options({{"walk", std::nanf("")}}), ErrorCode::BadRequest,
                 "weight");
  TestLayer bad_offset{"walk"};
  bad_offset.time_offset_s = std::numeric_limits<double>::infinity();
  expect_refused(c, composition_options({bad_offset}), ErrorCode::BadRequest,
                 "time_offset is not finite");
  TestLayer bad_rate{"walk"};
  bad_rate.rate = std::nanf("");
  expect_refused(c, composition_options({bad_rate}), ErrorCode::BadRate, "rate");
  TestLayer bad_mask{"wave"};
  bad_mask.mask_root = "NoSuchJoint";
  expect_refused(c, composition_options({{"walk"}, bad_mask}), ErrorCode::UnknownJoint,
                 "layer 2: mask of clip 'DemoRig/wave': the skeleton has no joint 'NoSuchJoint'");
  expect_refused(c, composition_options(std::vector<TestLayer>(17, TestLayer{"walk"})),
                 ErrorCode::BadComposition, "17 layers, more than the limit of 16");
  client::SubscribeOptions mixed = composition_options({{"walk"}});
  client::CompositionLayer rig;
  rig.clip = "Rig/move";
  mixed.composition.push_back(rig);
  expect_refused(c, mixed, ErrorCode::BadComposition,
                 "clip 'Rig/move' has another skeleton than 'DemoRig/walk'");
  client::SubscribeOptions empty_name = composition_options({{"walk"}});
  empty_name.composition[0].clip.clear();
  expect_refused(c, empty_name, ErrorCode::BadRequest, "layer 1: the layer names no clip");

  // Changes: every refusal names the subscription and leaves it as it was.
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub =
      c.subscribe(composition_options({{"walk"}}));
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  const std::uint32_t id = (*sub)->id;
  auto expect_change_refused = [&](const client::CompositionChange& change, ErrorCode code,
                                   const std::string& text) {
    Result<client::CompositionState> changed = c.change_composition(id, change);
    ASSERT_FALSE(changed.ok());
    ASSERT_TRUE(c.last_server_error().has_value());
    EXPECT_EQ(c.last_server_error()->code, code) << c.last_server_error()->message;
    EXPECT_EQ(c.last_server_error()->subscription_id, id);
    EXPECT_NE(c.last_server_error()->message.find(text), std::string::npos)
        << c.last_server_error()->message;
  };
  expect_change_refused(client::CompositionChange::set_weight(3, 0.5f), ErrorCode::BadComposition,
                        "there is no layer 3");
  expect_change_refused(client::CompositionChange::set_weight(0, 2.0f), ErrorCode::BadRequest,
                        "weight 2 is outside [0, 1]");
  expect_change_refused(client::CompositionChange::remove_layer(0), ErrorCode::BadComposition,
                        "the last layer cannot be removed");
  expect_change_refused(client::CompositionChange::crossfade_to(wire_layer({"wave"}), -1.0),
                        ErrorCode::BadRequest, "crossfade duration -1");
  client::CompositionLayer other;
  other.clip = "Rig/move";
  expect_change_refused(client::CompositionChange::add_layer(other), ErrorCode::BadComposition,
                        "another skeleton");
  expect_change_refused(client::CompositionChange::add_layer(wire_layer({"nothing"})),
                        ErrorCode::UnknownClip, "no clip named 'DemoRig/nothing'");
  for (int k = 1; k < 16; ++k) {
    ASSERT_TRUE(
        c.change_composition(id, client::CompositionChange::add_layer(wire_layer({"idle"}))).ok());
  }
  expect_change_refused(client::CompositionChange::add_layer(wire_layer({"idle"})),
                        ErrorCode::BadComposition, "17 layers");
  Result<client::CompositionState> unknown =
      c.change_composition(id + 100, client::CompositionChange::set_weight(0, 0.5f));
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(c.last_server_error()->code, ErrorCode::UnknownSubscription);

  // A subscription of one clip has no layers to change.
  client::SubscribeOptions plain;
  plain.clip = "DemoRig/walk";
  Result<std::shared_ptr<const client::SubscriptionInfo>> clip_sub = c.subscribe(plain);
  ASSERT_TRUE(clip_sub.ok());
  Result<client::CompositionState> not_composition =
      c.change_composition((*clip_sub)->id, client::CompositionChange::set_weight(0, 0.5f));
  ASSERT_FALSE(not_composition.ok());
  EXPECT_EQ(c.last_server_error()->code, ErrorCode::BadRequest);
  EXPECT_NE(c.last_server_error()->message.find("plays one clip"), std::string::npos);

  // The connection serves on, and the first composition still streams its one layer.
  std::optional<client::Frame> frame = next_frame(c);
  ASSERT_TRUE(frame);
}

// What a client built on other code may send: ChangeComposition without a change, with a tag but
// no table, with a tag from a newer protocol; a Subscribe whose composition has no layers.
TEST_F(CompositionTest, RawMalformedChangesAreRefusedWithoutHarm) {
  client::Client c = server_.connect();
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub =
      c.subscribe(composition_options({{"walk"}}));
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  RawSocket raw(server_.port());
  ASSERT_TRUE(raw.send(hello_message()));
  ASSERT_NE(envelope_of(raw.receive_message()), nullptr);  // Welcome
  flatbuffers::FlatBufferBuilder subscribe;
  protocol::finish_envelope(
      subscribe, 2,
      protocol::CreateSubscribe(subscribe, 0, 1.0f, 0.0, protocol::LoopMode::Loop,
                                protocol::Space::Local, 0, 0.0, false, protocol::Encoding::Float32,
                                protocol::CreateComposition(subscribe)));
  ASSERT_TRUE(raw.send(subscribe));
  const std::vector<std::uint8_t> no_layers = raw.receive_message();
  const protocol::Envelope* e = envelope_of(no_layers);
  ASSERT_NE(e, nullptr);
  ASSERT_EQ(e->message_type(), protocol::Message::Error);
  EXPECT_EQ(e->message_as_Error()->code(), protocol::ErrorCode::BadComposition);
  EXPECT_NE(e->message_as_Error()->message()->str().find("no layer"), std::string::npos);

  // Subscription 1 of the raw connection does not exist; make one to change.
  flatbuffers::FlatBufferBuilder real;
  const auto layer = protocol::CreateCompositionLayerDirect(real, "DemoRig/walk");
  protocol::finish_envelope(
      real, 3,
      protocol::CreateSubscribe(
          real, 0, 1.0f, 0.0, protocol::LoopMode::Loop, protocol::Space::Local, 0, 0.0, false,
          protocol::Encoding::Float32,
          protocol::CreateComposition(
              real, real.CreateVector(
                        std::vector<flatbuffers::Offset<protocol::CompositionLayer>>{layer}))));
  ASSERT_TRUE(raw.send(real));
  std::uint32_t id = 0;
  for (int n = 0; n < 10 && id == 0; ++n) {
    const std::vector<std::uint8_t> message = raw.receive_message();
    const protocol::Envelope* m = envelope_of(message);
    ASSERT_NE(m, nullptr);
    if (m->message_type() == protocol::Message::Subscribed) {
      id = m->message_as_Subscribed()->subscription_id();
    }
  }
  ASSERT_NE(id, 0u);
  auto expect_refused = [&](flatbuffers::FlatBufferBuilder& b, std::uint32_t rid,
                            const std::string& text) {
    ASSERT_TRUE(raw.send(b));
    for (int n = 0; n < 50; ++n) {  // frames of the subscription come in between
      const std::vector<std::uint8_t> message = raw.receive_message();
      const protocol::Envelope* m = envelope_of(message);
      ASSERT_NE(m, nullptr);
      if (m->request_id() != rid) continue;
      ASSERT_EQ(m->message_type(), protocol::Message::Error);
      EXPECT_EQ(m->message_as_Error()->code(), protocol::ErrorCode::BadRequest);
      EXPECT_EQ(m->message_as_Error()->subscription_id(), id);
      EXPECT_NE(m->message_as_Error()->message()->str().find(text), std::string::npos)
          << m->message_as_Error()->message()->str();
      return;
    }
    ADD_FAILURE() << "no answer to request " << rid;
  };
  flatbuffers::FlatBufferBuilder none;
  protocol::finish_envelope(none, 4, protocol::CreateChangeComposition(none, id));
  expect_refused(none, 4, "needs a change");
  flatbuffers::FlatBufferBuilder tag_only;
  protocol::finish_envelope(
      tag_only, 5,
      protocol::CreateChangeComposition(tag_only, id, protocol::CompositionChange::SetLayerWeight));
  expect_refused(tag_only, 5, "carries no table");
  flatbuffers::FlatBufferBuilder future;
  protocol::finish_envelope(
      future, 6,
      protocol::CreateChangeComposition(future, id, static_cast<protocol::CompositionChange>(99),
                                        protocol::CreateRemoveLayer(future, 0).Union()));
  expect_refused(future, 6, "needs a change");
  // The other connection's composition streams on.
  ASSERT_TRUE(next_frame(c));
}

TEST(CompositionBudget, ACompositionCostsTheJointsOfEveryLayer) {
  server::ServerConfig config = test_config();
  const std::size_t joints = demo::make_demo_asset().skeleton.joint_count();
  // Room for two layers' worth, not three.
  config.max_joints_per_tick = double(2 * joints) + 1.0;
  TestServer server(server::ClipLibrary::demo(), config);
  client::Client c = server.connect();
  client::SubscribeOptions three;
  for (const char* clip : {"DemoRig/walk", "DemoRig/wave", "DemoRig/idle"}) {
    client::CompositionLayer layer;
    layer.clip = clip;
    three.composition.push_back(layer);
  }
  ASSERT_FALSE(c.subscribe(three).ok());
  EXPECT_EQ(c.last_server_error()->code, protocol::ErrorCode::OverBudget);
  EXPECT_NE(c.last_server_error()->message.find("joints per tick"), std::string::npos);
  client::SubscribeOptions two = three;
  two.composition.pop_back();
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(two);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  EXPECT_TRUE(server.wait_for([&](const server::ServerSnapshot& s) {
    return std::fabs(s.joints_per_tick - double(2 * joints)) < 1e-6;
  }));
  // Growing it past the budget is refused too, and changes nothing.
  client::CompositionLayer idle;
  idle.clip = "DemoRig/idle";
  ASSERT_FALSE(c.change_composition((*sub)->id, client::CompositionChange::add_layer(idle)).ok());
  EXPECT_EQ(c.last_server_error()->code, protocol::ErrorCode::OverBudget);
  Result<client::CompositionState> removed =
      c.change_composition((*sub)->id, client::CompositionChange::remove_layer(1));
  ASSERT_TRUE(removed.ok()) << removed.error().message;
  EXPECT_TRUE(server.wait_for([&](const server::ServerSnapshot& s) {
    return std::fabs(s.joints_per_tick - double(joints)) < 1e-6;
  }));
}

TEST_F(CompositionTest, ClientsThatNameNoCompositionAreUnaffected) {
  // A 1.3 client (it announces 1.3 and never sets the 1.4 fields) beside a composition.
  client::Client blender = server_.connect("blender");
  ASSERT_TRUE(blender.subscribe(composition_options({{"walk", 0.5f}, {"wave", 0.5f}})).ok());
  client::ClientOptions options;
  options.client_name = "old";
  options.protocol_minor = 3;
  Result<client::Client> old = client::Client::connect(server_.address(), options);
  ASSERT_TRUE(old.ok()) << old.error().message;
  client::SubscribeOptions plain;
  plain.clip = "DemoRig/walk";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = old->subscribe(plain);
  ASSERT_TRUE(sub.ok()) << sub.error().message;
  EXPECT_TRUE((*sub)->composition.empty());
  for (int n = 0; n < 20; ++n) {
    std::optional<client::Frame> frame = next_frame(*old);
    ASSERT_TRUE(frame);
    expect_frame_matches_reference(*frame, demo_.clips[0], demo_.skeleton);
  }
}

}  // namespace
}  // namespace inbetween::testing
