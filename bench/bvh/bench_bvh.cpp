// Benchmarks on real motion capture (issue 14): ../shared/data/bvh/cmu/02_01.bvh, a CMU walk of
// 31 joints with a key per joint every 1/120 s (344 frames, 2.86 s; 32 tracks: the root's
// translation and a rotation per joint), imported with inbetween::bvh and compiled once.
//
// - BM_SampleMocap: the batch evaluator playing the clip looping at 60 Hz with one persistent
//   context (access 0), or at random times (access 1). items_per_second counts joint samples.
// - BM_ReferenceMocap: the scalar reference evaluator on the same clip and times: the baseline.
// - BM_ImportBvh: parsing and building the clip from the file's bytes (bytes_per_second).
// Every case skips with a message when the shared data is absent.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "inbetween/batch/batch.h"
#include "inbetween/bvh/bvh_import.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween::batch {
namespace {

constexpr double kFrame_s = 1.0 / 60.0;

std::filesystem::path mocap_path() {
  return std::filesystem::path(INBETWEEN_SHARED_DIR) / "data" / "bvh" / "cmu" / "02_01.bvh";
}

struct Mocap {
  Asset asset;
  std::shared_ptr<const CompiledClip> compiled;
  std::string error;  // why there is no clip, when there is none
};

const Mocap& mocap() {
  static const Mocap loaded = [] {
    Mocap m;
    Result<Asset> asset = bvh::load_file(mocap_path());
    if (!asset) {
      m.error = asset.error().message + " (the shared data sits beside the repository)";
      return m;
    }
    m.asset = std::move(*asset);
    Result<std::shared_ptr<const CompiledClip>> compiled =
        CompiledClip::compile(m.asset.clips.at(0), m.asset.skeleton);
    if (!compiled) {
      m.error = compiled.error().message;
      return m;
    }
    m.compiled = std::move(*compiled);
    return m;
  }();
  return loaded;
}

// Random times over the clip, drawn up front so the loop measures sampling, not the generator.
const std::vector<double>& random_times(double duration_s) {
  static const std::vector<double> times = [duration_s] {
    std::mt19937 rng(99);
    std::uniform_real_distribution<double> t(0.0, duration_s);
    std::vector<double> v(4096);
    for (double& x : v) x = t(rng);
    return v;
  }();
  return times;
}

void BM_SampleMocap(benchmark::State& state) {
  const Mocap& m = mocap();
  if (!m.compiled) {
    state.SkipWithError(m.error.c_str());
    return;
  }
  const bool sequential = state.range(0) == 0;
  SamplingContext context(*m.compiled);
  std::vector<Transform> local(m.compiled->joint_count());
  const std::vector<double>& randoms = random_times(m.asset.clips[0].duration());
  std::size_t frame = 0;
  for (auto _ : state) {
    const double t = sequential ? double(frame) * kFrame_s : randoms[frame & 4095];
    ++frame;
    sample(*m.compiled, context, t, LoopMode::kLoop, local, {});
    benchmark::DoNotOptimize(local.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * std::int64_t(local.size()));
  state.SetLabel(to_string(active_simd_target()));
}

void BM_ReferenceMocap(benchmark::State& state) {
  const Mocap& m = mocap();
  if (!m.compiled) {
    state.SkipWithError(m.error.c_str());
    return;
  }
  const bool sequential = state.range(0) == 0;
  const Clip& clip = m.asset.clips[0];
  const std::vector<double>& randoms = random_times(clip.duration());
  Pose pose;
  std::size_t frame = 0;
  for (auto _ : state) {
    const double t = sequential ? double(frame) * kFrame_s : randoms[frame & 4095];
    ++frame;
    reference::sample_clip(clip, m.asset.skeleton, t, LoopMode::kLoop, pose);
    benchmark::DoNotOptimize(pose.local.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) *
                          std::int64_t(m.asset.skeleton.joint_count()));
}

void BM_ImportBvh(benchmark::State& state) {
  std::ifstream in(mocap_path(), std::ios::binary);
  if (!in) {
    state.SkipWithError((mocap_path().string() + " not found (the shared data sits beside the "
                                                 "repository)")
                            .c_str());
    return;
  }
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  for (auto _ : state) {
    Result<Asset> asset = bvh::load_memory(text, "02_01");
    if (!asset) {
      state.SkipWithError(asset.error().message.c_str());
      return;
    }
    benchmark::DoNotOptimize(asset->clips.data());
  }
  state.SetBytesProcessed(std::int64_t(state.iterations()) * std::int64_t(text.size()));
}

BENCHMARK(BM_SampleMocap)->Arg(0)->Arg(1);
BENCHMARK(BM_ReferenceMocap)->Arg(0)->Arg(1);
BENCHMARK(BM_ImportBvh)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace inbetween::batch

BENCHMARK_MAIN();
