// Benchmarks of the batch evaluator (issue 3), each beside its baseline in the same executable:
// BM_ReferenceTRS is the scalar reference evaluator on exactly the data BM_SampleTRS samples.
//
// Data: <joints> joints, each with translation, rotation (SLERP) and scale tracks of 30 keys
// evenly spaced over a 1-second clip, random values (rotations uniform random unit quaternions).
// Access 0 (sequential) plays the clip looping at 60 Hz, frame after frame, with one persistent
// context; access 1 (random) samples a random time each call. items_per_second counts joint
// samples (one joint = its T, R and S). The SIMD target is the best one here unless
// INBETWEEN_SIMD_TARGET=scalar|sse4|avx2|avx512 says otherwise (the label names it).
#include <benchmark/benchmark.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "inbetween/batch/batch.h"
#include "inbetween/clip.h"
#include "inbetween/reference_evaluator.h"
#include "inbetween/skeleton.h"
#include "inbetween/track.h"

namespace inbetween::batch {
namespace {

constexpr int kKeys = 30;
constexpr double kFrame_s = 1.0 / 60.0;

glm::quat random_rotation(std::mt19937& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  for (;;) {
    const glm::vec4 v(n(rng), n(rng), n(rng), n(rng));
    const float len = glm::length(v);
    if (len > 1e-3f) return glm::quat(v.w / len, v.x / len, v.y / len, v.z / len);
  }
}

enum class Times { kUniform, kNonUniform, kNonUniformShared };

// The benchmark clip: every joint animated in T, R and S with 30 keys over one second.
struct Asset {
  Skeleton skeleton;
  Clip clip;
  std::shared_ptr<const CompiledClip> compiled;
};

std::vector<float> key_times(std::mt19937& rng, Times times) {
  std::vector<float> t(kKeys);
  if (times == Times::kUniform) {
    for (int k = 0; k < kKeys; ++k) t[std::size_t(k)] = float(k) / float(kKeys - 1);
    return t;
  }
  // Non-uniform: random gaps, still spanning [0, 1] (kNonUniform: each track its own times;
  // kNonUniformShared: one such array for every track, drawn with a fixed seed).
  std::uniform_real_distribution<float> gap(0.2f, 1.8f);
  double sum = 0.0;
  std::vector<double> gaps(kKeys - 1);
  for (double& g : gaps) sum += (g = gap(rng));
  double at = 0.0;
  t[0] = 0.0f;
  for (int k = 1; k < kKeys; ++k) t[std::size_t(k)] = float((at += gaps[std::size_t(k - 1)]) / sum);
  t.back() = 1.0f;
  return t;
}

const Asset& asset(int joints, Times times, Interpolation rotation = Interpolation::kLinear) {
  static const std::vector<float> shared_times = [] {
    std::mt19937 shared_rng(77);
    return key_times(shared_rng, Times::kNonUniform);
  }();
  static std::vector<std::pair<std::string, std::unique_ptr<Asset>>> cache;
  const std::string key = std::to_string(joints) + "/" + std::to_string(int(times)) + "/" +
                          std::to_string(int(rotation));
  for (const auto& [k, a] : cache) {
    if (k == key) return *a;
  }
  std::mt19937 rng(1234);
  std::uniform_real_distribution<float> pos(-1.0f, 1.0f), scl(0.5f, 1.5f);
  std::vector<std::string> names;
  std::vector<std::int32_t> parents;
  for (int j = 0; j < joints; ++j) {
    names.push_back("joint" + std::to_string(j));
    parents.push_back(j == 0 ? kNoParent : std::int32_t((j - 1) / 2));
  }
  auto a = std::make_unique<Asset>();
  a->skeleton = *Skeleton::make(names, parents, std::vector<Transform>(std::size_t(joints)));
  std::vector<Channel> channels;
  for (int j = 0; j < joints; ++j) {
    for (TargetPath path : {TargetPath::kTranslation, TargetPath::kRotation, TargetPath::kScale}) {
      std::vector<float> values;
      for (int k = 0; k < kKeys; ++k) {
        if (path == TargetPath::kRotation) {
          const glm::quat q = random_rotation(rng);
          values.insert(values.end(), {q.x, q.y, q.z, q.w});
        } else {
          auto& d = path == TargetPath::kScale ? scl : pos;
          values.insert(values.end(), {d(rng), d(rng), d(rng)});
        }
      }
      Channel c;
      c.target = {j, path, ""};
      const bool quat = path == TargetPath::kRotation;
      c.track = *Track::make(
          quat ? ValueType::kQuat : ValueType::kVec3, quat ? rotation : Interpolation::kLinear,
          times == Times::kNonUniformShared ? shared_times : key_times(rng, times), values);
      channels.push_back(std::move(c));
    }
  }
  a->clip = *Clip::make("bench", std::move(channels), std::size_t(joints));
  a->compiled = *CompiledClip::compile(a->clip, a->skeleton);
  cache.emplace_back(key, std::move(a));
  return *cache.back().second;
}

// Random times in the clip, drawn up front so the loop measures sampling, not the generator.
const std::vector<double>& random_times() {
  static const std::vector<double> times = [] {
    std::mt19937 rng(99);
    std::uniform_real_distribution<double> t(0.0, 1.0);
    std::vector<double> v(4096);
    for (double& x : v) x = t(rng);
    return v;
  }();
  return times;
}

void label(benchmark::State& state, const Asset& a) {
  state.SetLabel(to_string(active_simd_target()));
  const KeyStorage s = a.compiled->storage();
  state.counters["bytes_per_key"] = s.bytes_per_key();
  state.counters["raw_bytes_per_key"] = s.raw_bytes_per_key();
}

void run_sample(benchmark::State& state, Times times, RotationBlend blend,
                Interpolation rotation = Interpolation::kLinear) {
  const int joints = int(state.range(0));
  const bool sequential = state.range(1) == 0;
  const Asset& a = asset(joints, times, rotation);
  SamplingContext context(*a.compiled);
  std::vector<Transform> local(a.compiled->joint_count());
  const std::vector<double>& randoms = random_times();
  std::size_t frame = 0;
  for (auto _ : state) {
    const double t = sequential ? double(frame) * kFrame_s : randoms[frame & 4095];
    ++frame;
    sample(*a.compiled, context, t, LoopMode::kLoop, local, {}, blend);
    benchmark::DoNotOptimize(local.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * joints);
  label(state, a);
}

void BM_SampleTRS(benchmark::State& state) {
  run_sample(state, Times::kUniform, RotationBlend::kSlerp);
}
void BM_SampleTRSNlerp(benchmark::State& state) {
  run_sample(state, Times::kUniform, RotationBlend::kNlerp);
}
void BM_SampleTRSNonUniform(benchmark::State& state) {
  run_sample(state, Times::kNonUniform, RotationBlend::kSlerp);
}
// Irregular key times shared by every track (keyframed rather than baked animation).
void BM_SampleTRSNonUniformShared(benchmark::State& state) {
  run_sample(state, Times::kNonUniformShared, RotationBlend::kSlerp);
}

void BM_ReferenceTRS(benchmark::State& state) {
  const int joints = int(state.range(0));
  const bool sequential = state.range(1) == 0;
  const Asset& a = asset(joints, Times::kUniform);
  Pose pose;
  const std::vector<double>& randoms = random_times();
  std::size_t frame = 0;
  for (auto _ : state) {
    const double t = sequential ? double(frame) * kFrame_s : randoms[frame & 4095];
    ++frame;
    reference::sample_clip(a.clip, a.skeleton, t, LoopMode::kLoop, pose);
    benchmark::DoNotOptimize(pose.local.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * joints);
}

// Many instances of one clip in one job, each at its own time (instances × joints = items).
struct Crowd {
  std::vector<SamplingContext> contexts;
  std::vector<std::vector<Transform>> locals;
  std::vector<SampleInstance> instances;
  Crowd(const CompiledClip& clip, int count) {
    contexts.reserve(std::size_t(count));
    for (int i = 0; i < count; ++i) {
      contexts.emplace_back(clip);
      locals.emplace_back(clip.joint_count());
    }
    for (int i = 0; i < count; ++i) {
      instances.push_back(
          {&clip, &contexts[std::size_t(i)], 0.0, LoopMode::kLoop, locals[std::size_t(i)], {}});
    }
  }
  // Sequential: every instance advances one frame, from its own phase.
  void advance(std::size_t frame, bool sequential) {
    const std::vector<double>& randoms = random_times();
    for (std::size_t i = 0; i < instances.size(); ++i) {
      instances[i].time_s = sequential ? double(frame) * kFrame_s + double(i) * 0.137
                                       : randoms[(frame * 31 + i) & 4095];
    }
  }
};

void BM_SampleTRSInstances(benchmark::State& state) {
  const int joints = int(state.range(0));
  const bool sequential = state.range(1) == 0;
  const int count = int(state.range(2));
  const Asset& a = asset(joints, Times::kUniform);
  Crowd crowd(*a.compiled, count);
  std::size_t frame = 0;
  for (auto _ : state) {
    crowd.advance(frame++, sequential);
    SampleJob{crowd.instances}.run();
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * joints * count);
  label(state, a);
}

// One clip of <joints> sampled on a pool of <threads> (the caller included), wall-clock time.
void BM_SampleTRSThreads(benchmark::State& state) {
  const int joints = int(state.range(0));
  const bool sequential = state.range(1) == 0;
  WorkerPool pool(std::size_t(state.range(2)));
  const Asset& a = asset(joints, Times::kUniform);
  Crowd crowd(*a.compiled, 1);
  std::size_t frame = 0;
  for (auto _ : state) {
    crowd.advance(frame++, sequential);
    pool.run(SampleJob{crowd.instances});
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * joints);
  label(state, a);
}

// The server-scale case: 1,000 characters of 60 joints each, every one sampled once per frame,
// on a pool of <threads>. frames_per_s is how many such frames one second holds;
// budget_60hz is the fraction of a 16.7 ms frame one frame of sampling takes.
void BM_ServerFrame(benchmark::State& state) {
  constexpr int kCharacters = 1000;
  constexpr int kJoints = 60;
  WorkerPool pool(std::size_t(state.range(0)));
  const Asset& a = asset(kJoints, Times::kUniform);
  Crowd crowd(*a.compiled, kCharacters);
  std::size_t frame = 0;
  for (auto _ : state) {
    crowd.advance(frame++, true);
    pool.run(SampleJob{crowd.instances});
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * kCharacters * kJoints);
  state.counters["frames_per_s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  // (iterations / 60) per second, inverted: 60 · seconds per frame, the fraction of a 60 Hz frame.
  state.counters["budget_60hz"] = benchmark::Counter(
      double(state.iterations()) / 60.0, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  label(state, a);
}

// The same 60,000 joint samples with the reference evaluator, for the ratio.
void BM_ReferenceServerFrame(benchmark::State& state) {
  constexpr int kCharacters = 1000;
  const Asset& a = asset(60, Times::kUniform);
  Pose pose;
  std::size_t frame = 0;
  for (auto _ : state) {
    for (int i = 0; i < kCharacters; ++i) {
      reference::sample_clip(a.clip, a.skeleton, double(frame) * kFrame_s + i * 0.137,
                             LoopMode::kLoop, pose);
      benchmark::DoNotOptimize(pose.local.data());
    }
    ++frame;
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * kCharacters * 60);
}

// Local to model on the sampled poses of the server-scale case (not part of sampling).
void BM_LocalToModel(benchmark::State& state) {
  const int joints = int(state.range(0));
  const Asset& a = asset(joints, Times::kUniform);
  SamplingContext context(*a.compiled);
  std::vector<Transform> local(a.compiled->joint_count());
  sample(*a.compiled, context, 0.3, LoopMode::kLoop, local, {});
  std::vector<glm::mat4> model(local.size());
  const ModelInstance instance{&a.skeleton, local, model};
  const LocalToModelJob job{std::span<const ModelInstance>(&instance, 1)};
  for (auto _ : state) {
    job.run();
    benchmark::DoNotOptimize(model.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * joints);
  state.SetLabel(to_string(active_simd_target()));
}

void BM_ReferenceLocalToModel(benchmark::State& state) {
  const int joints = int(state.range(0));
  const Asset& a = asset(joints, Times::kUniform);
  SamplingContext context(*a.compiled);
  std::vector<Transform> local(a.compiled->joint_count());
  sample(*a.compiled, context, 0.3, LoopMode::kLoop, local, {});
  std::vector<glm::mat4> model(local.size());
  for (auto _ : state) {
    local_to_model(a.skeleton, local, model);
    benchmark::DoNotOptimize(model.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * joints);
}

// The memory floor: copying the 80 bytes of keys a joint sample reads (two keys of T, R and S)
// into its 40-byte output, with nothing computed. Sequential walks the clip like playback.
void BM_CopyKeysFloor(benchmark::State& state) {
  const int joints = int(state.range(0));
  const std::size_t key_floats = std::size_t(joints) * 10;
  std::vector<float> keys(key_floats * kKeys, 1.0f);
  std::vector<float> out(key_floats);
  std::size_t frame = 0;
  for (auto _ : state) {
    const std::size_t k = std::size_t(double(frame++) * kFrame_s * (kKeys - 1)) % (kKeys - 1);
    const float* a = keys.data() + k * key_floats;
    const float* b = a + key_floats;
    for (std::size_t i = 0; i < key_floats; ++i) out[i] = a[i] + b[i];
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * joints);
}

// With --benchmark_repetitions=N the aggregates include the minimum too: on a machine shared with
// other work the fastest repetition is the one least disturbed by it.
double min_of(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

// Accuracy, measured beside the speed: 1,000 random key pairs <angle> degrees apart (as
// rotations; random axes), each a rotation track of two keys, sampled at 101 parameters.
// max_slerp_error: the largest |batch − reference| of any rotation component with SLERP (the
// reference is double precision). max_nlerp_deg: the largest angle between RotationBlend::kNlerp
// and the exact SLERP, in degrees. The timed loop samples the 1,000 tracks once per iteration.
void BM_RotationAccuracy(benchmark::State& state) {
  constexpr int kPairs = 1000;
  const double angle = double(state.range(0)) * 3.14159265358979323846 / 180.0;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<std::string> names;
  std::vector<Channel> channels;
  for (int j = 0; j < kPairs; ++j) {
    names.push_back(std::to_string(j));  // ("j" + to_string trips GCC 12's -Wrestrict at -O3)
    const glm::quat a = random_rotation(rng);
    const glm::quat b =
        a * glm::angleAxis(float(angle), glm::normalize(glm::vec3(u(rng), u(rng), u(rng) + 2.0f)));
    Channel c;
    c.target = {j, TargetPath::kRotation, ""};
    c.track = *Track::make(ValueType::kQuat, Interpolation::kLinear, std::vector<float>{0, 1},
                           std::vector<float>{a.x, a.y, a.z, a.w, b.x, b.y, b.z, b.w});
    channels.push_back(std::move(c));
  }
  const Skeleton skeleton = *Skeleton::make(names, std::vector<std::int32_t>(kPairs, kNoParent),
                                            std::vector<Transform>(kPairs));
  const Clip clip = *Clip::make("pairs", std::move(channels), kPairs);
  const auto compiled = *CompiledClip::compile(clip, skeleton);
  SamplingContext context(*compiled);
  std::vector<Transform> exact(kPairs), fast(kPairs);
  Pose pose;
  double max_error = 0.0, max_nlerp_deg = 0.0;
  for (int i = 0; i <= 100; ++i) {
    const double t = i / 100.0;
    sample(*compiled, context, t, LoopMode::kClamp, exact, {}, RotationBlend::kSlerp);
    sample(*compiled, context, t, LoopMode::kClamp, fast, {}, RotationBlend::kNlerp);
    reference::sample_clip(clip, skeleton, t, LoopMode::kClamp, pose);
    for (int j = 0; j < kPairs; ++j) {
      const glm::quat& e = exact[std::size_t(j)].rotation;
      const glm::quat& r = pose.local[std::size_t(j)].rotation;
      for (int c = 0; c < 4; ++c) max_error = std::max(max_error, double(std::abs(e[c] - r[c])));
      const glm::dvec4 p(e.x, e.y, e.z, e.w);
      glm::dvec4 q(fast[std::size_t(j)].rotation.x, fast[std::size_t(j)].rotation.y,
                   fast[std::size_t(j)].rotation.z, fast[std::size_t(j)].rotation.w);
      if (glm::dot(p, q) < 0.0) q = -q;
      const double deg =
          4.0 * std::atan2(glm::length(p - q), glm::length(p + q)) * 57.29577951308232;
      max_nlerp_deg = std::max(max_nlerp_deg, deg);
    }
  }
  std::size_t frame = 0;
  for (auto _ : state) {
    sample(*compiled, context, double(frame++ % 100) / 100.0, LoopMode::kClamp, exact, {});
    benchmark::DoNotOptimize(exact.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(std::int64_t(state.iterations()) * kPairs);
  state.counters["max_slerp_error"] = max_error;
  state.counters["max_nlerp_deg"] = max_nlerp_deg;
  state.SetLabel(to_string(active_simd_target()));
}

#if defined(__x86_64__)
// GCC 12's AVX-512 intrinsics trip its own -Wmaybe-uninitialized (their _mm512_undefined_*).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// The floor of the output stage on AVX-512, with no interpolation at all: the 4×4-per-block
// transposes and the three 16-byte stores per joint (translation and scale masked to 12 bytes)
// that write <joints> Transforms from rows already in registers, exactly as the kernels do.
__attribute__((target("avx512f,avx512vl,avx512dq"), noinline)) void store_transforms(
    float* out, int joints, __m512 x, __m512 y, __m512 z, __m512 w) {
  for (int g = 0; g < joints; g += 16) {
    for (int track = 0; track < 3; ++track) {
      const __m512 t0 = _mm512_unpacklo_ps(x, y), t1 = _mm512_unpacklo_ps(z, w);
      const __m512 t2 = _mm512_unpackhi_ps(x, y), t3 = _mm512_unpackhi_ps(z, w);
      __m512 r[4];
      r[0] = _mm512_castpd_ps(_mm512_unpacklo_pd(_mm512_castps_pd(t0), _mm512_castps_pd(t1)));
      r[1] = _mm512_castpd_ps(_mm512_unpackhi_pd(_mm512_castps_pd(t0), _mm512_castps_pd(t1)));
      r[2] = _mm512_castpd_ps(_mm512_unpacklo_pd(_mm512_castps_pd(t2), _mm512_castps_pd(t3)));
      r[3] = _mm512_castpd_ps(_mm512_unpackhi_pd(_mm512_castps_pd(t2), _mm512_castps_pd(t3)));
      float* base = out + g * 10 + (track == 0 ? 0 : track == 1 ? 3 : 7);
      const __mmask8 m = track == 1 ? 0xf : 0x7;
      for (int i = 0; i < 4; ++i) {
        float* p = base + i * 10;
        _mm_mask_storeu_ps(p, m, _mm512_castps512_ps128(r[i]));
        _mm_mask_storeu_ps(p + 40, m, _mm512_extractf32x4_ps(r[i], 1));
        _mm_mask_storeu_ps(p + 80, m, _mm512_extractf32x4_ps(r[i], 2));
        _mm_mask_storeu_ps(p + 120, m, _mm512_extractf32x4_ps(r[i], 3));
      }
      x = _mm512_add_ps(x, w);
    }
  }
}

__attribute__((target("avx512f,avx512vl,avx512dq"))) void run_store_floor(
    benchmark::State& state, std::vector<Transform>& local) {
  const __m512 x = _mm512_set1_ps(1.0f), y = _mm512_set1_ps(2.0f), z = _mm512_set1_ps(3.0f),
               w = _mm512_set1_ps(1e-9f);
  for (auto _ : state) {
    store_transforms(reinterpret_cast<float*>(local.data()), int(local.size()), x, y, z, w);
    benchmark::ClobberMemory();
  }
}

void BM_StoreTransformsFloor(benchmark::State& state) {
  if (!__builtin_cpu_supports("avx512f")) {
    state.SkipWithError("needs AVX-512");
    return;
  }
  std::vector<Transform> local(std::size_t(state.range(0)));
  run_store_floor(state, local);
  state.SetItemsProcessed(std::int64_t(state.iterations()) * state.range(0));
}
#pragma GCC diagnostic pop
#endif

void joints_and_access(benchmark::internal::Benchmark* b) {
  b->ComputeStatistics("min", min_of);
  b->ArgNames({"joints", "access"});
  for (int joints : {64, 1024, 8192}) {
    for (int access : {0, 1}) b->Args({joints, access});
  }
}

BENCHMARK(BM_SampleTRS)->Apply(joints_and_access);
BENCHMARK(BM_ReferenceTRS)->Apply(joints_and_access);
BENCHMARK(BM_SampleTRSNlerp)->Apply(joints_and_access);
BENCHMARK(BM_SampleTRSNonUniform)->Apply(joints_and_access);
BENCHMARK(BM_SampleTRSNonUniformShared)->Apply(joints_and_access);
BENCHMARK(BM_SampleTRSInstances)
    ->ComputeStatistics("min", min_of)
    ->ArgNames({"joints", "access", "instances"})
    ->Args({64, 0, 256})
    ->Args({64, 1, 256});
BENCHMARK(BM_SampleTRSThreads)
    ->ComputeStatistics("min", min_of)
    ->ArgNames({"joints", "access", "threads"})
    ->Args({8192, 0, 1})
    ->Args({8192, 0, 2})
    ->Args({8192, 1, 1})
    ->Args({8192, 1, 2})
    ->UseRealTime();
BENCHMARK(BM_ServerFrame)
    ->ComputeStatistics("min", min_of)
    ->ArgNames({"threads"})
    ->Arg(1)
    ->Arg(2)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ReferenceServerFrame)->ComputeStatistics("min", min_of)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_LocalToModel)
    ->ComputeStatistics("min", min_of)
    ->ArgNames({"joints"})
    ->Arg(64)
    ->Arg(1024);
BENCHMARK(BM_ReferenceLocalToModel)
    ->ComputeStatistics("min", min_of)
    ->ArgNames({"joints"})
    ->Arg(64)
    ->Arg(1024);
BENCHMARK(BM_RotationAccuracy)
    ->ArgNames({"degrees"})
    ->Arg(180)
    ->Arg(179)
    ->Arg(120)
    ->Arg(90)
    ->Arg(10);
#if defined(__x86_64__)
BENCHMARK(BM_StoreTransformsFloor)
    ->ComputeStatistics("min", min_of)
    ->ArgNames({"joints"})
    ->Arg(64)
    ->Arg(1024);
#endif
BENCHMARK(BM_CopyKeysFloor)
    ->ComputeStatistics("min", min_of)
    ->ArgNames({"joints"})
    ->Arg(64)
    ->Arg(1024)
    ->Arg(8192);

}  // namespace
}  // namespace inbetween::batch

BENCHMARK_MAIN();
