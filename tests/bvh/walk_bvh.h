// A BVH file small enough to check by hand, shared by the BVH tests that need a file on disk.
#pragma once

#include <string_view>

namespace inbetween {

// One root with positions and a Z rotation, two frames a second apart.
inline constexpr std::string_view kWalk =
    "HIERARCHY\n"
    "ROOT Hips\n"
    "{\n"
    "  OFFSET 0 1 0\n"
    "  CHANNELS 4 Xposition Yposition Zposition Zrotation\n"
    "  End Site\n"
    "  {\n"
    "    OFFSET 0 1 0\n"
    "  }\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 1\n"
    "1 2 3 0\n"
    "3 2 1 90\n";

}  // namespace inbetween
