// compact_stream_fixture OUT_DIR: one Compact stream for the cross-check of the C++ and Python
// decoders (tests/python/test_compact.py runs after it, as a ctest fixture).
//
// The demo rig's walk, sampled with the reference evaluator at 60 Hz for 3 s, is encoded the way
// a 1.3 server sends it: a Subscribed with the clip's ranges, then PoseFrames, key frames every
// kCompactKeyInterval frames (and the one after, which has no acknowledged base yet) and deltas
// against the frame two back. The C++ client's FrameDecoder decodes each; this program checks
// the result against the source within the documented bounds and writes
//   OUT_DIR/stream.bin      the messages, size-prefixed, as they would come off the socket
//   OUT_DIR/expected.json   per frame: the source transforms, and the C++ decoding as float bits
//                           (so Python can compare exactly); the bounds used.
// Exit status 1, with the reason on stderr, when a check fails.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <vector>

#include "inbetween/client/client.h"
#include "inbetween/demo_rig.h"
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/reference_evaluator.h"

namespace {

using namespace inbetween;

std::uint32_t bits_of(float f) {
  std::uint32_t u = 0;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

nlohmann::json transform_json(const Transform& t) {
  return {t.translation.x, t.translation.y, t.translation.z, t.rotation.x, t.rotation.y,
          t.rotation.z,    t.rotation.w,    t.scale.x,       t.scale.y,    t.scale.z};
}

nlohmann::json transform_bits(const Transform& t) {
  nlohmann::json out = nlohmann::json::array();
  for (const float f : transform_json(t)) out.push_back(bits_of(f));
  return out;
}

// The rotation angle between two quaternions, normalised in double first: a float32 quaternion's
// length is off by up to ~1e-7, which acos near 1 would turn into an angle of ~5e-4 rad.
double angle_between(const glm::quat& a, const glm::quat& b) {
  const double dot =
      std::fabs(glm::dot(glm::normalize(glm::dquat(a)), glm::normalize(glm::dquat(b))));
  return 2.0 * std::acos(std::min(1.0, dot));
}

int fail(const std::string& why) {
  std::cerr << "compact_stream_fixture: " << why << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) return fail("usage: compact_stream_fixture OUT_DIR");
  const std::filesystem::path out_dir = argv[1];
  std::filesystem::create_directories(out_dir);

  const Asset asset = demo::make_demo_asset();
  const Clip& walk = asset.clips.at(0);
  const std::size_t n = asset.skeleton.joint_count();
  constexpr int kFrames = 180;
  std::vector<std::vector<Transform>> source;
  Pose pose;
  protocol::CompactRangeBuilder ranges(n);
  for (int i = 0; i < kFrames; ++i) {
    reference::sample_clip(walk, asset.skeleton, i / 60.0, LoopMode::kLoop, pose);
    source.push_back(pose.local);
    ranges.add(pose.local);
  }
  const protocol::CompactScheme scheme = ranges.build();

  std::vector<std::uint8_t> stream;
  const auto append = [&stream](const flatbuffers::FlatBufferBuilder& b) {
    const auto span = b.GetBufferSpan();
    stream.insert(stream.end(), span.begin(), span.end());
  };
  std::vector<std::uint32_t> joints(n);
  for (std::size_t k = 0; k < n; ++k) joints[k] = std::uint32_t(k);
  protocol::SubscribedContent content;
  content.subscription_id = 1;
  content.clip = "DemoRig/walk";
  content.duration_s = walk.duration();
  content.start_time_s = walk.start_time();
  content.joint_names = asset.skeleton.joint_names();
  content.parents = asset.skeleton.parents();
  content.rest_pose = asset.skeleton.rest_pose();
  content.joints = joints;
  content.send_hz = 60.0;
  content.encoding = protocol::Encoding::Compact;
  content.compact = &scheme;
  flatbuffers::FlatBufferBuilder sb;
  protocol::encode_subscribed(sb, 0, content);
  append(sb);
  // Verified as a client verifies it (alignment included).
  const std::vector<std::uint8_t> subscribed_message(sb.GetBufferSpan().begin(),
                                                     sb.GetBufferSpan().end());
  const auto subscribed_envelope = protocol::verify_envelope(subscribed_message);
  if (!subscribed_envelope) return fail("Subscribed: " + subscribed_envelope.error().message);
  const auto* subscribed = (*subscribed_envelope)->message_as_Subscribed();
  auto info = client::read_subscription(*subscribed);
  if (!info) return fail(info.error().message);
  client::FrameDecoder decoder(*info);

  nlohmann::json frames = nlohmann::json::array();
  std::vector<std::vector<protocol::QuantizedJoint>> sent;
  const double rotation_bound = protocol::rotation_error_bound_rad(scheme.rotation_bits);
  for (int i = 0; i < kFrames; ++i) {
    std::vector<protocol::QuantizedJoint> q(n);
    protocol::quantize_pose(scheme, source[i], {}, q);
    const bool key = i % int(protocol::kCompactKeyInterval) < 2;
    const protocol::CompactBase base =
        key ? protocol::CompactBase{} : protocol::CompactBase{std::uint64_t(i - 2), sent[i - 2]};
    flatbuffers::FlatBufferBuilder b;
    protocol::encode_compact_pose_frame(
        b, {1, std::uint64_t(i), 5000 + std::uint64_t(i), 1'000'000'000 + i, i / 60.0}, scheme, q,
        {}, base);
    append(b);
    sent.push_back(q);
    const std::vector<std::uint8_t> message(b.GetBufferSpan().begin(), b.GetBufferSpan().end());
    const auto envelope = protocol::verify_envelope(message);
    if (!envelope) return fail(envelope.error().message);
    client::Frame frame;
    if (Status s = decoder.decode(*(*envelope)->message_as_PoseFrame(), frame); !s) {
      return fail(s.error().message);
    }
    nlohmann::json src = nlohmann::json::array(), cpp = nlohmann::json::array();
    for (std::size_t k = 0; k < n; ++k) {
      const double angle = angle_between(frame.local[k].rotation, source[i][k].rotation);
      const double distance = glm::length(glm::dvec3(frame.local[k].translation) -
                                          glm::dvec3(source[i][k].translation));
      if (angle > rotation_bound + 1e-6 ||
          distance >
              protocol::axis_error_bound(scheme.translation[k], scheme.translation_bits) + 1e-6) {
        return fail("frame " + std::to_string(i) + " joint " + std::to_string(k) +
                    ": C++ decoding outside the bounds (rotation " + std::to_string(angle) +
                    " rad, translation " + std::to_string(distance) + " m)");
      }
      src.push_back(transform_json(source[i][k]));
      cpp.push_back(transform_bits(frame.local[k]));
    }
    frames.push_back({{"sequence", i}, {"key", key}, {"source", src}, {"cpp_bits", cpp}});
  }
  nlohmann::json translation_bounds = nlohmann::json::array();
  nlohmann::json scale_bounds = nlohmann::json::array();
  for (std::size_t k = 0; k < n; ++k) {
    translation_bounds.push_back(
        protocol::axis_error_bound(scheme.translation[k], scheme.translation_bits));
    scale_bounds.push_back(protocol::axis_error_bound(scheme.scale[k], scheme.scale_bits));
  }
  const nlohmann::json expected = {{"joints", n},
                                   {"rotation_bound_rad", rotation_bound},
                                   {"translation_bound_m", translation_bounds},
                                   {"scale_bound", scale_bounds},
                                   {"frames", frames}};
  std::ofstream(out_dir / "stream.bin", std::ios::binary)
      .write(reinterpret_cast<const char*>(stream.data()), std::streamsize(stream.size()));
  std::ofstream(out_dir / "expected.json") << expected.dump();
  std::cout << "compact_stream_fixture: " << kFrames << " frames, " << stream.size() << " bytes → "
            << out_dir << "\n";
  return 0;
}
