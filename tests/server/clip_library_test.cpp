#include "inbetween/server/clip_library.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <thread>

#include "inbetween/gltf_export.h"
#include "server/server_test_support.h"
#include "support/shared_data.h"

namespace inbetween::server {
namespace {

using inbetween::testing::exportable_asset;
using inbetween::testing::make_test_asset;
using inbetween::testing::TempDir;

std::vector<std::string> names_of(const ClipLibrary& library) {
  std::vector<std::string> names;
  for (const auto& clip : library.clips()) names.push_back(clip->name);
  return names;
}

void write_text(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

void save(const std::filesystem::path& path, const Asset& asset) {
  const Status saved = gltf::save_file(path, asset);
  ASSERT_TRUE(saved.ok()) << saved.error().message;
}

TEST(LibraryFile, NamesClipsAssetSlashClipAndTheirFloats) {
  Result<std::shared_ptr<const LibraryFile>> file =
      build_library_file(make_test_asset("Rig"), {}, {});
  ASSERT_TRUE(file.ok()) << file.error().message;
  ASSERT_EQ((*file)->clips.size(), 2u);
  const LibraryClip& move = *(*file)->clips[0];
  EXPECT_EQ(move.name, "Rig/move");
  EXPECT_EQ((*file)->clips[1]->name, "Rig/still");
  EXPECT_EQ(move.skeleton().joint_count(), 4u);
  // Morph weights of joint "spine" (2 targets) then the property, at their float offsets.
  EXPECT_EQ(move.float_names,
            (std::vector<std::string>{"spine/weights/0", "spine/weights/1", "material.glow"}));
}

TEST(LibraryFile, SkipsARepeatedAnimationNameWithAWarning) {
  Asset asset = make_test_asset("Rig");
  asset.clips.push_back(asset.clips[0]);  // a second "move"
  Result<std::shared_ptr<const LibraryFile>> file = build_library_file(std::move(asset), {}, {});
  ASSERT_TRUE(file.ok());
  EXPECT_EQ((*file)->clips.size(), 2u);
  ASSERT_EQ((*file)->warnings.size(), 1u);
  EXPECT_NE((*file)->warnings[0].find("repeats the name 'move'"), std::string::npos);
}

TEST(ClipLibrary, TheDemoLibraryServesTheDemoClips) {
  const ClipLibrary library = ClipLibrary::demo();
  EXPECT_EQ(names_of(library),
            (std::vector<std::string>{"DemoRig/idle", "DemoRig/walk", "DemoRig/wave"}));
  ASSERT_NE(library.find("DemoRig/walk"), nullptr);
  EXPECT_EQ(library.find("DemoRig/walk")->skeleton().joint_count(), 58u);
  EXPECT_EQ(library.find("walk"), nullptr);
}

TEST(ClipLibrary, LoadsRealFilesWithAnimationNamesOrIndices) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const auto dir = inbetween::testing::shared_data_dir() / "gltf";
  std::vector<std::string> problems;
  const ClipLibrary library =
      ClipLibrary::load({dir / "Fox" / "Fox.glb", dir / "CesiumMan" / "CesiumMan.glb"}, problems);
  EXPECT_EQ(names_of(library),
            (std::vector<std::string>{"CesiumMan/0", "Fox/Run", "Fox/Survey", "Fox/Walk"}));
  // The skeleton is every node of the file (INDEX.md: Fox 26 nodes, CesiumMan 22).
  EXPECT_EQ(library.find("Fox/Walk")->skeleton().joint_count(), 26u);
  EXPECT_EQ(library.find("CesiumMan/0")->skeleton().joint_count(), 22u);
  // CesiumMan's clip starts at its first key time, 0.04167 s, on the file's own time line; the
  // time line begins at 0 as glTF viewers play it.
  EXPECT_NEAR(library.find("CesiumMan/0")->clip().end_time(), 2.0, 1e-4);
}

TEST(ClipLibrary, LoadsADirectoryAndReportsAndSkipsBrokenFiles) {
  const TempDir dir;
  save(dir.path() / "Alpha.glb", exportable_asset("ignored"));
  save(dir.path() / "Beta.gltf", exportable_asset("ignored"));
  write_text(dir.path() / "Broken.gltf", "{ this is not json");
  write_text(dir.path() / "notes.txt", "not a glTF file, not even looked at");
  std::vector<std::string> problems;
  const ClipLibrary library = ClipLibrary::load({dir.path(), dir.path() / "Missing.glb"}, problems);
  // Clip names come from the file stem, not from anything inside the file.
  EXPECT_EQ(names_of(library),
            (std::vector<std::string>{"Alpha/move", "Alpha/still", "Beta/move", "Beta/still"}));
  ASSERT_EQ(problems.size(), 2u) << ::testing::PrintToString(problems);
  const bool broken_reported = std::any_of(problems.begin(), problems.end(), [](auto& p) {
    return p.find("Broken.gltf") != std::string::npos;
  });
  const bool missing_reported = std::any_of(problems.begin(), problems.end(), [](auto& p) {
    return p.find("Missing.glb") != std::string::npos &&
           p.find("no such file") != std::string::npos;
  });
  EXPECT_TRUE(broken_reported) << ::testing::PrintToString(problems);
  EXPECT_TRUE(missing_reported) << ::testing::PrintToString(problems);
}

TEST(ClipLibrary, ReportsChangedFilesOnlyUntilTheyAreLoadedOrFail) {
  const TempDir dir;
  const auto path = dir.path() / "Rig.glb";
  save(path, exportable_asset("Rig"));
  std::vector<std::string> problems;
  ClipLibrary library = ClipLibrary::load({dir.path()}, problems);
  EXPECT_TRUE(library.changed_files().empty());

  // A new version: changed until it is loaded.
  save(path, exportable_asset("Rig", 0.5f, true));
  ASSERT_EQ(library.changed_files(), std::vector<std::filesystem::path>{path});
  Result<std::shared_ptr<const LibraryFile>> file = load_library_file(path);
  ASSERT_TRUE(file.ok()) << file.error().message;
  const std::vector<std::string> replaced = library.replace(std::move(*file), problems);
  EXPECT_EQ(replaced, (std::vector<std::string>{"Rig/move", "Rig/still"}));
  EXPECT_EQ(library.find("Rig/move")->skeleton().joint_count(), 5u);
  EXPECT_TRUE(library.changed_files().empty());

  // A broken version: changed until its failure is noted, then quiet until it changes again.
  write_text(path, "garbage");
  ASSERT_EQ(library.changed_files().size(), 1u);
  ASSERT_FALSE(load_library_file(path).ok());
  library.note_failure(path, *stamp_of(path));
  EXPECT_TRUE(library.changed_files().empty());
  EXPECT_EQ(library.find("Rig/move")->skeleton().joint_count(), 5u);  // the last good version

  // A new file in the directory is noticed.
  save(dir.path() / "Other.glb", exportable_asset("x"));
  EXPECT_EQ(library.changed_files(), std::vector<std::filesystem::path>{dir.path() / "Other.glb"});
}

TEST(ClipLibrary, LooksIntoSubFoldersAndSaysSoWhenAFolderHasNoFile) {
  // The usual layout of model collections: Model/Model.glb, Model/glTF/Model.gltf.
  const TempDir dir;
  std::filesystem::create_directories(dir.path() / "Fox" / "glTF-Binary");
  std::filesystem::create_directories(dir.path() / "Empty" / "Deeper");
  save(dir.path() / "Fox" / "glTF-Binary" / "Fox.glb", exportable_asset("ignored"));
  save(dir.path() / "Top.glb", exportable_asset("ignored"));
  std::vector<std::string> problems;
  const ClipLibrary library = ClipLibrary::load({dir.path()}, problems);
  EXPECT_EQ(names_of(library),
            (std::vector<std::string>{"Fox/move", "Fox/still", "Top/move", "Top/still"}));
  EXPECT_TRUE(problems.empty()) << ::testing::PrintToString(problems);

  std::vector<std::string> empty_problems;
  const ClipLibrary none = ClipLibrary::load({dir.path() / "Empty"}, empty_problems);
  EXPECT_EQ(none.size(), 0u);
  ASSERT_EQ(empty_problems.size(), 1u) << ::testing::PrintToString(empty_problems);
  EXPECT_EQ(empty_problems[0],
            "no .gltf/.glb/.bvh file under " + (dir.path() / "Empty").string());
}

TEST(ClipLibrary, AFailureIsRecordedAgainstTheVersionThatWasRead) {
  // A file written in place: the loader reads it half-written, the writer finishes before the
  // failure is recorded. The finished file must still count as changed.
  const TempDir dir;
  const auto path = dir.path() / "Rig.glb";
  write_text(path, "glTF half-written");
  std::vector<std::string> problems;
  ClipLibrary library = ClipLibrary::load({dir.path()}, problems);
  ASSERT_EQ(library.size(), 0u);
  FileStamp read{};
  ASSERT_FALSE(load_library_file(path, &read).ok());
  save(path, exportable_asset("Rig"));  // the write completes
  library.note_failure(path, read);
  EXPECT_EQ(library.changed_files(), std::vector<std::filesystem::path>{path});
}

TEST(ClipLibrary, AFileThatKeepsFailingIsRetriedWithABackOffAndAtOnceOnRequest) {
  const TempDir dir;
  const auto path = dir.path() / "Rig.gltf";
  std::vector<std::string> problems;
  ClipLibrary library = ClipLibrary::load({dir.path()}, problems);  // empty yet
  write_text(path, "{ broken");
  const auto t0 = ClipLibrary::Clock::now();
  library.note_failure(path, *stamp_of(path), t0);
  using std::chrono::milliseconds;
  const std::vector<std::filesystem::path> just_path{path};
  EXPECT_TRUE(library.changed_files(ClipLibrary::RetryFailed::kAfterBackOff, t0).empty());
  EXPECT_TRUE(
      library.changed_files(ClipLibrary::RetryFailed::kAfterBackOff, t0 + milliseconds(1999))
          .empty());
  EXPECT_EQ(library.changed_files(ClipLibrary::RetryFailed::kAfterBackOff, t0 + milliseconds(2000)),
            just_path);
  // An explicit reload (SIGHUP) does not wait.
  EXPECT_EQ(library.changed_files(ClipLibrary::RetryFailed::kAlways, t0), just_path);
  // Failing again, unchanged: the wait doubles.
  const auto t1 = t0 + milliseconds(2000);
  library.note_failure(path, *stamp_of(path), t1);
  EXPECT_TRUE(
      library.changed_files(ClipLibrary::RetryFailed::kAfterBackOff, t1 + milliseconds(3999))
          .empty());
  EXPECT_EQ(library.changed_files(ClipLibrary::RetryFailed::kAfterBackOff, t1 + milliseconds(4000)),
            just_path);
}

TEST(ClipLibrary, ADeletedFileTakesItsClipsWithIt) {
  const TempDir dir;
  save(dir.path() / "Keep.glb", exportable_asset("ignored"));
  save(dir.path() / "Gone.glb", exportable_asset("ignored"));
  std::vector<std::string> problems;
  ClipLibrary library = ClipLibrary::load({dir.path()}, problems);
  ASSERT_EQ(library.size(), 4u);
  EXPECT_TRUE(library.remove_missing_files().empty());
  std::filesystem::remove(dir.path() / "Gone.glb");
  std::vector<std::string> removed = library.remove_missing_files();
  std::sort(removed.begin(), removed.end());
  EXPECT_EQ(removed, (std::vector<std::string>{"Gone/move", "Gone/still"}));
  EXPECT_EQ(names_of(library), (std::vector<std::string>{"Keep/move", "Keep/still"}));
  EXPECT_EQ(library.find("Gone/move"), nullptr);
  // Built-in assets have no file to lose.
  ClipLibrary demo = ClipLibrary::demo();
  EXPECT_TRUE(demo.remove_missing_files().empty());
  EXPECT_EQ(demo.size(), 3u);
}

TEST(ClipLibrary, ReplaceReportsRemovedClipsAndRefusesNameClashes) {
  ClipLibrary library;
  std::vector<std::string> problems;
  Asset first = make_test_asset("Rig");
  auto file = build_library_file(std::move(first), "/a/Rig.glb", {});
  ASSERT_TRUE(file.ok());
  EXPECT_TRUE(library.replace(*file, problems).empty());  // all new: nothing replaced

  // A second file with the same stem elsewhere: its clips clash and are refused.
  auto clash = build_library_file(make_test_asset("Rig"), "/b/Rig.glb", {});
  ASSERT_TRUE(clash.ok());
  EXPECT_TRUE(library.replace(*clash, problems).empty());
  ASSERT_EQ(problems.size(), 2u);
  EXPECT_NE(problems[0].find("already served by /a/Rig.glb"), std::string::npos);
  EXPECT_EQ(library.size(), 2u);

  // The first file loses its "still" clip: reported as changed (removed), "move" as replaced.
  Asset fewer = make_test_asset("Rig");
  fewer.clips.pop_back();
  auto next = build_library_file(std::move(fewer), "/a/Rig.glb", {});
  ASSERT_TRUE(next.ok());
  problems.clear();
  std::vector<std::string> changed = library.replace(*next, problems);
  std::sort(changed.begin(), changed.end());
  EXPECT_EQ(changed, (std::vector<std::string>{"Rig/move", "Rig/still"}));
  EXPECT_EQ(library.find("Rig/still"), nullptr);
  EXPECT_TRUE(problems.empty());
}

}  // namespace
}  // namespace inbetween::server
