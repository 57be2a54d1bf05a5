// Events sidecar files: FILE-STEM.events.json beside an animation file (any format) names events
// for its animations, as {"ANIMATION": [{"time": T, "name": N}, …], …} (time in seconds on the
// clip's time line). A glTF animation can also carry its own in extras.events, same list shape;
// the glTF importer reads those.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "inbetween/clip_events.h"
#include "inbetween/result.h"

namespace inbetween::gltf {

struct AnimationEvents {
  std::string animation;
  std::vector<ClipEvent> events;  // as written (unsorted, unchecked against the clip)
};

// Parses a sidecar's text; errors name the animation and event.
Result<std::vector<AnimationEvents>> parse_events_sidecar(std::string_view text);

}  // namespace inbetween::gltf
