// libFuzzer target: the glTF importer through sampling. Each input is a .glb (it starts with the
// GLB magic) or .gltf JSON text, imported from memory with the default ImportOptions, so the
// importer's cost bounds apply; every clip it yields is compiled and sampled (sample_asset.h).
//
// External buffer files are looked up in a folder that does not exist, and must stay inside it,
// so an input cannot make the fuzzer read the host's files whatever it names.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include "inbetween/gltf_import.h"
#include "sample_asset.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace inbetween;
  const bool binary = size >= 4 && std::memcmp(data, "glTF", 4) == 0;
  Result<Asset> asset = gltf::load_memory(std::span(data, size), "fuzz", binary,
                                          "/nonexistent/inbetween-fuzz");
  if (asset) fuzz::sample_asset(*asset);
  return 0;
}
