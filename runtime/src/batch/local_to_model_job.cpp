#include "inbetween/batch/local_to_model_job.h"

#include <cassert>

#include "layout.h"

namespace inbetween::batch {

Status LocalToModelJob::validate() const {
  for (std::size_t i = 0; i < instances.size(); ++i) {
    const ModelInstance& instance = instances[i];
    if (instance.skeleton == nullptr) return make_error("model instance ", i, ": no skeleton");
    const std::size_t joints = instance.skeleton->joint_count();
    if (instance.local.size() < joints) {
      return make_error("model instance ", i, ": local has ", instance.local.size(),
                        " transforms, the skeleton has ", joints, " joints");
    }
    if (instance.model.size() < joints) {
      return make_error("model instance ", i, ": model has room for ", instance.model.size(),
                        " matrices, the skeleton has ", joints, " joints");
    }
  }
  return {};
}

void LocalToModelJob::run() const {
  assert(validate().ok());
  const detail::KernelTable& kernels = detail::active_kernels();
  for (const ModelInstance& instance : instances) {
    kernels.local_to_model(*instance.skeleton, instance.local.data(), instance.model.data());
  }
}

}  // namespace inbetween::batch
