// glTF 2.0 export of an Asset (a skeleton and its clips), and optionally of a SkinnedMesh bound to
// its skeleton, with tinygltf's writer.
//
// What is written:
// - One node per joint, in joint order (node i is joint i), with its name, its children and its
//   rest transform as translation / rotation / scale; one scene whose root nodes are the
//   skeleton's roots. Without a mesh there is no skin: the importer takes the node list itself as
//   the skeleton.
// - With a SkinnedMesh (skinned_mesh.h): after the joints' nodes, one more node, named after the
//   mesh, a scene root with no transform (glTF ignores a skinned mesh node's transform and its
//   parents'), holding the mesh and the skin. The mesh has one triangle primitive: POSITION (with
//   min and max), NORMAL when the mesh has normals, JOINTS_0 (unsigned bytes for skeletons of up
//   to 256 joints, else unsigned shorts; a slot of weight 0 is written as joint 0), WEIGHTS_0
//   (float), 16-bit indices (32-bit from 65,535 vertices on), and one material: the mesh's base
//   colour, metallic 0, roughness 0.8. The skin's joints are every joint node in joint order (so
//   JOINTS_0 values are joint indices), its skeleton the root joint when there is exactly one, and
//   its inverse bind matrices the mesh's. glTF's importer (gltf_import.h) takes every node as a
//   joint, so that file imports as the same joints and clips followed by the mesh node as one
//   more, unanimated, joint.
// - One animation per clip, named after the clip, one sampler per channel. Key times and values
//   are written as float32 exactly as the tracks store them, so import gives back the same
//   floats bit for bit. Interpolation maps as follows:
//     kStep → STEP, kLinear → LINEAR (SLERP for rotations, as glTF defines LINEAR),
//     kCubic → CUBICSPLINE ([in-tangent, value, out-tangent] per key, tangents per second: the
//              Track convention is glTF's), kNlerp → LINEAR (glTF has no normalised lerp; the
//              closest core mode is SLERP, which follows the same path at constant speed, so an
//              nlerp track comes back as a SLERP track with the same keys).
//   A cubic track with a single key is written as LINEAR: it is constant either way, and glTF
//   asks for at least two keys in a CUBICSPLINE sampler.
// - Morph weight channels target the "weights" path. glTF requires the animated node to have a
//   mesh with that many morph targets, so each such joint gets a minimal placeholder mesh: one
//   degenerate triangle at the origin with N zero-displacement morph targets and default weights
//   of zero. It draws nothing and changes no pose; it exists for validity only.
// - Animation input accessors carry min and max, as the spec requires (so do the placeholder
//   mesh's POSITION accessors).
//
// What is refused (an error that names the clip, channel and target): named float property
// channels (TargetPath::kProperty), which core glTF 2.0 cannot express (they would need the
// KHR_animation_pointer extension, which this exporter does not write); a clip with no channels
// (a glTF animation needs at least one); key times before 0 (glTF times start at 0 or later, and
// shifting them would move the clip on its time line); joints whose morph weight channels
// disagree on the number of targets; rest rotations that are not unit quaternions; and a mesh that
// breaks a rule of SkinnedMesh (the error names the mesh, the vertex, index or joint, and the
// rule).
#pragma once

#include <filesystem>
#include <string>

#include "inbetween/asset.h"
#include "inbetween/result.h"
#include "inbetween/skinned_mesh.h"

namespace inbetween::gltf {

enum class FileFormat {
  kGlb,   // binary glTF: a JSON chunk and a BIN chunk in one file
  kGltf,  // JSON glTF with the buffer embedded as a base64 data URI
};

// The format a path asks for by its extension: ".glb" → kGlb, ".gltf" → kGltf (case-insensitive);
// any other extension is an error.
Result<FileFormat> format_from_path(const std::filesystem::path& path);

// The asset, and mesh when not null, as the bytes of a .glb or .gltf file (see the top of this
// file for what is written). mesh is read during the call only.
Result<std::string> write_to_string(const Asset& asset, FileFormat format,
                                    const SkinnedMesh* mesh = nullptr);

// Writes the asset, and mesh when not null, to path, in the format its extension names. The parent
// directory must exist. The file is written next to its destination under a temporary name and
// renamed into place, so a reader never sees half a file; on failure no file is left behind.
Status save_file(const std::filesystem::path& path, const Asset& asset,
                 const SkinnedMesh* mesh = nullptr);

}  // namespace inbetween::gltf
