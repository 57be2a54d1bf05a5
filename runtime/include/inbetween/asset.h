// An asset: what one source file (or the built-in demo) provides — a skeleton and the clips that
// animate it. Clip channels index the skeleton's joints.
#pragma once

#include <string>
#include <vector>

#include "inbetween/clip.h"
#include "inbetween/skeleton.h"

namespace inbetween {

struct Asset {
  // For a file: its stem ("Fox" for Fox.glb); for the demo: "DemoRig".
  std::string name;
  Skeleton skeleton;
  // In source order. A clip's name is the animation's name, or its index ("0") when unnamed.
  std::vector<Clip> clips;
  // Non-fatal problems found while loading (for example normalised rotation keys), for the
  // caller to log.
  std::vector<std::string> warnings;
};

}  // namespace inbetween
