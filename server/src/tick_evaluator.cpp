#include "inbetween/server/tick_evaluator.h"

#include <cassert>

#if INBETWEEN_SERVER_HAVE_BATCH
#include "inbetween/batch/batch.h"
#else
#include "inbetween/pose.h"
#include "inbetween/reference_evaluator.h"
#endif

namespace inbetween::server {

#if INBETWEEN_SERVER_HAVE_BATCH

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

void InstanceState::prepare(const PreparedClip& clip) { impl_->context.prepare(*clip.compiled); }

#else  // Until the batch evaluator is built: the reference evaluator, one instance at a time.

struct PreparedClip {
  const Clip* clip = nullptr;  // owned by the LibraryClip that owns this
};

struct InstanceState::Impl {
  Pose pose;
};

Result<std::shared_ptr<const PreparedClip>> prepare_clip(const Clip& clip, const Skeleton&) {
  auto prepared = std::make_shared<PreparedClip>();
  prepared->clip = &clip;
  return std::shared_ptr<const PreparedClip>(std::move(prepared));
}

void InstanceState::prepare(const PreparedClip&) {}

#endif

InstanceState::InstanceState() : impl_(std::make_unique<Impl>()) {}
InstanceState::~InstanceState() = default;
InstanceState::InstanceState(InstanceState&&) noexcept = default;
InstanceState& InstanceState::operator=(InstanceState&&) noexcept = default;

struct TickEvaluator::Impl {
  explicit Impl(std::size_t thread_count)
#if INBETWEEN_SERVER_HAVE_BATCH
      : pool(thread_count)
#endif
  {
    (void)thread_count;
  }

  // Where instance i's outputs start in the flat buffers below.
  struct Slot {
    std::size_t local = 0, joints = 0;
    std::size_t floats = 0, float_count = 0;
    std::size_t model = 0;
    bool model_space = false;
  };
  std::vector<Slot> slots;
  std::vector<Transform> local;
  std::vector<float> floats;
  std::vector<glm::mat4> model;
#if INBETWEEN_SERVER_HAVE_BATCH
  batch::WorkerPool pool;
  std::vector<batch::SampleInstance> sample_instances;
  std::vector<batch::ModelInstance> model_instances;
#endif
};

TickEvaluator::TickEvaluator(std::size_t threads) : impl_(std::make_unique<Impl>(threads)) {
  assert(threads >= 1);
}
TickEvaluator::~TickEvaluator() = default;

std::size_t TickEvaluator::threads() const {
#if INBETWEEN_SERVER_HAVE_BATCH
  return impl_->pool.thread_count();
#else
  return 1;
#endif
}

void TickEvaluator::evaluate(std::span<const Instance> instances) {
  Impl& m = *impl_;
  m.slots.resize(instances.size());
  std::size_t local_total = 0, float_total = 0, model_total = 0;
  for (std::size_t i = 0; i < instances.size(); ++i) {
    const Instance& instance = instances[i];
    Impl::Slot& slot = m.slots[i];
    slot.joints = instance.skeleton->joint_count();
#if INBETWEEN_SERVER_HAVE_BATCH
    slot.float_count = instance.clip->compiled->float_count();
#else
    slot.float_count = instance.clip->clip->float_count();
#endif
    slot.local = local_total;
    slot.floats = float_total;
    slot.model = model_total;
    slot.model_space = instance.model_space;
    local_total += slot.joints;
    float_total += slot.float_count;
    if (instance.model_space) model_total += slot.joints;
  }
  // Grow-only buffers: after the first ticks at a given load, a pass allocates nothing.
  if (m.local.size() < local_total) m.local.resize(local_total);
  if (m.floats.size() < float_total) m.floats.resize(float_total);
  if (m.model.size() < model_total) m.model.resize(model_total);

#if INBETWEEN_SERVER_HAVE_BATCH
  m.sample_instances.resize(instances.size());
  m.model_instances.clear();
  for (std::size_t i = 0; i < instances.size(); ++i) {
    const Instance& instance = instances[i];
    const Impl::Slot& slot = m.slots[i];
    batch::SampleInstance& s = m.sample_instances[i];
    s.clip = instance.clip->compiled.get();
    s.context = &instance.state->impl_->context;
    s.time_s = instance.clip_time_s;
    s.loop = LoopMode::kClamp;  // the time is mapped already
    s.local = std::span<Transform>(m.local).subspan(slot.local, slot.joints);
    s.floats = std::span<float>(m.floats).subspan(slot.floats, slot.float_count);
    if (slot.model_space) {
      m.model_instances.push_back(
          {instance.skeleton, s.local, std::span<glm::mat4>(m.model).subspan(slot.model,
                                                                            slot.joints)});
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
#else
  for (std::size_t i = 0; i < instances.size(); ++i) {
    const Instance& instance = instances[i];
    const Impl::Slot& slot = m.slots[i];
    Pose& pose = instance.state->impl_->pose;
    reference::sample_clip(*instance.clip->clip, *instance.skeleton, instance.clip_time_s,
                           LoopMode::kClamp, pose);
    std::copy(pose.local.begin(), pose.local.end(), m.local.begin() + std::ptrdiff_t(slot.local));
    std::copy(pose.floats.begin(), pose.floats.end(),
              m.floats.begin() + std::ptrdiff_t(slot.floats));
    if (slot.model_space) {
      local_to_model(*instance.skeleton, std::span<const Transform>(pose.local),
                     std::span<glm::mat4>(m.model).subspan(slot.model, slot.joints));
    }
  }
#endif
}

std::span<const Transform> TickEvaluator::local(std::size_t i) const {
  const Impl::Slot& slot = impl_->slots[i];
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
