// Compositions written as JSON, as `inbetween sample --composition` and `inbetween client watch
// --composition` read them:
//   {"layers": [{"animation": "Walk", "weight": 0.7},
//               {"animation": "Run", "weight": 0.3, "time_offset": 0.1, "rate": 1.0,
//                "loop": "loop"},
//               {"animation": "Survey", "mode": "additive", "weight": 0.5,
//                "mask": {"root": "b_Neck_04"}}]}
// Per layer: "animation" (a name or index, required), "weight" (default 1), "time_offset" (s,
// default 0), "rate" (default 1), "loop" ("clamp" | "loop" | "pingpong", default the caller's),
// "mode" ("override" | "additive", default override), "mask" ({"root": JOINT} or {"joints":
// {JOINT: WEIGHT, …}}), "reference_time" (s, additive layers), "fade" ({"start": S, "duration":
// D, "from": W0, "to": W1, "curve": "linear" | "smoothstep"}). An unknown key is an error (a
// misspelt "wieght" would otherwise be silently ignored).
#pragma once

#include <filesystem>
#include <string_view>
#include <vector>

#include "inbetween/blend/composition.h"
#include "inbetween/clip.h"
#include "inbetween/result.h"

namespace inbetween::blend {

// Parses the text; errors name the layer (1-based) and key. Names are resolved later (resolve).
Result<std::vector<LayerSpec>> parse_composition_json(std::string_view text, LoopMode default_loop);

// Reads and parses a file of at most 1 MiB; errors name the file.
Result<std::vector<LayerSpec>> read_composition_file(const std::filesystem::path& path,
                                                     LoopMode default_loop);

}  // namespace inbetween::blend
