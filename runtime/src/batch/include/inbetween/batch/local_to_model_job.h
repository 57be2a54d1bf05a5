// Local-to-model transforms in batch: for many instances, model[j] = model[parent(j)] ·
// to_matrix(local[j]) down each skeleton, as inbetween::local_to_model (pose.h) computes it for
// one. A run never allocates, locks, logs or throws.
#pragma once

#include <glm/glm.hpp>
#include <span>

#include "inbetween/math.h"
#include "inbetween/result.h"
#include "inbetween/skeleton.h"

namespace inbetween::batch {

struct ModelInstance {
  // Not owned; must outlive the run.
  const Skeleton* skeleton = nullptr;
  // At least skeleton->joint_count() local transforms (for example a SampleInstance's output).
  std::span<const Transform> local;
  // Caller-owned output, at least skeleton->joint_count() matrices (column-major, GLM's layout);
  // the first joint_count() are written. Must not overlap another instance's output or any input.
  std::span<glm::mat4> model;
};

struct LocalToModelJob {
  std::span<const ModelInstance> instances;

  // Checks every instance (skeleton set, spans large enough); the error names the instance.
  Status validate() const;
  // Converts every instance on the calling thread; WorkerPool::run spreads a job over a pool.
  void run() const;
};

}  // namespace inbetween::batch
