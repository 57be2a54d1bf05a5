// The rest-pose fields that no channel animates, for runs outside the kernels' own (a pool's
// instance split across threads). Runtime code, kept out of the offline builder
// (compiled_clip.cpp).
#include <cstring>

#include "layout.h"

namespace inbetween::batch::detail {

void copy_rest_exact(const ClipLayout& layout, float* local) {
  for (const RestRun& run : layout.rest) {
    std::memcpy(local + run.offset, run.values, sizeof(float) * std::size_t(run.count));
  }
}

}  // namespace inbetween::batch::detail
