// BVH (Biovision Hierarchy) motion-capture import: a .bvh file becomes an Asset with the same
// shape a glTF import has, so everything that plays glTF clips plays motion capture too.
//
// What the Asset holds:
// - name: the file's stem ("02_01" for 02_01.bvh).
// - skeleton: every ROOT and JOINT in file order (so parents come before their children); End
//   Sites are not joints (they carry no channel, only the length of the last bone). Rest pose:
//   translation = OFFSET × scale, identity rotation, unit scale. Several ROOTs give several
//   roots.
// - clips: one clip, named like the asset (the file stem). Per joint, in joint order:
//   - a translation track when the joint has position channels. The channels replace the OFFSET
//     (a missing axis keeps the OFFSET's component): files that animate every joint, such as the
//     Bandai Namco dataset, repeat each bone's OFFSET in its position channels, so adding the two
//     would double every bone. For the usual root with OFFSET 0 0 0 both readings agree.
//   - a rotation track when the joint has rotation channels: the channels compose in the order
//     the file lists them, "Zrotation Yrotation Xrotation" being R = Rz · Ry · Rx (EulerOrder
//     kZYX), each joint in its own order; angles are degrees in the file.
//   Frame i is a kLinear key (SLERP for rotations) at i × Frame Time seconds. This is how
//   three.js's BVHLoader reads a file too (tests/bvh compares against its output).
// - warnings: non-fatal problems (lines after the declared frames, which are ignored).
//
// Accepted text: LF or CRLF line ends (mixed too), spaces and tabs anywhere, "{" on its own line
// or ending the ROOT/JOINT line, joint names with spaces, keywords in any case, channel lists of
// one to six distinct channels in any order, numbers in any form std::from_chars reads plus a
// leading '+' (".0083333", "-1e-05").
//
// Every broken file gives an Error whose message starts with the file name and the line
// ("02_01.bvh line 190: frame 3 has 95 values, the hierarchy has 96 channels"): wrong value
// counts, a missing Frames or Frame Time, numbers that are not finite numbers, a truncated
// HIERARCHY or MOTION, unknown or repeated channels, unbalanced braces. No input makes the
// importer crash, hang or throw, and what it may cost is bounded by ImportOptions.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "inbetween/asset.h"
#include "inbetween/result.h"

namespace inbetween::bvh {

struct ImportOptions {
  // Multiplies every OFFSET and position channel (and nothing else): 0.01 turns the Bandai Namco
  // centimetres into metres, 0.056444 turns CMU's length unit into metres. Finite and > 0.
  float scale = 1.0f;
  // Largest file accepted, in bytes; the whole file is read into memory first.
  std::uint64_t max_file_bytes = std::uint64_t{256} << 20;
  // Most ROOT and JOINT entries accepted.
  std::size_t max_joints = 4096;
  // Most values (frames × channels) accepted in MOTION. The clip costs at most 20 bytes per value
  // (a one-channel rotation: four floats per key plus the key time), so the default bounds an
  // import at about 340 MB however the file is shaped. 1 << 24 is 24 minutes of a 96-channel
  // CMU skeleton at 120 Hz.
  std::uint64_t max_motion_values = std::uint64_t{1} << 24;
};

// Loads a .bvh file. Messages start with the file name ("02_01.bvh line 12: …").
Result<Asset> load_file(const std::filesystem::path& path, const ImportOptions& options = {});

// Loads BVH text held in memory (read only during the call). name is the asset and clip name and
// the prefix of every message.
Result<Asset> load_memory(std::string_view text, std::string name,
                          const ImportOptions& options = {});

}  // namespace inbetween::bvh
