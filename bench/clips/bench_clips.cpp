// Benchmarks on real clips (issue 15): every animation of every model in ../shared/data/gltf and
// the CMU 02_01 mocap walk as glTF (../shared/data/mocap-gltf/cmu_02_01.glb: 31 joints, a key
// every 1/120 s), sampled by the batch evaluator on every SIMD target this machine runs, and by the
// scalar reference evaluator on the same clips and times in the same run, as the baseline.
//
// Names: BM_Clip/<file stem>/<animation>/<evaluator>/<access>
// - evaluator: `reference`, or a SIMD target (`avx512`, `avx2`, `sse4`, …) forced for that
//   benchmark alone; `…-q16` is the same target on the clip compiled with quantised keys
//   (CompileOptions::quantize); `…-kept` the same target with SampleJob::outputs =
//   Outputs::kKept (persistent pose buffers: the fields no channel animates are written once, not
//   every run).
// - access: `playback` (one instance looping at 60 Hz with one persistent context: each frame
//   moves the key cursors on, two keys a frame on 120 Hz mocap), `random` (uniform random times
//   over the clip) or `instances` (1,000 instances of the clip in one job, each looping at 60 Hz
//   from its own phase, 0.137 s apart).
// items_per_second counts joint samples: joints of the skeleton (every glTF node is a joint here,
// so Fox has 26 where ozz counts 24) times poses. `bytes` is the compiled clip's sampling data,
// `raw_float_bytes` the same keys as raw floats (KeyStorage).
//
// Without the shared data every case is one benchmark that skips with a message saying where it
// looked. INBETWEEN_SHARED_DIR (a CMake cache variable) is where it looks, as the tests do.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "inbetween/batch/batch.h"
#include "inbetween/gltf_import.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween::batch {
namespace {

constexpr double kFrame_s = 1.0 / 60.0;
constexpr int kCrowd = 1000;
constexpr double kInstancePhase_s = 0.137;

std::filesystem::path data_dir() {
  if (const char* dir = std::getenv("INBETWEEN_DATA_DIR"); dir != nullptr && *dir != '\0') {
    return dir;
  }
  return std::filesystem::path(INBETWEEN_SHARED_DIR) / "data";
}

// One animation of one file, imported once.
struct RealClip {
  std::string name;  // "Fox/Survey"
  std::shared_ptr<const Asset> asset;
  const Clip* clip = nullptr;
};

// Every animated model of the Khronos sample set, in name order, then the mocap clip.
std::vector<RealClip> load_clips(std::string& error) {
  std::vector<std::filesystem::path> files;
  const std::filesystem::path gltf = data_dir() / "gltf";
  std::error_code ec;
  for (const auto& dir : std::filesystem::directory_iterator(gltf, ec)) {
    for (const auto& file : std::filesystem::directory_iterator(dir.path(), ec)) {
      const std::string ext = file.path().extension().string();
      if (ext == ".glb" || ext == ".gltf") files.push_back(file.path());
    }
  }
  std::sort(files.begin(), files.end());
  const std::filesystem::path mocap = data_dir() / "mocap-gltf" / "cmu_02_01.glb";
  if (std::filesystem::exists(mocap)) files.push_back(mocap);
  if (files.empty()) {
    error = "no glTF files under " + gltf.string() +
            " (the shared data sits beside the repository; INBETWEEN_DATA_DIR points elsewhere)";
    return {};
  }
  std::vector<RealClip> clips;
  for (const std::filesystem::path& file : files) {
    Result<Asset> loaded = gltf::load_file(file);
    if (!loaded) {
      error = loaded.error().message;
      return {};
    }
    auto asset = std::make_shared<const Asset>(std::move(*loaded));
    for (const Clip& clip : asset->clips) {
      clips.push_back({asset->name + "/" + clip.name(), asset, &clip});
    }
  }
  return clips;
}

// Random times over a clip's time line, drawn up front so the loop measures sampling.
std::vector<double> random_times(const Clip& clip) {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> t(clip.start_time(), clip.end_time());
  std::vector<double> v(4096);
  for (double& x : v) x = t(rng);
  return v;
}

enum class Access { kPlayback, kRandom, kInstances };

const char* to_string(Access access) {
  switch (access) {
    case Access::kPlayback:
      return "playback";
    case Access::kRandom:
      return "random";
    case Access::kInstances:
      return "instances";
  }
  return "?";
}

double time_of(Access access, const std::vector<double>& randoms, std::size_t frame,
               std::size_t instance) {
  if (access == Access::kRandom) return randoms[(frame * 31 + instance) & 4095];
  return double(frame) * kFrame_s + double(instance) * kInstancePhase_s;
}

std::int64_t instances_of(Access access) { return access == Access::kInstances ? kCrowd : 1; }

void run_batch(benchmark::State& state, const RealClip& real, SimdTarget target,
               const CompileOptions& options, Outputs outputs, Access access) {
  if (Status forced = force_simd_target(target); !forced) {
    state.SkipWithError(forced.error().message.c_str());
    return;
  }
  Result<std::shared_ptr<const CompiledClip>> compiled =
      CompiledClip::compile(*real.clip, real.asset->skeleton, options);
  if (!compiled) {
    state.SkipWithError(compiled.error().message.c_str());
    reset_simd_target();
    return;
  }
  const CompiledClip& clip = **compiled;
  const std::size_t count = std::size_t(instances_of(access));
  std::vector<SamplingContext> contexts;
  std::vector<std::vector<Transform>> locals(count, std::vector<Transform>(clip.joint_count()));
  std::vector<std::vector<float>> floats(count, std::vector<float>(clip.float_count()));
  std::vector<SampleInstance> instances;
  contexts.reserve(count);
  for (std::size_t i = 0; i < count; ++i) contexts.emplace_back(clip);
  for (std::size_t i = 0; i < count; ++i) {
    instances.push_back({&clip, &contexts[i], 0.0, LoopMode::kLoop, locals[i], floats[i]});
  }
  const std::vector<double> randoms = random_times(*real.clip);
  const SampleJob job{instances, RotationBlend::kSlerp, outputs};
  std::size_t frame = 0;
  for (auto _ : state) {
    for (std::size_t i = 0; i < count; ++i)
      instances[i].time_s = time_of(access, randoms, frame, i);
    ++frame;
    job.run();
    benchmark::DoNotOptimize(locals.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * instances_of(access) *
                          std::int64_t(clip.joint_count()));
  const KeyStorage storage = clip.storage();
  state.counters["bytes"] = double(storage.bytes);
  state.counters["raw_float_bytes"] = double(storage.raw_float_bytes);
  state.counters["joints"] = double(clip.joint_count());
  state.SetLabel(batch::to_string(active_simd_target()));
  reset_simd_target();
}

void run_reference(benchmark::State& state, const RealClip& real, Access access) {
  const std::size_t count = std::size_t(instances_of(access));
  const std::vector<double> randoms = random_times(*real.clip);
  Pose pose;
  std::size_t frame = 0;
  for (auto _ : state) {
    for (std::size_t i = 0; i < count; ++i) {
      reference::sample_clip(*real.clip, real.asset->skeleton, time_of(access, randoms, frame, i),
                             LoopMode::kLoop, pose);
      benchmark::DoNotOptimize(pose.local.data());
    }
    ++frame;
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * instances_of(access) *
                          std::int64_t(real.asset->skeleton.joint_count()));
  state.counters["joints"] = double(real.asset->skeleton.joint_count());
}

double min_of(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

void register_all() {
  std::string error;
  static const std::vector<RealClip> clips = load_clips(error);
  if (clips.empty()) {
    benchmark::RegisterBenchmark("BM_Clip/shared-data-missing", [error](benchmark::State& state) {
      state.SkipWithError(error.c_str());
      for (auto _ : state) {
      }
    });
    return;
  }
  std::vector<SimdTarget> targets;
  for (SimdTarget t : available_simd_targets()) {
    if (t != SimdTarget::kScalar) targets.push_back(t);
  }
  for (const RealClip& real : clips) {
    for (Access access : {Access::kPlayback, Access::kRandom, Access::kInstances}) {
      const std::string suffix = std::string("/") + to_string(access);
      benchmark::RegisterBenchmark(
          ("BM_Clip/" + real.name + "/reference" + suffix).c_str(),
          [&real, access](benchmark::State& state) { run_reference(state, real, access); })
          ->ComputeStatistics("min", min_of);
      for (SimdTarget target : targets) {
        // Float keys, quantized keys, float keys into kept outputs.
        for (const std::string variant : {"", "-q16", "-kept"}) {
          CompileOptions options;
          options.quantize = variant == "-q16";
          const Outputs outputs = variant == "-kept" ? Outputs::kKept : Outputs::kRewritten;
          const std::string name =
              "BM_Clip/" + real.name + "/" + batch::to_string(target) + variant;
          benchmark::RegisterBenchmark((name + suffix).c_str(), [&real, target, options, outputs,
                                                                 access](benchmark::State& state) {
            run_batch(state, real, target, options, outputs, access);
          })->ComputeStatistics("min", min_of);
        }
      }
    }
  }
}

}  // namespace
}  // namespace inbetween::batch

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  inbetween::batch::register_all();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
