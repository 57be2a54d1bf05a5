// Hostile glTF files: what a library file may read (only files inside its own folder, unless the
// caller trusts it) and what it may cost (joints, floats per frame, names, decoded floats, key
// times). Each case is a file that was accepted before these limits existed and made the server
// read another file of the host, or spend far more memory and time than the file's size.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "gltf/gltf_test_support.h"
#include "inbetween/gltf_import.h"

namespace inbetween {
namespace {

namespace fs = std::filesystem;
using testing::Bytes;
using testing::expect_error;
using testing::GltfBuilder;
using testing::Json;
using testing::TempDir;

// A file's bytes as morph weights, which the server would send in every frame: one node with a
// weights channel of one key at 0 s whose output is the buffer, read as `count` normalized
// UNSIGNED_BYTE weights.
Json weights_document(const std::string& uri, std::size_t count) {
  GltfBuilder b;
  const int times = b.add_floats({0.0f}, "SCALAR");
  Json document = b.document;
  // The times live in buffer 0 (a data URI); the weights are the whole of buffer 1.
  document["buffers"] = b.gltf()["buffers"];
  document["buffers"].push_back({{"byteLength", count}, {"uri", uri}});
  document["bufferViews"].push_back({{"buffer", 1}, {"byteLength", count}});
  document["accessors"].push_back({{"bufferView", int(document["bufferViews"].size()) - 1},
                                   {"componentType", testing::kUnsignedByte},
                                   {"normalized", true},
                                   {"count", count},
                                   {"type", "SCALAR"}});
  document["nodes"] = Json::array({{{"name", "face"}}});
  document["animations"] = Json::array(
      {{{"samplers", Json::array({{{"input", times},
                                   {"output", int(document["accessors"].size()) - 1}}})},
        {"channels", Json::array({{{"sampler", 0},
                                   {"target", {{"node", 0}, {"path", "weights"}}}}})}}});
  return document;
}

const Bytes kSecret = {'s', 'e', 'c', 'r', 'e', 't', '!', '\n'};

// A library folder and, beside it (not inside), a folder holding a file the library must not read.
struct Folders {
  TempDir library{"hostile_library"};
  TempDir outside{"hostile_outside"};
  fs::path secret = outside.write("secret.bin", kSecret);
  // The secret as a relative uri from the library folder: "../inbetween_hostile_outside_…/secret.bin".
  std::string relative_uri() const {
    return (fs::path("..") / outside.path().filename() / "secret.bin").generic_string();
  }
};

Result<Asset> load(const Folders& folders, const std::string& uri,
                   const gltf::ImportOptions& options = {}) {
  const fs::path file =
      folders.library.write("scene.gltf", weights_document(uri, kSecret.size()).dump());
  return gltf::load_file(file, options);
}

TEST(GltfExternalResources, AFileOutsideTheGltfsFolderIsRefused) {
  Folders folders;
  const std::string uri = folders.relative_uri();
  // The file is there and the right size: only where it is makes it wrong.
  ASSERT_TRUE(fs::is_regular_file(folders.library.path() / uri));
  Result<Asset> asset = load(folders, uri);
  expect_error(asset, {"scene.gltf: buffer 1: uri '" + uri + "' resolves to " +
                           fs::canonical(folders.secret).string(),
                       "outside the folder of the glTF", "allow_external_resources"});
}

TEST(GltfExternalResources, TheIssuesPathToEtcPasswdIsRefused) {
  // The report: "../../../../../../etc/passwd" with that file's byteLength, used as morph weights,
  // streamed /etc/passwd in every frame.
  std::error_code error;
  const auto size = fs::file_size("/etc/passwd", error);
  if (error || size == 0) GTEST_SKIP() << "this machine has no /etc/passwd";
  TempDir library("hostile_library");
  const fs::path file = library.write(
      "scene.gltf", weights_document("../../../../../../../../../../etc/passwd", size).dump());
  expect_error(gltf::load_file(file), {"resolves to /etc/passwd", "outside the folder"});
}

TEST(GltfExternalResources, FilesInsideTheFolderAndItsSubfoldersAreRead) {
  Folders folders;
  folders.library.write("weights.bin", kSecret);
  Result<Asset> asset = load(folders, "weights.bin");
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  fs::create_directories(folders.library.path() / "sub");
  folders.library.write("sub/w.bin", kSecret);
  // ".." that stays inside is fine.
  asset = load(folders, "sub/../sub/w.bin");
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  // The bytes arrive as weights: 's' is 115, normalized 115 / 255.
  ASSERT_EQ(asset->clips.size(), 1u);
  const Track& track = asset->clips[0].channels()[0].track;
  ASSERT_EQ(track.components(), int(kSecret.size()));
  EXPECT_FLOAT_EQ(track.values()[0], 115.0f / 255.0f);
}

TEST(GltfExternalResources, PercentEncodedDotDotIsRefused) {
  Folders folders;
  // "..%2F" decodes to "../"; so does "%2E%2E/".
  std::string encoded = folders.relative_uri();
  encoded.replace(0, 3, "..%2F");
  ASSERT_TRUE(fs::is_regular_file(folders.library.path() / folders.relative_uri()));
  expect_error(load(folders, encoded), {"uri '" + encoded + "' resolves to", "outside the folder"});
  std::string dots = folders.relative_uri();
  dots.replace(0, 2, "%2E%2E");
  expect_error(load(folders, dots), {"outside the folder"});
}

TEST(GltfExternalResources, SymlinksOutOfTheFolderAreRefused) {
  Folders folders;
  std::error_code error;
  // A link to the file, and a link to the folder holding it.
  fs::create_symlink(folders.secret, folders.library.path() / "link.bin", error);
  if (error) GTEST_SKIP() << "cannot make symlinks here: " << error.message();
  fs::create_directory_symlink(folders.outside.path(), folders.library.path() / "linkdir", error);
  ASSERT_FALSE(error) << error.message();
  expect_error(load(folders, "link.bin"),
               {"uri 'link.bin' resolves to " + fs::canonical(folders.secret).string(),
                "outside the folder"});
  expect_error(load(folders, "linkdir/secret.bin"), {"outside the folder"});
  // A link that stays inside is fine.
  folders.library.write("real.bin", kSecret);
  fs::create_symlink(folders.library.path() / "real.bin", folders.library.path() / "inner.bin");
  Result<Asset> asset = load(folders, "inner.bin");
  EXPECT_TRUE(asset.ok()) << asset.error().message;
}

TEST(GltfExternalResources, ALibraryReachedThroughASymlinkStillReadsItsOwnFiles) {
  Folders folders;
  folders.library.write("weights.bin", kSecret);
  TempDir links("hostile_links");
  std::error_code error;
  fs::create_directory_symlink(folders.library.path(), links.path() / "lib", error);
  if (error) GTEST_SKIP() << "cannot make symlinks here: " << error.message();
  folders.library.write("scene.gltf", weights_document("weights.bin", kSecret.size()).dump());
  Result<Asset> asset = gltf::load_file(links.path() / "lib" / "scene.gltf");
  EXPECT_TRUE(asset.ok()) << asset.error().message;
}

TEST(GltfExternalResources, ATrustedLibraryMayNameAnyFile) {
  Folders folders;
  gltf::ImportOptions trusted;
  trusted.allow_external_resources = true;
  Result<Asset> asset = load(folders, folders.relative_uri(), trusted);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_FLOAT_EQ(asset->clips[0].channels()[0].track.values()[0], 115.0f / 255.0f);
}

TEST(GltfExternalResources, LoadMemoryKeepsFilesInsideItsBaseDir) {
  Folders folders;
  const std::string text = weights_document(folders.relative_uri(), kSecret.size()).dump();
  const Bytes bytes(text.begin(), text.end());
  expect_error(gltf::load_memory(bytes, "mem", false, folders.library.path()),
               {"mem: buffer 1", "outside the folder"});
  folders.library.write("w.bin", kSecret);
  const std::string inside = weights_document("w.bin", kSecret.size()).dump();
  Result<Asset> asset = gltf::load_memory(Bytes(inside.begin(), inside.end()), "mem", false,
                                          folders.library.path());
  EXPECT_TRUE(asset.ok()) << asset.error().message;
}

// ---------------------------------------------------------------------------------------------
// Costs

// One key at 0 s, and an output accessor without a bufferView (all zeros) of `count` elements:
// the 488-byte file of the report, with 2^24 weights, was one of these.
Json zero_weights_document(std::size_t nodes, std::size_t count) {
  GltfBuilder b;
  const int times = b.add_floats({0.0f}, "SCALAR");
  const int zeros =
      b.add_accessor({{"componentType", testing::kFloat}, {"count", count}, {"type", "SCALAR"}});
  Json document = b.gltf();
  document["nodes"] = Json::array();
  Json channels = Json::array();
  for (std::size_t n = 0; n < nodes; ++n) {
    document["nodes"].push_back(Json::object());
    channels.push_back({{"sampler", 0}, {"target", {{"node", n}, {"path", "weights"}}}});
  }
  document["animations"] = Json::array(
      {{{"samplers", Json::array({{{"input", times}, {"output", zeros}}})},
        {"channels", channels}}});
  return document;
}

Result<Asset> load_json(const Json& document, const gltf::ImportOptions& options = {}) {
  const std::string text = document.dump();
  return gltf::load_memory(Bytes(text.begin(), text.end()), "cost.gltf", false, {}, options);
}

TEST(GltfCost, SixteenMillionZeroWeightsFromATinyFileAreRefused) {
  const Json document = zero_weights_document(1, std::size_t{1} << 24);
  EXPECT_LT(document.dump().size(), 1000u);
  expect_error(load_json(document),
               {"cost.gltf: animation 0 channel 0: 16777216 weights per key is more than the "
                "limit of 4096 floats per frame"});
  // At the limit it loads.
  Result<Asset> asset = load_json(zero_weights_document(1, 4096));
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_EQ(asset->clips[0].float_count(), 4096u);
}

TEST(GltfCost, FloatsPerFrameCountEveryWeightsChannelOfAClip) {
  // Two channels of 4096 weights each: 8192 floats in every frame.
  expect_error(load_json(zero_weights_document(2, 4096)),
               {"animation 0: its channels have 8192 morph weights, more than the limit of 4096"});
  gltf::ImportOptions options;
  options.max_floats_per_frame = 8192;
  Result<Asset> asset = load_json(zero_weights_document(2, 4096), options);
  EXPECT_TRUE(asset.ok()) << asset.error().message;
}

TEST(GltfCost, DecodedFloatsAreBoundedByTheFilesSize) {
  // 1000 channels share one accessor of 4000 zeros: 4 million floats from a file of about
  // 65 KB, which the default budget (16 floats per input byte, at least 2^20) refuses before
  // allocating them.
  gltf::ImportOptions options;
  options.max_floats_per_frame = 1u << 24;
  options.max_name_bytes = 1u << 30;
  const Json document = zero_weights_document(1000, 4000);
  const std::size_t bytes = document.dump().size();
  ASSERT_LT(std::max<std::size_t>(bytes * 16, 1u << 20), std::size_t{1000} * 4000);
  expect_error(load_json(document, options),
               {"floats would bring the floats decoded from this file to",
                "for " + std::to_string(bytes) + " bytes of input (16 per byte, at least 1048576)"});
  // A larger allowance per byte lets the same file through.
  options.max_floats_per_input_byte = 1024;
  Result<Asset> asset = load_json(document, options);
  EXPECT_TRUE(asset.ok()) << asset.error().message;
}

TEST(GltfCost, JointsAreBounded) {
  Json document = zero_weights_document(1, 1);
  document["nodes"] = Json::array();
  for (int n = 0; n < 4097; ++n) document["nodes"].push_back(Json::object());
  expect_error(load_json(document),
               {"cost.gltf: the file has 4097 nodes, more than the limit of 4096 joints"});
  document["nodes"].erase(document["nodes"].size() - 1);
  Result<Asset> asset = load_json(document);
  EXPECT_TRUE(asset.ok()) << asset.error().message;
}

TEST(GltfCost, NamesSentInEverySubscribedMessageAreBounded) {
  Json document = zero_weights_document(1, 1);
  document["nodes"][0]["name"] = std::string((1u << 20) + 1, 'n');
  expect_error(load_json(document), {"the node names take 1048577 bytes, more than the limit of "
                                     "1048576 bytes of names"});
  // A long name times many weights: every weight is named after its joint.
  document = zero_weights_document(1, 4000);
  document["nodes"][0]["name"] = std::string(1000, 'n');
  expect_error(load_json(document), {"animation 0: its joint and morph weight names take"});
}

// A one-node file whose only animation moves the node from (0,0,0) to (1,1,1) at the key times
// of accessor times.
Json one_translation_clip(GltfBuilder& b, int times) {
  const int values = b.add_floats({0, 0, 0, 1, 1, 1}, "VEC3");
  Json document = b.gltf();
  document["nodes"] = Json::array({Json::object()});
  document["animations"] = Json::array(
      {{{"samplers", Json::array({{{"input", times}, {"output", values}}})},
        {"channels", Json::array({{{"sampler", 0},
                                   {"target", {{"node", 0}, {"path", "translation"}}}}})}}});
  return document;
}

TEST(GltfCost, HugeOrNonFiniteKeyTimesAreRefused) {
  for (const float bad : {3e38f, -3e38f, 1.5e6f}) {
    GltfBuilder b;
    const int times = bad < 0 ? b.add_floats({bad, 0.0f}, "SCALAR")
                              : b.add_floats({0.0f, bad}, "SCALAR");
    const Json document = one_translation_clip(b, times);
    const std::string key = bad < 0 ? "key 0" : "key 1";
    expect_error(load_json(document), {"sampler 0 input accessor 0: " + key + " time",
                                       "s is outside the limit of ±1e+06 s"});
  }
  // 1e6 s itself is allowed, and gives a finite duration.
  GltfBuilder b;
  const int times = b.add_floats({-1e6f, 1e6f}, "SCALAR");
  Result<Asset> asset = load_json(one_translation_clip(b, times));
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_TRUE(std::isfinite(asset->clips[0].duration()));
  EXPECT_FLOAT_EQ(asset->clips[0].duration(), 2e6f);
}

// ---------------------------------------------------------------------------------------------
// Load time

TEST(GltfLoadTime, TwoHundredThousandNodesParseInLinearTime) {
  // The report's file: a flat array of 200,000 named nodes (12 MB), which took 16.4 s in Release
  // and minutes under ASan when parsing was quadratic in an array's length. Now about a second
  // (figures in docs/RELIABILITY.md); ctest's timeout bounds it. The joint limit is lifted so that
  // the whole import runs, not only the parse.
  const std::size_t n = 200000;
  std::string text = R"({"asset":{"version":"2.0"},"nodes":[)";
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0) text += ',';
    text += R"({"name":"n)" + std::to_string(i) + R"(","translation":[0,1,0]})";
  }
  text += "]}";
  gltf::ImportOptions options;
  options.max_joints = n;
  options.max_name_bytes = std::uint64_t{1} << 30;
  Result<Asset> asset =
      gltf::load_memory(Bytes(text.begin(), text.end()), "nodes.gltf", false, {}, options);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_EQ(asset->skeleton.joint_count(), n);
  EXPECT_EQ(asset->skeleton.joint_names()[n - 1], "n199999");
  // With the default limit the same file is refused after the parse, naming the count.
  expect_error(gltf::load_memory(Bytes(text.begin(), text.end()), "nodes.gltf", false),
               {"the file has 200000 nodes, more than the limit of 4096 joints"});
}

}  // namespace
}  // namespace inbetween
