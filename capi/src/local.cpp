// The C API's local side: a library is a loaded glTF asset with every clip compiled for the batch
// evaluator; an instance is one clip's sampling context and scratch pose; inbetween_sample runs one
// batch SampleJob per chunk of instances on the calling thread.
#include <algorithm>
#include <array>
#include <charconv>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "boundary.h"
#include "inbetween/batch/compiled_clip.h"
#include "inbetween/batch/sample_job.h"
#include "inbetween/batch/sampling_context.h"
#include "inbetween/gltf_import.h"
#include "inbetween/inbetween.h"
#include "inbetween/reference_evaluator.h"

// The caller's transforms are copied from the evaluator's in one memcpy: the layouts must agree.
static_assert(sizeof(inbetween::Transform) == sizeof(inbetween_transform));
static_assert(offsetof(inbetween::Transform, rotation) == offsetof(inbetween_transform, rotation));
static_assert(offsetof(inbetween::Transform, scale) == offsetof(inbetween_transform, scale));

struct inbetween_library {
  inbetween::Asset asset;
  std::vector<std::shared_ptr<const inbetween::batch::CompiledClip>> compiled;  // one per clip
};

struct inbetween_instance {
  const inbetween_library* library = nullptr;
  std::uint32_t clip = 0;
  inbetween::LoopMode loop = inbetween::LoopMode::kClamp;
  inbetween::batch::SamplingContext context;
  // The evaluator writes here, then one memcpy per instance copies to the caller's array. Nothing
  // else writes it (SampleJob's Outputs::kKept relies on that).
  std::vector<inbetween::Transform> local;
  std::vector<float> floats;
};

namespace inbetween::capi {
namespace {

inbetween_status check_clip(const inbetween_library* library, std::uint32_t clip) {
  if (!library) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "library is NULL");
  if (clip >= library->asset.clips.size()) {
    return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "clip ", clip, " is out of range (",
                library->asset.name, " has ", library->asset.clips.size(), ")");
  }
  return INBETWEEN_OK;
}

inbetween_channel_path channel_path(TargetPath path) {
  switch (path) {
    case TargetPath::kTranslation:
      return INBETWEEN_PATH_TRANSLATION;
    case TargetPath::kRotation:
      return INBETWEEN_PATH_ROTATION;
    case TargetPath::kScale:
      return INBETWEEN_PATH_SCALE;
    case TargetPath::kWeights:
      return INBETWEEN_PATH_WEIGHTS;
    case TargetPath::kProperty:
      return INBETWEEN_PATH_PROPERTY;
  }
  return INBETWEEN_PATH_PROPERTY;
}

// How many instances one SampleJob takes: their descriptions live on the stack, so sampling any
// number of instances allocates nothing.
constexpr std::size_t kChunk = 64;

}  // namespace
}  // namespace inbetween::capi

using namespace inbetween;
using namespace inbetween::capi;

extern "C" {

inbetween_status inbetween_library_open(const char* path, inbetween_library** out) {
  return guarded([&]() -> inbetween_status {
    if (!path || !out) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "path or out is NULL");
    Result<Asset> asset = gltf::load_file(path);
    if (!asset) return fail(INBETWEEN_ERROR_FILE, asset.error().message);
    auto library = std::make_unique<inbetween_library>();
    library->asset = std::move(*asset);
    for (const Clip& clip : library->asset.clips) {
      auto compiled = batch::CompiledClip::compile(clip, library->asset.skeleton);
      if (!compiled) {
        return fail(INBETWEEN_ERROR_FILE, path, ": clip '", clip.name(),
                    "': ", compiled.error().message);
      }
      library->compiled.push_back(std::move(*compiled));
    }
    *out = library.release();
    return INBETWEEN_OK;
  });
}

void inbetween_library_close(inbetween_library* library) { delete library; }

inbetween_status inbetween_library_name(const inbetween_library* library, char* buffer,
                                        size_t capacity, size_t* length) {
  return guarded([&]() -> inbetween_status {
    if (!library) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "library is NULL");
    return copy_string(library->asset.name, buffer, capacity, length);
  });
}

inbetween_status inbetween_library_clip_count(const inbetween_library* library, uint32_t* count) {
  return guarded([&]() -> inbetween_status {
    if (!library || !count)
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "library or count is NULL");
    *count = std::uint32_t(library->asset.clips.size());
    return INBETWEEN_OK;
  });
}

inbetween_status inbetween_library_find_clip(const inbetween_library* library,
                                             const char* name_or_index, uint32_t* clip) {
  return guarded([&]() -> inbetween_status {
    if (!library || !name_or_index || !clip) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "library, name_or_index or clip is NULL");
    }
    const std::vector<Clip>& clips = library->asset.clips;
    const std::string selector = name_or_index;
    for (std::size_t i = 0; i < clips.size(); ++i) {
      if (clips[i].name() == selector) {
        *clip = std::uint32_t(i);
        return INBETWEEN_OK;
      }
    }
    std::size_t index = 0;
    const auto parsed = std::from_chars(selector.data(), selector.data() + selector.size(), index);
    if (parsed.ec == std::errc() && parsed.ptr == selector.data() + selector.size() &&
        index < clips.size()) {
      *clip = std::uint32_t(index);
      return INBETWEEN_OK;
    }
    std::string names;
    for (std::size_t i = 0; i < clips.size(); ++i)
      names += (i ? ", '" : "'") + clips[i].name() + "'";
    return fail(INBETWEEN_ERROR_NOT_FOUND, "no animation '", selector, "' in ", library->asset.name,
                " (it has ", clips.size(), ": ", names.empty() ? std::string("none") : names, ")");
  });
}

inbetween_status inbetween_clip_name(const inbetween_library* library, uint32_t clip, char* buffer,
                                     size_t capacity, size_t* length) {
  return guarded([&]() -> inbetween_status {
    if (inbetween_status s = check_clip(library, clip)) return s;
    return copy_string(library->asset.clips[clip].name(), buffer, capacity, length);
  });
}

inbetween_status inbetween_clip_get_info(const inbetween_library* library, uint32_t clip,
                                         inbetween_clip_info* info) {
  return guarded([&]() -> inbetween_status {
    if (inbetween_status s = check_clip(library, clip)) return s;
    if (!info) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "info is NULL");
    const Clip& c = library->asset.clips[clip];
    info->start_time_s = c.start_time();
    info->duration_s = c.duration();
    info->joint_count = std::uint32_t(library->asset.skeleton.joint_count());
    info->float_count = std::uint32_t(c.float_count());
    info->channel_count = std::uint32_t(c.channels().size());
    return INBETWEEN_OK;
  });
}

inbetween_status inbetween_library_joint_count(const inbetween_library* library, uint32_t* count) {
  return guarded([&]() -> inbetween_status {
    if (!library || !count)
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "library or count is NULL");
    *count = std::uint32_t(library->asset.skeleton.joint_count());
    return INBETWEEN_OK;
  });
}

inbetween_status inbetween_library_joint_name(const inbetween_library* library, uint32_t joint,
                                              char* buffer, size_t capacity, size_t* length) {
  return guarded([&]() -> inbetween_status {
    if (!library) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "library is NULL");
    const Skeleton& skeleton = library->asset.skeleton;
    if (joint >= skeleton.joint_count()) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "joint ", joint, " is out of range (",
                  skeleton.joint_count(), " joints)");
    }
    return copy_string(skeleton.joint_names()[joint], buffer, capacity, length);
  });
}

inbetween_status inbetween_library_skeleton(const inbetween_library* library, int32_t* parents,
                                            inbetween_transform* rest, size_t capacity) {
  return guarded([&]() -> inbetween_status {
    if (!library) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "library is NULL");
    const Skeleton& skeleton = library->asset.skeleton;
    if (capacity < skeleton.joint_count()) {
      return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, "capacity ", capacity, " is less than the ",
                  skeleton.joint_count(), " joints");
    }
    if (parents) std::copy(skeleton.parents().begin(), skeleton.parents().end(), parents);
    if (rest) {
      std::memcpy(rest, skeleton.rest_pose().data(), skeleton.joint_count() * sizeof(Transform));
    }
    return INBETWEEN_OK;
  });
}

inbetween_status inbetween_clip_channel(const inbetween_library* library, uint32_t clip,
                                        uint32_t channel, inbetween_channel* out) {
  return guarded([&]() -> inbetween_status {
    if (inbetween_status s = check_clip(library, clip)) return s;
    const auto channels = library->asset.clips[clip].channels();
    if (channel >= channels.size() || !out) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "channel ", channel, " is out of range (",
                  channels.size(), " channels) or out is NULL");
    }
    const Channel& c = channels[channel];
    out->joint = std::uint32_t(c.target.joint);
    out->path = channel_path(c.target.path);
    out->components = std::uint32_t(c.track.components());
    out->float_offset = c.float_offset;
    return INBETWEEN_OK;
  });
}

const char* inbetween_channel_path_name(inbetween_channel_path path) {
  switch (path) {
    case INBETWEEN_PATH_TRANSLATION:
      return "translation";
    case INBETWEEN_PATH_ROTATION:
      return "rotation";
    case INBETWEEN_PATH_SCALE:
      return "scale";
    case INBETWEEN_PATH_WEIGHTS:
      return "weights";
    case INBETWEEN_PATH_PROPERTY:
      return "property";
  }
  return "unknown";
}

inbetween_status inbetween_clip_sample_channels(const inbetween_library* library, uint32_t clip,
                                                double time_s, inbetween_loop_mode loop,
                                                float* values, size_t capacity) {
  return guarded([&]() -> inbetween_status {
    if (inbetween_status s = check_clip(library, clip)) return s;
    Result<LoopMode> mode = to_loop_mode(loop);
    if (!mode) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, mode.error().message);
    if (!std::isfinite(time_s)) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "time ", time_s, " is not finite");
    }
    const Clip& c = library->asset.clips[clip];
    std::size_t needed = 0;
    for (const Channel& channel : c.channels()) needed += std::size_t(channel.track.components());
    if (!values || capacity < needed) {
      return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, "values holds ", capacity, " floats; clip '",
                  c.name(), "' has ", needed);
    }
    // What `inbetween sample` does: the time mapped by the loop mode, each track sampled in
    // double precision, then rounded to float.
    const double clip_time = map_time(time_s, c.start_time(), c.duration(), *mode);
    std::vector<double> value;
    float* out = values;
    for (const Channel& channel : c.channels()) {
      value.resize(std::size_t(channel.track.components()));
      reference::sample_track(channel.track, clip_time, value);
      for (const double v : value) *out++ = static_cast<float>(v);
    }
    return INBETWEEN_OK;
  });
}

inbetween_status inbetween_instance_create(const inbetween_library* library, uint32_t clip,
                                           inbetween_loop_mode loop, inbetween_instance** out) {
  return guarded([&]() -> inbetween_status {
    if (inbetween_status s = check_clip(library, clip)) return s;
    Result<LoopMode> mode = to_loop_mode(loop);
    if (!mode) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, mode.error().message);
    if (!out) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "out is NULL");
    const batch::CompiledClip& compiled = *library->compiled[clip];
    auto instance = std::make_unique<inbetween_instance>();
    instance->library = library;
    instance->clip = clip;
    instance->loop = *mode;
    instance->context.prepare(compiled);
    instance->local.resize(compiled.joint_count());
    instance->floats.resize(compiled.float_count());
    *out = instance.release();
    return INBETWEEN_OK;
  });
}

void inbetween_instance_destroy(inbetween_instance* instance) { delete instance; }

inbetween_status inbetween_sample(inbetween_instance* const* instances, const double* times_s,
                                  size_t count, inbetween_transform* transforms, size_t stride,
                                  size_t transform_capacity, float* floats, size_t float_stride,
                                  size_t float_capacity) {
  return guarded([&]() -> inbetween_status {
    if (count == 0) return INBETWEEN_OK;
    if (!instances || !times_s || !transforms) {
      return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "instances, times_s or transforms is NULL");
    }
    // Every argument is checked before anything is written, so a bad call changes nothing.
    if (stride == 0 || (count - 1) > (transform_capacity - 1) / stride) {
      return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, count, " instances of stride ", stride,
                  " do not fit in ", transform_capacity, " transforms");
    }
    if (floats && (float_stride == 0 || (count - 1) > (float_capacity - 1) / float_stride)) {
      return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, count, " instances of float stride ",
                  float_stride, " do not fit in ", float_capacity, " floats");
    }
    for (std::size_t k = 0; k < count; ++k) {
      const inbetween_instance* instance = instances[k];
      if (!instance) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "instance ", k, " is NULL");
      if (instance->local.size() > stride) {
        return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, "instance ", k, " has ",
                    instance->local.size(), " joints, more than the stride ", stride);
      }
      if (floats && instance->floats.size() > float_stride) {
        return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, "instance ", k, " has ",
                    instance->floats.size(), " floats, more than the float stride ", float_stride);
      }
      if (!std::isfinite(times_s[k])) {
        return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "time ", times_s[k], " of instance ", k,
                    " is not finite");
      }
    }
    std::array<batch::SampleInstance, kChunk> chunk;
    auto fill = [&](std::size_t first, std::size_t n) {
      for (std::size_t i = 0; i < n; ++i) {
        inbetween_instance& instance = *instances[first + i];
        chunk[i] = batch::SampleInstance{instance.library->compiled[instance.clip].get(),
                                         &instance.context,
                                         times_s[first + i],
                                         instance.loop,
                                         instance.local,
                                         instance.floats};
      }
      // Outputs::kKept: an instance's `local` is its own and only the sampler writes it (the
      // caller gets a copy), so the fields no channel animates are written on its first call only.
      return batch::SampleJob{std::span<const batch::SampleInstance>(chunk.data(), n),
                              batch::RotationBlend::kSlerp, batch::Outputs::kKept};
    };
    // The evaluator's own check (contexts fit their clips) on every chunk before any runs, so
    // that a refused call has written nothing.
    for (std::size_t first = 0; first < count; first += kChunk) {
      if (Status valid = fill(first, std::min(kChunk, count - first)).validate(); !valid) {
        return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, valid.error().message);
      }
    }
    for (std::size_t first = 0; first < count; first += kChunk) {
      const std::size_t n = std::min(kChunk, count - first);
      fill(first, n).run();
      for (std::size_t i = 0; i < n; ++i) {
        const inbetween_instance& instance = *instances[first + i];
        std::memcpy(transforms + (first + i) * stride, instance.local.data(),
                    instance.local.size() * sizeof(Transform));
        if (floats && !instance.floats.empty()) {
          std::memcpy(floats + (first + i) * float_stride, instance.floats.data(),
                      instance.floats.size() * sizeof(float));
        }
      }
    }
    return INBETWEEN_OK;
  });
}

}  // extern "C"
