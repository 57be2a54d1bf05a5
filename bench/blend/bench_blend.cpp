// Blending benchmarks (issue 14): BlendJob on the active SIMD target beside the scalar
// double-precision reference blend, in the same run.
//
// - BM_Blend/<joints>/<layers>: override layers of random poses at weights that sum past 1, every
//   second layer masked (as a upper-body layer is), into one pose.
// - BM_BlendAdditive/<joints>/<layers>: one override layer and (layers − 1) additive layers.
// - BM_ReferenceBlend/<joints>/<layers>: the reference blend on the same inputs as BM_Blend.
// - BM_BlendUnmasked, BM_ReferenceBlendUnmasked: the same without masks, so every layer reaches
//   every joint (a crossfade's case; both implementations skip joints of weight 0, so the masked
//   layers above cost them less, BlendJob a whole block of joints at a time).
// items_per_second counts joint-layers (joints × layers) blended.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "inbetween/batch/simd_target.h"
#include "inbetween/blend/blend_job.h"
#include "inbetween/blend/reference_blend.h"

namespace inbetween::blend {
namespace {

struct Inputs {
  std::vector<std::vector<Transform>> poses;
  std::vector<std::vector<float>> masks;
  std::vector<Transform> reference, rest, out;
  std::vector<BlendLayer> layers;
  std::vector<LayerPose> reference_layers;
};

Inputs make_inputs(std::size_t joints, std::size_t layer_count, std::size_t additive,
                   bool masked = true) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f), weight(0.2f, 1.0f);
  Inputs in;
  auto random_pose = [&] {
    std::vector<Transform> pose(joints);
    for (Transform& t : pose) {
      t.translation = {unit(rng), unit(rng), unit(rng)};
      t.rotation = glm::normalize(glm::quat(unit(rng), unit(rng), unit(rng), unit(rng)));
      t.scale = {1.0f + 0.1f * unit(rng), 1.0f, 1.0f};
    }
    return pose;
  };
  in.rest = random_pose();
  in.reference = random_pose();
  in.out.resize(joints);
  in.poses.resize(layer_count);
  in.masks.resize(layer_count);
  for (std::size_t i = 0; i < layer_count; ++i) {
    in.poses[i] = random_pose();
    if (masked && i % 2 == 1) {
      for (std::size_t j = 0; j < joints; ++j) in.masks[i].push_back(j < joints / 2 ? 1.0f : 0.0f);
    }
  }
  for (std::size_t i = 0; i < layer_count; ++i) {
    const bool is_additive = i >= layer_count - additive;
    BlendLayer layer{in.poses[i], weight(rng), in.masks[i],
                     is_additive ? BlendMode::kAdditive : BlendMode::kOverride,
                     is_additive ? std::span<const Transform>(in.reference)
                                 : std::span<const Transform>()};
    in.layers.push_back(layer);
    in.reference_layers.push_back(
        {layer.local, layer.weight, layer.joint_weights, layer.mode, layer.reference});
  }
  return in;
}

// BlendJob on (layers − additive) override layers and `additive` additive ones.
void run_blend(benchmark::State& state, std::size_t additive, bool masked = true) {
  const auto joints = std::size_t(state.range(0)), layers = std::size_t(state.range(1));
  Inputs in = make_inputs(joints, layers, additive, masked);
  const BlendJob job{in.layers, in.rest, in.out};
  if (const Status valid = job.validate(); !valid) {
    state.SkipWithError(valid.error().message.c_str());
    return;
  }
  for (auto _ : state) {
    job.run();
    benchmark::DoNotOptimize(in.out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * std::int64_t(joints * layers));
  state.SetLabel(batch::to_string(batch::active_simd_target()));
}

void BM_Blend(benchmark::State& state) { run_blend(state, 0); }
void BM_BlendUnmasked(benchmark::State& state) { run_blend(state, 0, false); }
void BM_BlendAdditive(benchmark::State& state) {
  run_blend(state, std::size_t(state.range(1)) - 1);
}

void run_reference_blend(benchmark::State& state, bool masked) {
  const auto joints = std::size_t(state.range(0)), layers = std::size_t(state.range(1));
  Inputs in = make_inputs(joints, layers, 0, masked);
  for (auto _ : state) {
    reference_blend(in.reference_layers, in.rest, in.out);
    benchmark::DoNotOptimize(in.out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * std::int64_t(joints * layers));
}

void BM_ReferenceBlend(benchmark::State& state) { run_reference_blend(state, true); }
void BM_ReferenceBlendUnmasked(benchmark::State& state) { run_reference_blend(state, false); }

void Shapes(benchmark::internal::Benchmark* b) {
  for (const int joints : {16, 64, 256}) {
    for (const int layers : {2, 4, 8}) b->Args({joints, layers});
  }
}

BENCHMARK(BM_Blend)->Apply(Shapes);
BENCHMARK(BM_BlendAdditive)->Args({64, 2})->Args({64, 4});
BENCHMARK(BM_ReferenceBlend)->Apply(Shapes);
BENCHMARK(BM_BlendUnmasked)->Args({64, 2})->Args({64, 4})->Args({64, 8});
BENCHMARK(BM_ReferenceBlendUnmasked)->Args({64, 2})->Args({64, 4})->Args({64, 8});

}  // namespace
}  // namespace inbetween::blend

BENCHMARK_MAIN();
