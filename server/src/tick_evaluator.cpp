#include "inbetween/server/tick_evaluator.h"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "inbetween/batch/batch.h"

namespace inbetween::server {

struct PreparedClip {
  std::shared_ptr<const batch::CompiledClip> compiled;
};

struct InstanceState::Impl {
  batch::SamplingContext context;
};

Result<std::shared_ptr<const PreparedClip>> prepare_clip(const Clip& clip,
                                                         const Skeleton& skeleton) {
  Result<std::shared_ptr<const batch::CompiledClip>> compiled =
      batch::CompiledClip::compile(clip, skeleton);
  if (!compiled) return compiled.error();
  auto prepared = std::make_shared<PreparedClip>();
  prepared->compiled = std::move(*compiled);
  return std::shared_ptr<const PreparedClip>(std::move(prepared));
}

double sampled_time(const PreparedClip& clip, double time_s, LoopMode loop) {
  return batch::sampled_time(*clip.compiled, time_s, loop);
}

protocol::CompactScheme compact_scheme_of(const PreparedClip& clip, const Skeleton& skeleton) {
  const batch::CompiledClip& compiled = *clip.compiled;
  const std::size_t joints = skeleton.joint_count();
  const double start = compiled.start_time();
  const double duration = compiled.duration();
  const std::size_t samples = std::min(
      kMaxRangeSamples,
      std::max(kMinRangeSamples, std::size_t(std::ceil(duration * kRangeSamplesPerSecond)) + 1));
  batch::SamplingContext context;
  context.prepare(compiled);
  std::vector<Transform> pose(joints);
  std::vector<float> floats(compiled.float_count());
  protocol::CompactRangeBuilder builder(joints);
  for (std::size_t k = 0; k < samples; ++k) {
    const double t = start + duration * double(k) / double(samples - 1);
    batch::sample(compiled, context, t, LoopMode::kClamp, pose, floats);
    builder.add(pose);
  }
  protocol::CompactScheme scheme = builder.build();
  // A constant axis stays constant (extent 0 is not sent at all); fixed rotations are kept.
  protocol::widen_ranges(scheme, kRangePadding, 1e-5f);
  return scheme;
}

void sample_pose(const PreparedClip& clip, [[maybe_unused]] const Skeleton& skeleton, double time_s,
                 LoopMode loop, std::span<Transform> local) {
  assert(local.size() == skeleton.joint_count());
  batch::SamplingContext context;
  context.prepare(*clip.compiled);
  std::vector<float> floats(clip.compiled->float_count());
  batch::sample(*clip.compiled, context, time_s, loop, local, floats);
}

void InstanceState::prepare(const PreparedClip& clip) { impl_->context.prepare(*clip.compiled); }

InstanceState::InstanceState() : impl_(std::make_unique<Impl>()) {}
InstanceState::~InstanceState() = default;
InstanceState::InstanceState(InstanceState&&) noexcept = default;
InstanceState& InstanceState::operator=(InstanceState&&) noexcept = default;

struct TickEvaluator::Impl {
  explicit Impl(std::size_t thread_count) : pool(thread_count) {}

  // Where instance i's outputs start in the flat buffers below.
  struct Slot {
    std::size_t local = 0, joints = 0;
    std::size_t floats = 0, float_count = 0;
    std::size_t model = 0;
    bool model_space = false;
    Transform* local_out = nullptr;  // the instance's local_out, if it had one
  };
  std::vector<Slot> slots;
  std::vector<Transform> local;
  std::vector<float> floats;
  std::vector<glm::mat4> model;
  // One pool for the server's lifetime; a pass runs on it with the calling thread taking part.
  batch::WorkerPool pool;
  std::vector<batch::SampleInstance> sample_instances;
  std::vector<batch::ModelInstance> model_instances;
};

TickEvaluator::TickEvaluator(std::size_t threads) : impl_(std::make_unique<Impl>(threads)) {
  assert(threads >= 1);
}
TickEvaluator::~TickEvaluator() = default;

std::size_t TickEvaluator::threads() const { return impl_->pool.thread_count(); }

void TickEvaluator::run_chunks(std::size_t units,
                               void (*fn)(void*, std::size_t, std::size_t, std::size_t),
                               void* context) {
  impl_->pool.run(units, fn, context);
}

void TickEvaluator::evaluate(std::span<const Instance> instances) {
  Impl& m = *impl_;
  m.slots.resize(instances.size());
  std::size_t local_total = 0, float_total = 0, model_total = 0;
  for (std::size_t i = 0; i < instances.size(); ++i) {
    const Instance& instance = instances[i];
    Impl::Slot& slot = m.slots[i];
    slot.joints = instance.skeleton->joint_count();
    slot.float_count = instance.clip->compiled->float_count();
    slot.local = local_total;
    slot.floats = float_total;
    slot.model = model_total;
    slot.model_space = instance.model_space;
    assert(instance.local_out.empty() || instance.local_out.size() == slot.joints);
    slot.local_out = instance.local_out.empty() ? nullptr : instance.local_out.data();
    if (slot.local_out == nullptr) local_total += slot.joints;
    float_total += slot.float_count;
    if (instance.model_space) model_total += slot.joints;
  }
  // Grow-only buffers: after the first ticks at a given load, a pass allocates nothing.
  if (m.local.size() < local_total) m.local.resize(local_total);
  if (m.floats.size() < float_total) m.floats.resize(float_total);
  if (m.model.size() < model_total) m.model.resize(model_total);

  // One job for every instance of the tick: the batch sampler walks each compiled clip's shared
  // keys for all of its instances, then one local-to-model job for the model-space ones.
  m.sample_instances.resize(instances.size());
  m.model_instances.clear();
  for (std::size_t i = 0; i < instances.size(); ++i) {
    const Instance& instance = instances[i];
    const Impl::Slot& slot = m.slots[i];
    batch::SampleInstance& s = m.sample_instances[i];
    s.clip = instance.clip->compiled.get();
    s.context = &instance.state->impl_->context;
    s.time_s = instance.time_s;
    s.loop = instance.loop;
    s.local = slot.local_out != nullptr
                  ? std::span<Transform>(slot.local_out, slot.joints)
                  : std::span<Transform>(m.local).subspan(slot.local, slot.joints);
    s.floats = std::span<float>(m.floats).subspan(slot.floats, slot.float_count);
    if (slot.model_space) {
      m.model_instances.push_back({instance.skeleton, s.local,
                                   std::span<glm::mat4>(m.model).subspan(slot.model, slot.joints)});
    }
  }
  const batch::SampleJob job{m.sample_instances};
  assert(job.validate().ok());
  m.pool.run(job);
  if (!m.model_instances.empty()) {
    const batch::LocalToModelJob to_model{m.model_instances};
    assert(to_model.validate().ok());
    m.pool.run(to_model);
  }
}

std::span<const Transform> TickEvaluator::local(std::size_t i) const {
  const Impl::Slot& slot = impl_->slots[i];
  if (slot.local_out != nullptr) return {slot.local_out, slot.joints};
  return std::span<const Transform>(impl_->local).subspan(slot.local, slot.joints);
}

std::span<const float> TickEvaluator::floats(std::size_t i) const {
  const Impl::Slot& slot = impl_->slots[i];
  return std::span<const float>(impl_->floats).subspan(slot.floats, slot.float_count);
}

std::span<const glm::mat4> TickEvaluator::model(std::size_t i) const {
  const Impl::Slot& slot = impl_->slots[i];
  if (!slot.model_space) return {};
  return std::span<const glm::mat4>(impl_->model).subspan(slot.model, slot.joints);
}

}  // namespace inbetween::server
