// write_demo_library DIR: writes the demo library with its body as DIR/DemoRig.glb (exactly the
// bytes of demo::demo_glb(), which the server serves) and DIR/DemoRig.gltf (JSON, buffer
// embedded), for the glTF-Validator test (validator/run_validator.cmake). Exit 1 with a message
// on stderr when a file cannot be written.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "inbetween/demo_mesh.h"
#include "inbetween/demo_rig.h"
#include "inbetween/gltf_export.h"

int main(int argc, char** argv) {
  using namespace inbetween;
  if (argc != 2) {
    std::fprintf(stderr, "usage: write_demo_library DIR\n");
    return 1;
  }
  const std::filesystem::path dir(argv[1]);
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  const std::vector<std::uint8_t>& glb = demo::demo_glb();
  {
    std::ofstream file(dir / "DemoRig.glb", std::ios::binary | std::ios::trunc);
    file.write(reinterpret_cast<const char*>(glb.data()), std::streamsize(glb.size()));
    if (!file) {
      std::fprintf(stderr, "write_demo_library: cannot write %s\n", (dir / "DemoRig.glb").c_str());
      return 1;
    }
  }
  const Asset asset = demo::make_demo_asset();
  const Result<SkinnedMesh> mesh = demo::make_demo_mesh(asset.skeleton);
  if (!mesh) {
    std::fprintf(stderr, "write_demo_library: %s\n", mesh.error().message.c_str());
    return 1;
  }
  if (Status saved = gltf::save_file(dir / "DemoRig.gltf", asset, &*mesh); !saved) {
    std::fprintf(stderr, "write_demo_library: %s\n", saved.error().message.c_str());
    return 1;
  }
  return 0;
}
