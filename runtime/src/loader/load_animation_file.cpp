#include "inbetween/loader/load_animation_file.h"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>

#include "inbetween/gltf_events.h"

namespace inbetween::loader {

namespace {

constexpr std::uintmax_t kMaxSidecarBytes = 1 << 20;

// Adds the events of path's sidecar (FILE-STEM.events.json beside it), when there is one, to the
// asset's clips.
Status add_sidecar_events(const std::filesystem::path& path, Asset& asset) {
  const std::filesystem::path sidecar =
      path.parent_path() / (path.stem().string() + ".events.json");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(sidecar, ec)) return {};
  const std::uintmax_t size = std::filesystem::file_size(sidecar, ec);
  if (ec) return make_error(sidecar.string(), ": ", ec.message());
  if (size > kMaxSidecarBytes) {
    return make_error(sidecar.string(), ": ", size, " bytes, more than an events file's 1 MiB");
  }
  std::ifstream in(sidecar, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) return make_error(sidecar.string(), ": cannot be read");
  Result<std::vector<gltf::AnimationEvents>> parsed = gltf::parse_events_sidecar(text.str());
  if (!parsed) return make_error(sidecar.string(), ": ", parsed.error().message);
  asset.events.resize(asset.clips.size());
  for (gltf::AnimationEvents& named : *parsed) {
    std::size_t clip = 0;
    while (clip < asset.clips.size() && asset.clips[clip].name() != named.animation) ++clip;
    if (clip == asset.clips.size()) {
      return make_error(sidecar.string(), ": ", asset.name, " has no animation '",
                        named.animation, "'");
    }
    // Checked on their own first, so that an error counts the sidecar's entries.
    Result<std::vector<ClipEvent>> checked =
        make_clip_events(std::move(named.events), asset.clips[clip]);
    if (!checked) {
      return make_error(sidecar.string(), ": animation '", named.animation, "': ",
                        checked.error().message);
    }
    checked->insert(checked->begin(), asset.events[clip].begin(), asset.events[clip].end());
    checked = make_clip_events(std::move(*checked), asset.clips[clip]);
    if (!checked) return make_error(sidecar.string(), ": ", checked.error().message);
    asset.events[clip] = std::move(*checked);
  }
  return {};
}

}  // namespace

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
  Result<Asset> asset = format_of(path) == FileFormat::kBvh ? bvh::load_file(path, options.bvh)
                                                           : gltf::load_file(path, options.gltf);
  if (!asset) return asset;
  if (Status events = add_sidecar_events(path, *asset); !events) return events.error();
  return asset;
}

}  // namespace inbetween::loader
