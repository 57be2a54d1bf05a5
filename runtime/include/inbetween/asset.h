// An asset: what one source file (or the built-in demo) provides — a skeleton and the clips that
// animate it. Clip channels index the skeleton's joints.
#pragma once

#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "inbetween/clip.h"
#include "inbetween/clip_events.h"
#include "inbetween/result.h"
#include "inbetween/skeleton.h"

namespace inbetween {

struct Asset {
  // For a file: its stem ("Fox" for Fox.glb); for the demo: "DemoRig".
  std::string name;
  Skeleton skeleton;
  // In source order. A clip's name is the animation's name, or its index ("0") when unnamed.
  std::vector<Clip> clips;
  // events[i]: clips[i]'s events, sorted by time (make_clip_events). Shorter than clips when the
  // last clips have none; see events_of().
  std::vector<std::vector<ClipEvent>> events;
  // Non-fatal problems found while loading (for example normalised rotation keys), for the
  // caller to log.
  std::vector<std::string> warnings;
};

// The clip a selector names: a clip name first, then an index ("0", "1", …). The error names the
// asset and lists its clips.
Result<std::size_t> find_clip(const Asset& asset, std::string_view selector);

// The events of asset.clips[clip] (empty when it has none).
inline std::span<const ClipEvent> events_of(const Asset& asset, std::size_t clip) {
  return clip < asset.events.size() ? std::span<const ClipEvent>(asset.events[clip])
                                    : std::span<const ClipEvent>();
}

}  // namespace inbetween
