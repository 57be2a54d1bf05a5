// Event lists in JSON, [{"time": T, "name": N}, …]: what a glTF animation's extras.events holds
// and what an events sidecar file maps animation names to (gltf_events.h). Private to the module.
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "inbetween/clip_events.h"
#include "inbetween/result.h"

namespace inbetween::gltf::detail {

// Errors name the entry: "event 2: 'time' must be a finite number".
Result<std::vector<ClipEvent>> events_from_json(const nlohmann::json& list);

}  // namespace inbetween::gltf::detail
