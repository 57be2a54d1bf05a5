// The clips a server plays: loaded from glTF and BVH files (or the built-in demo), named
// "FILE-STEM/ANIMATION", compiled once for the batch evaluator, and replaced file by file on
// reload. A file is loaded and validated completely before it replaces anything; a file that
// fails keeps its previous version.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "inbetween/asset.h"
#include "inbetween/loader/load_animation_file.h"
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/result.h"
#include "inbetween/server/tick_evaluator.h"

namespace inbetween::server {

// What identifies a version of a file on disk.
struct FileStamp {
  std::filesystem::file_time_type modified{};
  std::uintmax_t size = 0;
  bool operator==(const FileStamp&) const = default;
};

// What the server reads of a source clip once it is compiled: its time line and output size.
struct ClipTimeline {
  float start_time_s = 0.0f;
  float end_time_s = 0.0f;
  std::size_t floats = 0;

  float start_time() const { return start_time_s; }
  float end_time() const { return end_time_s; }
  float duration() const { return end_time_s - start_time_s; }
  std::size_t float_count() const { return floats; }
};

// One served clip. Immutable once built; subscriptions hold it by shared_ptr, so a reload that
// replaces it never pulls data from under a frame being built. It keeps what serving needs (the
// compiled keys, the skeleton, the time line), not the source Asset with its keys a second time.
struct LibraryClip {
  std::string name;  // "DemoRig/walk", "Fox/Survey", "CesiumMan/0"
  // Shared by every clip of the file.
  std::shared_ptr<const Skeleton> rig;
  ClipTimeline timeline;
  std::shared_ptr<const PreparedClip> prepared;
  // A name per float output: "JOINT/weights/K" for morph target K, or the property name.
  std::vector<std::string> float_names;
  // The Compact quantisation of a frame of every joint (skeleton order): the range of each
  // joint's sampled translation and scale over the clip (compact_ranges_of()), the default bits.
  protocol::CompactScheme compact;
  // (1.5) Its events, sorted by time (clip_events.h), and its motion root: the highest joint it
  // translates (root_motion.h's motion_root), or -1 when it translates none.
  std::vector<ClipEvent> events;
  std::int32_t motion_root = -1;

  const ClipTimeline& clip() const { return timeline; }
  const Skeleton& skeleton() const { return *rig; }
};

// Everything one source provides: a file's clips, or a built-in asset's.
struct LibraryFile {
  // The file, or "<builtin>/NAME" for an asset built in memory (the demo, tests).
  std::filesystem::path path;
  FileStamp stamp;
  std::vector<std::shared_ptr<const LibraryClip>> clips;
  // Non-fatal problems (the importer's warnings, skipped duplicate animation names).
  std::vector<std::string> warnings;
};

// Builds the clips of an asset: names "ASSET/CLIP", each compiled for sampling. An empty path
// stands for a built-in asset and becomes "<builtin>/ASSET". Fails when a clip
// does not compile (the message names it); an animation whose name repeats an earlier one of the
// same asset is skipped with a warning.
Result<std::shared_ptr<const LibraryFile>> build_library_file(Asset asset,
                                                              std::filesystem::path path,
                                                              FileStamp stamp);

// Reads the stamp, then loads and builds a glTF file. Thread-safe (touches no library), so the
// server runs it off the tick thread. The error names the file. *stamp_read (when given) gets the
// stamp read before the file: a failure is recorded against that version, so a file that was
// half-written when read, and completed since, has another stamp and is tried again.
// Every format inbetween::loader reads loads here (.gltf, .glb, .bvh), with options.
Result<std::shared_ptr<const LibraryFile>> load_library_file(
    const std::filesystem::path& path, FileStamp* stamp_read = nullptr,
    const loader::LoadOptions& options = {});

// The stamp of a file now, or an error when it cannot be read.
Result<FileStamp> stamp_of(const std::filesystem::path& path);

class ClipLibrary {
 public:
  ClipLibrary() = default;

  // The built-in demo library: "DemoRig/walk", "DemoRig/wave", "DemoRig/idle".
  static ClipLibrary demo();

  // Loads every file given, and every .gltf/.glb/.bvh file under each directory given (at any
  // depth), in sorted order, each with options (kept for reloads: load_options()). A source
  // that fails, or a directory with no such file, is reported in problems ("PATH: what") and
  // skipped; the rest serve. The sources are kept for changed_files().
  static ClipLibrary load(std::vector<std::filesystem::path> sources,
                          std::vector<std::string>& problems,
                          const loader::LoadOptions& options = {});

  // Adds (or replaces, for the same path) a file's clips. Clips whose name another file already
  // serves are refused and reported in problems. Returns the names of clips that were replaced
  // or that the file no longer has (their subscribers must move to the new version or end).
  std::vector<std::string> replace(std::shared_ptr<const LibraryFile> file,
                                   std::vector<std::string>& problems);

  // The clip of that name, or null.
  std::shared_ptr<const LibraryClip> find(std::string_view name) const;
  // Every clip, sorted by name.
  std::vector<std::shared_ptr<const LibraryClip>> clips() const;
  // The file of that stem (its name without folder and extension: "Fox" for clips/Fox.glb,
  // "DemoRig" for the built-in demo), or null. With two files of one stem, the first in path order.
  std::shared_ptr<const LibraryFile> file_by_stem(std::string_view stem) const;
  std::size_t size() const { return clips_.size(); }

  // Whether a file whose last load failed, and that has not changed since, is tried again.
  // Watching tries it again after a back-off (2 s, doubling to 60 s: what it reads may depend on
  // files beside it, such as a .bin written after the .gltf); an explicit reload (SIGHUP) tries
  // it at once.
  enum class RetryFailed { kAfterBackOff, kAlways };
  using Clock = std::chrono::steady_clock;
  // Files of the sources that are new, or whose stamp differs from the version loaded or from the
  // version that last failed, or whose failure is due for a retry at now.
  std::vector<std::filesystem::path> changed_files(RetryFailed retry = RetryFailed::kAfterBackOff,
                                                   Clock::time_point now = Clock::now()) const;
  // Drops the clips of every loaded file that is no longer among the sources' files (deleted,
  // renamed, moved away); returns their names, whose subscribers must end.
  std::vector<std::string> remove_missing_files();
  // Records a failed load of path at stamp (read before the load), so it is retried once the
  // file changes, or after the back-off.
  void note_failure(const std::filesystem::path& path, FileStamp stamp,
                    Clock::time_point now = Clock::now());

  const std::vector<std::filesystem::path>& sources() const { return sources_; }
  // What load() was given, for loading the sources' files again.
  const loader::LoadOptions& load_options() const { return load_options_; }

 private:
  // Every library file the sources hold now; directories without one are noted in problems.
  std::vector<std::filesystem::path> files_of_sources(
      std::vector<std::string>* problems = nullptr) const;

  std::vector<std::filesystem::path> sources_;
  loader::LoadOptions load_options_;
  std::map<std::filesystem::path, std::shared_ptr<const LibraryFile>> files_;
  struct FailedLoad {
    FileStamp stamp;
    Clock::time_point retry_at;
    Clock::duration back_off;
  };
  std::map<std::filesystem::path, FailedLoad> failed_;
  std::map<std::string, std::shared_ptr<const LibraryClip>, std::less<>> clips_;
  // Which file serves each clip name.
  std::map<std::string, std::filesystem::path, std::less<>> owners_;
};

}  // namespace inbetween::server
