#include "inbetween/server/clip_library.h"

#include <algorithm>
#include <cassert>
#include <set>
#include <system_error>

#include "inbetween/demo_rig.h"
#include "inbetween/loader/load_animation_file.h"
#include "inbetween/root_motion.h"

namespace inbetween::server {

namespace fs = std::filesystem;

namespace {

std::vector<std::string> float_names_of(const Clip& clip, const Skeleton& skeleton) {
  std::vector<std::string> names(clip.float_count());
  for (const Channel& channel : clip.channels()) {
    if (channel.float_offset < 0) continue;
    const std::string& joint = skeleton.joint_names()[channel.target.joint];
    if (channel.target.path == TargetPath::kProperty) {
      names[channel.float_offset] = channel.target.property;
      continue;
    }
    for (int k = 0; k < channel.track.components(); ++k) {
      names[channel.float_offset + k] = joint + "/weights/" + std::to_string(k);
    }
  }
  return names;
}

}  // namespace

Result<FileStamp> stamp_of(const fs::path& path) {
  std::error_code ec;
  FileStamp stamp;
  stamp.modified = fs::last_write_time(path, ec);
  if (!ec) stamp.size = fs::file_size(path, ec);
  if (ec) return make_error(path.string(), ": ", ec.message());
  return stamp;
}

Result<std::shared_ptr<const LibraryFile>> build_library_file(Asset asset, fs::path path,
                                                              FileStamp stamp) {
  auto file = std::make_shared<LibraryFile>();
  file->path = path.empty() ? fs::path("<builtin>") / asset.name : std::move(path);
  file->stamp = stamp;
  file->warnings = std::move(asset.warnings);
  auto rig = std::make_shared<const Skeleton>(std::move(asset.skeleton));
  std::set<std::string, std::less<>> seen;
  for (std::size_t i = 0; i < asset.clips.size(); ++i) {
    const Clip& clip = asset.clips[i];
    std::string name = asset.name + "/" + clip.name();
    if (!seen.insert(name).second) {
      file->warnings.push_back("animation " + std::to_string(i) + " repeats the name '" +
                               clip.name() + "'; only the first is served");
      continue;
    }
    Result<std::shared_ptr<const PreparedClip>> prepared = prepare_clip(clip, *rig);
    if (!prepared) {
      return make_error("clip '", name, "' cannot be compiled: ", prepared.error().message);
    }
    auto entry = std::make_shared<LibraryClip>();
    entry->name = std::move(name);
    entry->rig = rig;
    entry->timeline = {clip.start_time(), clip.end_time(), clip.float_count()};
    entry->prepared = std::move(*prepared);
    entry->float_names = float_names_of(clip, *rig);
    entry->compact = compact_scheme_of(*entry->prepared, *rig);
    const std::span<const ClipEvent> events = events_of(asset, i);
    entry->events.assign(events.begin(), events.end());
    if (Result<std::int32_t> root = motion_root(clip, *rig); root) entry->motion_root = *root;
    file->clips.push_back(std::move(entry));
  }
  return std::shared_ptr<const LibraryFile>(std::move(file));
}

Result<std::shared_ptr<const LibraryFile>> load_library_file(const fs::path& path,
                                                             FileStamp* stamp_read,
                                                             const loader::LoadOptions& options) {
  Result<FileStamp> stamp = stamp_of(path);
  if (!stamp) return stamp.error();
  if (stamp_read != nullptr) *stamp_read = *stamp;
  // The importer's messages start with the file name already.
  Result<Asset> asset = loader::load_animation_file(path, options);
  if (!asset) return asset.error();
  Result<std::shared_ptr<const LibraryFile>> file =
      build_library_file(std::move(*asset), path, *stamp);
  if (!file) return make_error(path.string(), ": ", file.error().message);
  return file;
}

ClipLibrary ClipLibrary::demo() {
  ClipLibrary library;
  Result<std::shared_ptr<const LibraryFile>> file =
      build_library_file(demo::make_demo_asset(), fs::path(), FileStamp{});
  // The demo is built by the project itself: a failure is a bug.
  assert(file.ok());
  std::vector<std::string> problems;
  (void)library.replace(std::move(*file), problems);
  assert(problems.empty());
  return library;
}

ClipLibrary ClipLibrary::load(std::vector<fs::path> sources, std::vector<std::string>& problems,
                              const loader::LoadOptions& options) {
  ClipLibrary library;
  library.sources_ = std::move(sources);
  library.load_options_ = options;
  for (const fs::path& source : library.sources_) {
    std::error_code ec;
    if (!fs::exists(source, ec))
      problems.push_back(source.string() + ": no such file or directory");
  }
  for (const fs::path& path : library.files_of_sources(&problems)) {
    FileStamp stamp;
    Result<std::shared_ptr<const LibraryFile>> file =
        load_library_file(path, &stamp, library.load_options_);
    if (!file) {
      problems.push_back(file.error().message);
      library.note_failure(path, stamp);
      continue;
    }
    for (const std::string& warning : (*file)->warnings) {
      problems.push_back(path.string() + ": " + warning);
    }
    (void)library.replace(std::move(*file), problems);
  }
  return library;
}

std::vector<fs::path> ClipLibrary::files_of_sources(std::vector<std::string>* problems) const {
  std::vector<fs::path> files;
  for (const fs::path& source : sources_) {
    std::error_code ec;
    if (fs::is_directory(source, ec)) {
      // Model collections nest (Model/Model.glb, Model/glTF-Binary/Model.glb): look at every
      // level. Directory symlinks are not followed, so a link cannot make the walk loop.
      std::vector<fs::path> in_dir;
      for (fs::recursive_directory_iterator it(
               source, fs::directory_options::skip_permission_denied, ec),
           end;
           !ec && it != end; it.increment(ec)) {
        if (it->is_regular_file(ec) && loader::is_animation_file(it->path())) {
          in_dir.push_back(it->path());
        }
      }
      if (in_dir.empty() && problems != nullptr) {
        problems->push_back("no .gltf/.glb/.bvh file under " + source.string());
      }
      std::sort(in_dir.begin(), in_dir.end());
      files.insert(files.end(), in_dir.begin(), in_dir.end());
    } else if (fs::exists(source, ec)) {
      files.push_back(source);
    }
  }
  return files;
}

std::vector<std::string> ClipLibrary::replace(std::shared_ptr<const LibraryFile> file,
                                              std::vector<std::string>& problems) {
  std::vector<std::string> changed;
  const fs::path& path = file->path;
  // Retire this file's previous clips; the ones the new version still has are re-added below.
  std::set<std::string, std::less<>> previous;
  if (auto it = files_.find(path); it != files_.end()) {
    for (const auto& clip : it->second->clips) {
      auto owner = owners_.find(clip->name);
      if (owner != owners_.end() && owner->second == path) {
        previous.insert(clip->name);
        clips_.erase(clip->name);
        owners_.erase(owner);
      }
    }
  }
  auto kept = std::make_shared<LibraryFile>(*file);
  kept->clips.clear();
  for (const auto& clip : file->clips) {
    if (auto owner = owners_.find(clip->name); owner != owners_.end()) {
      problems.push_back(path.string() + ": clip '" + clip->name + "' is already served by " +
                         owner->second.string() + "; skipped");
      continue;
    }
    clips_.emplace(clip->name, clip);
    owners_.emplace(clip->name, path);
    kept->clips.push_back(clip);
    if (previous.count(clip->name)) changed.push_back(clip->name);
    previous.erase(clip->name);
  }
  // Clips the new version no longer has.
  changed.insert(changed.end(), previous.begin(), previous.end());
  failed_.erase(path);
  files_[path] = std::move(kept);
  return changed;
}

std::shared_ptr<const LibraryClip> ClipLibrary::find(std::string_view name) const {
  auto it = clips_.find(name);
  return it == clips_.end() ? nullptr : it->second;
}

std::shared_ptr<const LibraryFile> ClipLibrary::file_by_stem(std::string_view stem) const {
  for (const auto& [path, file] : files_) {
    if (path.stem() == stem) return file;
  }
  return nullptr;
}

std::vector<std::shared_ptr<const LibraryClip>> ClipLibrary::clips() const {
  std::vector<std::shared_ptr<const LibraryClip>> all;
  all.reserve(clips_.size());
  for (const auto& [name, clip] : clips_) all.push_back(clip);
  return all;
}

std::vector<fs::path> ClipLibrary::changed_files(RetryFailed retry, Clock::time_point now) const {
  std::vector<fs::path> changed;
  for (const fs::path& path : files_of_sources()) {
    Result<FileStamp> stamp = stamp_of(path);
    if (!stamp) continue;  // vanished between listing and stat: nothing to load
    if (auto it = files_.find(path); it != files_.end() && it->second->stamp == *stamp) continue;
    if (auto it = failed_.find(path); it != failed_.end() && it->second.stamp == *stamp &&
                                      retry == RetryFailed::kAfterBackOff &&
                                      now < it->second.retry_at) {
      continue;
    }
    changed.push_back(path);
  }
  return changed;
}

std::vector<std::string> ClipLibrary::remove_missing_files() {
  std::vector<std::string> removed;
  const std::vector<fs::path> present = files_of_sources();
  const std::set<fs::path> on_disk(present.begin(), present.end());
  for (auto it = files_.begin(); it != files_.end();) {
    // Built-in assets (the demo, tests) have no file to lose.
    if (on_disk.count(it->first) || it->first.begin()->string() == "<builtin>") {
      ++it;
      continue;
    }
    for (const auto& clip : it->second->clips) {
      auto owner = owners_.find(clip->name);
      if (owner != owners_.end() && owner->second == it->first) {
        clips_.erase(clip->name);
        owners_.erase(owner);
        removed.push_back(clip->name);
      }
    }
    it = files_.erase(it);
  }
  for (auto it = failed_.begin(); it != failed_.end();) {
    it = on_disk.count(it->first) ? std::next(it) : failed_.erase(it);
  }
  return removed;
}

void ClipLibrary::note_failure(const fs::path& path, FileStamp stamp, Clock::time_point now) {
  constexpr Clock::duration kFirstRetry = std::chrono::seconds(2);
  constexpr Clock::duration kLongestRetry = std::chrono::seconds(60);
  Clock::duration back_off = kFirstRetry;
  if (auto it = failed_.find(path); it != failed_.end() && it->second.stamp == stamp) {
    back_off = std::min(it->second.back_off * 2, kLongestRetry);
  }
  failed_[path] = FailedLoad{stamp, now + back_off, back_off};
}

}  // namespace inbetween::server
