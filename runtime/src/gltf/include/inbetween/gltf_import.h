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

  // External resources (buffer files) must lie inside the folder of the glTF that names them,
  // after percent-decoding, resolving ".." and following symlinks; any other uri is refused with
  // an error naming it, so that a library file cannot make the server read another file of the
  // host and stream it to every client. true lets a trusted library name any file the process can
  // read. data: URIs and the GLB BIN chunk are not external and always allowed.
  bool allow_external_resources = false;

  // What one file may cost. Each limit is refused with an error naming the limit, the place in the
  // file and the figure it would have taken; the defaults are far above any real asset.
  //
  // Joints: every glTF node is a joint, sampled and sent in every frame of every subscription.
  std::size_t max_joints = 4096;
  // Floats a clip's pose carries per frame (morph weights, one per target of each weights channel).
  std::size_t max_floats_per_frame = 4096;
  // Bytes of the names a clip's description carries (every joint name, and a "JOINT/weights/K"
  // name per morph weight), which the server sends whole in each Subscribed message; the rest of
  // that message is about 60 bytes per joint.
  std::uint64_t max_name_bytes = std::uint64_t{1} << 20;
  // Floats decoded from accessors over the whole file (key times, values and tangents, counted
  // once per channel that reads them) per byte of input (the .glb, or the .gltf and its external
  // buffers), with a floor of min_float_budget. Accessors without a bufferView (all zeros), sparse
  // accessors and accessors shared by many channels decode to more floats than the file holds
  // bytes; this bounds that amplification (a 488-byte file once made 16.7 million weights).
  std::uint64_t max_floats_per_input_byte = 16;
  std::uint64_t min_float_budget = std::uint64_t{1} << 20;
  // Key times must lie in [−max_abs_key_time_s, max_abs_key_time_s] seconds (1e6 s is 11.6
  // days), so that a clip's start, end and duration are finite and exact enough in float.
  double max_abs_key_time_s = 1e6;
};

// Loads a .gltf (with embedded data URIs or external buffer files, looked up next to it and, unless
// options.allow_external_resources, only inside its folder) or a .glb.
// The format is chosen by the ".glb" extension or by the GLB magic at the start of the file.
// Messages start with the file name ("Fox.glb: …").
Result<Asset> load_file(const std::filesystem::path& path, const ImportOptions& options = {});

// Loads a glTF held in memory. bytes are read only during the call (not retained). name is the
// asset name and the prefix of every message. binary selects GLB (true) or JSON text (false).
// External buffer files are looked up in base_dir (relative to the working directory when empty),
// and must lie inside it unless options.allow_external_resources.
Result<Asset> load_memory(std::span<const std::uint8_t> bytes, std::string name, bool binary,
                          const std::filesystem::path& base_dir = {},
                          const ImportOptions& options = {});

}  // namespace inbetween::gltf
