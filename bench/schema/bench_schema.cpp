// Frame codecs (issue 11): what one PoseFrame costs to build in each encoding, and to decode, on
// the demo walk (58 joints) sampled once at 60 Hz for a second. Items are frames. Baselines in
// the same run: BM_CopyFloat32Frame (memcpy of a finished float32 frame, the least a sender
// does per frame) and BM_CopyAndPatchHeader (what a shared frame costs each extra subscriber).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstring>
#include <glm/gtc/quaternion.hpp>
#include <vector>

#include "inbetween/demo_rig.h"
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/protocol/pose_codec.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/reference_evaluator.h"

namespace {

using namespace inbetween;

struct Walk {
  std::vector<std::vector<Transform>> poses;
  protocol::CompactScheme scheme;
  std::vector<std::vector<protocol::QuantizedJoint>> quantized;
};

const Walk& walk() {
  static const Walk w = [] {
    Walk out;
    const Asset asset = demo::make_demo_asset();
    const std::size_t n = asset.skeleton.joint_count();
    Pose pose;
    protocol::CompactRangeBuilder ranges(n);
    for (int i = 0; i < 60; ++i) {
      reference::sample_clip(asset.clips.at(0), asset.skeleton, i / 60.0, LoopMode::kLoop, pose);
      out.poses.push_back(pose.local);
      ranges.add(pose.local);
    }
    out.scheme = ranges.build();
    for (const auto& p : out.poses) {
      out.quantized.emplace_back(n);
      protocol::quantize_pose(out.scheme, p, {}, out.quantized.back());
    }
    return out;
  }();
  return w;
}

std::vector<std::uint8_t> float32_frame(std::size_t i) {
  flatbuffers::FlatBufferBuilder b(4096);
  protocol::encode_pose_frame(b, {1, i, i, 0, double(i) / 60.0},
                              std::span<const Transform>(walk().poses[i % 60]), {}, {});
  return {b.GetBufferSpan().begin(), b.GetBufferSpan().end()};
}

void BM_CopyFloat32Frame(benchmark::State& state) {
  const std::vector<std::uint8_t> frame = float32_frame(3);
  std::vector<std::uint8_t> copy(frame.size());
  for (auto _ : state) {
    std::memcpy(copy.data(), frame.data(), frame.size());
    benchmark::DoNotOptimize(copy.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["bytes"] = double(frame.size());
}

void BM_CopyAndPatchHeader(benchmark::State& state) {
  const std::vector<std::uint8_t> frame = float32_frame(3);
  const protocol::FrameHeaderOffsets at = *protocol::locate_frame_header(frame);
  std::vector<std::uint8_t> copy(frame.size());
  std::uint64_t sequence = 0;
  for (auto _ : state) {
    std::memcpy(copy.data(), frame.data(), frame.size());
    protocol::patch_frame_header(copy, at, 7, ++sequence);
    benchmark::DoNotOptimize(copy.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_EncodeFloat32Frame(benchmark::State& state) {
  const Walk& w = walk();
  flatbuffers::FlatBufferBuilder b(4096);
  std::uint64_t i = 0;
  for (auto _ : state) {
    b.Clear();
    protocol::encode_pose_frame(b, {1, i, i, 0, 0.0}, std::span<const Transform>(w.poses[i % 60]),
                                {}, {});
    benchmark::DoNotOptimize(b.GetBufferPointer());
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["bytes"] = double(b.GetSize());
}

// The same frame when the sampler writes its transforms into the message (the server's Float32
// path, begin_pose_frame): what is left of the encoder, the frame around the transforms. The
// sampler's own stores are the same either way, so they are not counted here.
void BM_EncodeFloat32FrameInPlace(benchmark::State& state) {
  const std::size_t joints = walk().poses[0].size();
  flatbuffers::FlatBufferBuilder b(4096);
  std::uint64_t i = 0;
  for (auto _ : state) {
    b.Clear();
    const protocol::PoseFrameInPlace frame = protocol::begin_pose_frame(b, joints);
    benchmark::DoNotOptimize(frame.transforms.data());
    protocol::end_pose_frame(b, {1, i, i, 0, 0.0}, frame, {});
    benchmark::DoNotOptimize(b.GetBufferPointer());
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["bytes"] = double(b.GetSize());
}

// Quantising and encoding a key frame (what the server does once per shared frame).
void BM_EncodeCompactKeyFrame(benchmark::State& state) {
  const Walk& w = walk();
  std::vector<protocol::QuantizedJoint> q(w.scheme.joint_count());
  flatbuffers::FlatBufferBuilder b(4096);
  std::uint64_t i = 0;
  for (auto _ : state) {
    b.Clear();
    protocol::quantize_pose(w.scheme, w.poses[i % 60], {}, q);
    protocol::encode_compact_pose_frame(b, {1, i, i, 0, 0.0}, w.scheme, q, {});
    benchmark::DoNotOptimize(b.GetBufferPointer());
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["bytes"] = double(b.GetSize());
}

// A delta against the frame two back, from already quantised joints (per subscriber).
void BM_EncodeCompactDelta(benchmark::State& state) {
  const Walk& w = walk();
  flatbuffers::FlatBufferBuilder b(4096);
  std::uint64_t i = 2;
  for (auto _ : state) {
    b.Clear();
    protocol::encode_compact_pose_frame(b, {1, i, i, 0, 0.0}, w.scheme, w.quantized[i % 60], {},
                                        {i - 2, w.quantized[(i - 2) % 60]});
    benchmark::DoNotOptimize(b.GetBufferPointer());
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["bytes"] = double(b.GetSize());
}

// A client's side: verify a key frame, decode its bits, dequantise to floats.
void BM_DecodeCompactKeyFrame(benchmark::State& state) {
  const Walk& w = walk();
  flatbuffers::FlatBufferBuilder b(4096);
  protocol::encode_compact_pose_frame(b, {1, 5, 5, 0, 0.0}, w.scheme, w.quantized[5], {});
  const std::vector<std::uint8_t> message(b.GetBufferSpan().begin(), b.GetBufferSpan().end());
  std::vector<protocol::QuantizedJoint> q(w.scheme.joint_count());
  std::vector<Transform> out(w.scheme.joint_count());
  for (auto _ : state) {
    const auto envelope = protocol::verify_envelope(message);
    const protocol::PoseFrame* f = (*envelope)->message_as_PoseFrame();
    const Status s = protocol::decode_compact_joints(
        w.scheme, {f->compact()->data(), f->compact()->size()}, {}, q);
    benchmark::DoNotOptimize(s.ok());
    protocol::dequantize_pose(w.scheme, q, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}

// The float32 client side for comparison: verify and convert every transform.
void BM_DecodeFloat32Frame(benchmark::State& state) {
  const std::vector<std::uint8_t> message = float32_frame(5);
  std::vector<Transform> out(walk().scheme.joint_count());
  for (auto _ : state) {
    const auto envelope = protocol::verify_envelope(message);
    const protocol::PoseFrame* f = (*envelope)->message_as_PoseFrame();
    for (std::size_t k = 0; k < out.size(); ++k) {
      out[k] = protocol::from_wire(*f->local()->Get(flatbuffers::uoffset_t(k)));
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}

// The worst case for the size target: 60 joints that all rotate (about axes that differ per
// joint), the root also translating, 60 frames a second; key frames, and deltas against the frame
// two back. Counters: bytes a frame and kbit/s at 60 Hz.
void BM_SixtyRotatingJoints(benchmark::State& state) {
  const bool delta = state.range(0) != 0;
  constexpr std::size_t kJoints = 60;
  std::vector<std::vector<Transform>> poses(60, std::vector<Transform>(kJoints));
  protocol::CompactRangeBuilder ranges(kJoints);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    for (std::size_t k = 0; k < kJoints; ++k) {
      const float phase = float(i) / 60.0f * 6.2831853f * (0.5f + 0.02f * float(k));
      const glm::vec3 axis = glm::normalize(glm::vec3(1.0f + float(k % 3), float(k % 5), 1.0f));
      poses[i][k].rotation = glm::angleAxis(0.6f * std::sin(phase), axis);
      poses[i][k].translation = {0.0f, 0.1f, 0.0f};
    }
    poses[i][0].translation = {0.3f * std::sin(float(i) * 0.1f), 0.95f, float(i) * 0.02f};
    ranges.add(poses[i]);
  }
  const protocol::CompactScheme scheme = ranges.build();
  std::vector<std::vector<protocol::QuantizedJoint>> q(
      poses.size(), std::vector<protocol::QuantizedJoint>(kJoints));
  for (std::size_t i = 0; i < poses.size(); ++i)
    protocol::quantize_pose(scheme, poses[i], {}, q[i]);
  flatbuffers::FlatBufferBuilder b(4096);
  std::size_t bytes = 0, frames = 0;
  std::uint64_t i = 2;
  for (auto _ : state) {
    b.Clear();
    const protocol::CompactBase base =
        delta ? protocol::CompactBase{i - 2, q[(i - 2) % 60]} : protocol::CompactBase{};
    protocol::encode_compact_pose_frame(b, {1, i, i, 0, 0.0}, scheme, q[i % 60], {}, base);
    bytes += b.GetSize();
    ++frames;
    ++i;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["bytes"] = double(bytes) / double(frames);
  state.counters["kbit_s"] = double(bytes) / double(frames) * 8.0 * 60.0 / 1000.0;
}

BENCHMARK(BM_CopyFloat32Frame);
BENCHMARK(BM_CopyAndPatchHeader);
BENCHMARK(BM_EncodeFloat32Frame);
BENCHMARK(BM_EncodeFloat32FrameInPlace);
BENCHMARK(BM_EncodeCompactKeyFrame);
BENCHMARK(BM_EncodeCompactDelta);
BENCHMARK(BM_DecodeFloat32Frame);
BENCHMARK(BM_DecodeCompactKeyFrame);
BENCHMARK(BM_SixtyRotatingJoints)->Arg(0)->Arg(1);

}  // namespace

BENCHMARK_MAIN();
