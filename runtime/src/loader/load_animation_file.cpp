#include "inbetween/loader/load_animation_file.h"

#include <algorithm>
#include <string>

namespace inbetween::loader {

FileFormat format_of(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return char(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c); });
  if (ext == ".gltf" || ext == ".glb") return FileFormat::kGltf;
  if (ext == ".bvh") return FileFormat::kBvh;
  return FileFormat::kUnknown;
}

bool is_animation_file(const std::filesystem::path& path) {
  return format_of(path) != FileFormat::kUnknown;
}

Result<Asset> load_animation_file(const std::filesystem::path& path, const LoadOptions& options) {
  if (format_of(path) == FileFormat::kBvh) return bvh::load_file(path, options.bvh);
  return gltf::load_file(path, options.gltf);
}

}  // namespace inbetween::loader
