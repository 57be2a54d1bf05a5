// Loading an animation file of any supported format into an Asset: .gltf and .glb through the
// glTF importer, .bvh through the BVH importer. The one place that maps a file to its importer,
// used by `inbetween sample` and the server's clip library alike. An events sidecar beside the
// file (FILE-STEM.events.json, see inbetween/gltf_events.h) adds events to its clips.
#pragma once

#include <filesystem>

#include "inbetween/asset.h"
#include "inbetween/bvh/bvh_import.h"
#include "inbetween/gltf_import.h"
#include "inbetween/result.h"

namespace inbetween::loader {

enum class FileFormat { kGltf, kBvh, kUnknown };

// By extension, in any case: ".gltf" and ".glb" are kGltf, ".bvh" kBvh, anything else kUnknown.
FileFormat format_of(const std::filesystem::path& path);

// True for every extension a library directory scan picks up (.gltf, .glb, .bvh, any case).
bool is_animation_file(const std::filesystem::path& path);

// Each importer's options; a load uses the one of the file's format.
struct LoadOptions {
  gltf::ImportOptions gltf;
  bvh::ImportOptions bvh;
};

// Loads path with the importer of its format. A file of unknown extension is read as glTF (which
// also recognises a GLB by its magic), as before BVH support, so a ".bin"-named GLB still loads.
// Messages start with the file name, as each importer's do.
Result<Asset> load_animation_file(const std::filesystem::path& path,
                                  const LoadOptions& options = {});

}  // namespace inbetween::loader
