// `inbetween demo --out DIR [--format glb|gltf]`
//
// Writes the built-in demo library (inbetween::demo::make_demo_asset(): the 58-joint humanoid
// with its "walk", "wave" and "idle" clips, and its skinned body, demo::make_demo_mesh()) as
// DIR/DemoRig.glb (default; the bytes of demo::demo_glb()) or DIR/DemoRig.gltf (JSON with the
// buffer embedded as base64), creating DIR and its parents when missing, and prints
// the written file's path to stdout on one line. An existing file of that name is replaced
// atomically. Errors go to stderr with exit code 1, and then nothing is printed to stdout.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <system_error>

#include "command_registry.h"
#include "inbetween/demo_mesh.h"
#include "inbetween/demo_rig.h"
#include "inbetween/gltf_export.h"

namespace inbetween::tools {

namespace {

struct DemoArguments {
  std::string out_dir;
  std::string format = "glb";
};

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "inbetween demo: %s\n", message.c_str());
  throw CLI::RuntimeError(1);
}

void run_demo(const DemoArguments& args) {
  const std::filesystem::path dir(args.out_dir);
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) fail("cannot create directory '" + dir.string() + "': " + error.message());
  if (!std::filesystem::is_directory(dir)) fail("'" + dir.string() + "' is not a directory");

  const Asset asset = demo::make_demo_asset();
  Result<SkinnedMesh> mesh = demo::make_demo_mesh(asset.skeleton);
  if (!mesh) fail(mesh.error().message);
  const std::filesystem::path path = dir / (asset.name + "." + args.format);
  if (Status saved = gltf::save_file(path, asset, &*mesh); !saved) fail(saved.error().message);
  std::cout << path.string() << '\n';
  std::cout.flush();
}

const CommandRegistration kDemoRegistration([](CLI::App& app) {
  auto args = std::make_shared<DemoArguments>();
  CLI::App* command = app.add_subcommand(
      "demo",
      "Write the built-in demo rig, its clips (walk, wave, idle) and its skinned body as "
      "DIR/DemoRig.glb");
  command->add_option("--out", args->out_dir, "Output directory (created when missing)")
      ->required();
  command->add_option("--format", args->format, "glb (binary, default) or gltf (JSON, embedded)")
      ->check(CLI::IsMember({"glb", "gltf"}));
  command->callback([args] { run_demo(*args); });
});

}  // namespace

}  // namespace inbetween::tools
