#include "inbetween/batch/simd_target.h"

#include <array>
#include <atomic>
#include <cstdlib>

#include "layout.h"

namespace inbetween::batch {

namespace {

constexpr std::array<SimdTarget, 5> kBestFirst = {SimdTarget::kAvx512, SimdTarget::kAvx2,
                                                  SimdTarget::kSse4, SimdTarget::kNeon,
                                                  SimdTarget::kScalar};

SimdTarget default_target();

// The active target and its kernels, set at first use and by force_simd_target().
struct Active {
  Active() : target(default_target()) { kernels.store(detail::kernels_for(target.load())); }
  std::atomic<SimdTarget> target;
  std::atomic<const detail::KernelTable*> kernels{nullptr};
};

SimdTarget default_target() {
  if (const char* name = std::getenv("INBETWEEN_SIMD_TARGET"); name != nullptr && *name) {
    // An unknown or unavailable name falls back to the best target rather than failing: the
    // variable is a tuning knob, and active_simd_target() tells what was chosen.
    if (Result<SimdTarget> forced = parse_simd_target(name);
        forced && detail::kernels_for(*forced) != nullptr) {
      return *forced;
    }
  }
  for (SimdTarget t : kBestFirst) {
    if (detail::kernels_for(t) != nullptr) return t;
  }
  return SimdTarget::kScalar;
}

Active& active() {
  static Active instance;
  return instance;
}

}  // namespace

const char* to_string(SimdTarget target) {
  switch (target) {
    case SimdTarget::kScalar:
      return "scalar";
    case SimdTarget::kSse4:
      return "sse4";
    case SimdTarget::kAvx2:
      return "avx2";
    case SimdTarget::kAvx512:
      return "avx512";
    case SimdTarget::kNeon:
      return "neon";
  }
  return "?";
}

Result<SimdTarget> parse_simd_target(std::string_view text) {
  for (SimdTarget t : kBestFirst) {
    if (text == to_string(t)) return t;
  }
  return make_error("unknown SIMD target '", text,
                    "' (expected scalar, sse4, avx2, avx512 or neon)");
}

std::vector<SimdTarget> available_simd_targets() {
  std::vector<SimdTarget> targets;
  for (SimdTarget t : kBestFirst) {
    if (detail::kernels_for(t) != nullptr) targets.push_back(t);
  }
  return targets;
}

SimdTarget active_simd_target() { return active().target.load(std::memory_order_relaxed); }

Status force_simd_target(SimdTarget target) {
  const detail::KernelTable* kernels = detail::kernels_for(target);
  if (kernels == nullptr) {
    return make_error("SIMD target ", to_string(target),
                      " is not available on this machine or not compiled in");
  }
  active().kernels.store(kernels, std::memory_order_release);
  active().target.store(target, std::memory_order_relaxed);
  return {};
}

void reset_simd_target() {
  const SimdTarget t = default_target();
  active().kernels.store(detail::kernels_for(t), std::memory_order_release);
  active().target.store(t, std::memory_order_relaxed);
}

namespace detail {

const KernelTable& active_kernels() { return *active().kernels.load(std::memory_order_acquire); }

}  // namespace detail

}  // namespace inbetween::batch
