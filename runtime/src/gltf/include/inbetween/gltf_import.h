// glTF 2.0 import: a .gltf or .glb file becomes an Asset whose skeleton is the file's node list
// and whose clips are its animations.
//
// What the Asset holds:
// - name: the file's stem ("Fox" for Fox.glb).
// - skeleton: every glTF node, in glTF order, so joint j is node j. Names are the node names
//   ("node_INDEX" for an unnamed node), parents come from the nodes' children lists, and the rest
//   pose is the node's TRS (a node given as a matrix is decomposed into TRS; a matrix with shear or
//   a projective row is refused).
// - clips: one per animation, in file order, named by the animation's name or, when it has none,
//   by its index ("0", "1", …). Channels keep the file's channel order. STEP becomes kStep,
//   LINEAR becomes kLinear (SLERP for rotations), CUBICSPLINE becomes Hermite keys with the file's
//   tangents (glTF tangents are per second, as in Track). Weights channels have one float per
//   morph target.
// - warnings: non-fatal problems (skipped channels such as KHR_animation_pointer ones, normalised
//   rotation keys, trailing bytes), each naming the file and the place.
//
// Every broken, truncated or unsupported file gives an Error whose message names the file, what is
// wrong and where ("Fox.glb: animation 2 'Run' channel 5: sampler 5 input accessor 12 has 30 keys
// but output accessor 13 has 29 values"). No input, however malformed, makes the importer crash,
// read out of bounds or throw.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>

#include "inbetween/asset.h"
#include "inbetween/result.h"
#include "inbetween/track.h"

namespace inbetween::gltf {

struct ImportOptions {
  // What to do with a rotation key (animation or node rest rotation) whose norm is off by more
  // than kQuatUnitTolerance: normalise it with a warning (the default) or refuse the file.
  NonUnitQuatPolicy non_unit_quat = NonUnitQuatPolicy::kNormalizeWithWarning;
  // Largest input accepted, in bytes: the .glb, or the .gltf and each external buffer it names.
  // Everything is read into memory, so this bounds the memory a hostile file can make us use.
  std::uint64_t max_file_bytes = std::uint64_t{1} << 30;
};

// Loads a .gltf (with embedded data URIs or external buffer files, looked up next to it) or a .glb.
// The format is chosen by the ".glb" extension or by the GLB magic at the start of the file.
// Messages start with the file name ("Fox.glb: …").
Result<Asset> load_file(const std::filesystem::path& path, const ImportOptions& options = {});

// Loads a glTF held in memory. bytes are read only during the call (not retained). name is the
// asset name and the prefix of every message. binary selects GLB (true) or JSON text (false).
// External buffer files are looked up in base_dir (relative to the working directory when empty).
Result<Asset> load_memory(std::span<const std::uint8_t> bytes, std::string name, bool binary,
                          const std::filesystem::path& base_dir = {},
                          const ImportOptions& options = {});

}  // namespace inbetween::gltf
