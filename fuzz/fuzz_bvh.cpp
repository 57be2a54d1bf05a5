// libFuzzer target: the BVH importer through sampling. Each input is BVH text, imported from
// memory with the default ImportOptions (whose joint and motion limits bound what an input may
// cost); the clip it yields is compiled and sampled (sample_asset.h).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "inbetween/bvh/bvh_import.h"
#include "sample_asset.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace inbetween;
  Result<Asset> asset =
      bvh::load_memory(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz");
  if (asset) fuzz::sample_asset(*asset);
  return 0;
}
