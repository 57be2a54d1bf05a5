// Links the installed C++ targets: loads a glTF file (Inbetween::gltf), compiles and samples a clip
// with the batch evaluator (Inbetween::batch) and checks it against the reference evaluator
// (Inbetween::runtime); parses a server address with the client library (Inbetween::client).
// Prints "ok" and exits 0, or says what differed.
#include <cmath>
#include <cstdio>

#include "inbetween/batch/compiled_clip.h"
#include "inbetween/batch/sample_job.h"
#include "inbetween/client/client.h"
#include "inbetween/gltf_import.h"
#include "inbetween/pose.h"
#include "inbetween/reference_evaluator.h"

int main(int argc, char** argv) {
  using namespace inbetween;
  if (argc != 2) {
    std::fprintf(stderr, "usage: consumer FILE.glb\n");
    return 2;
  }
  Result<Asset> asset = gltf::load_file(argv[1]);
  if (!asset || asset->clips.empty()) {
    std::fprintf(stderr, "consumer: %s\n", asset ? "no clips" : asset.error().message.c_str());
    return 1;
  }
  const Clip& clip = asset->clips.front();
  auto compiled = batch::CompiledClip::compile(clip, asset->skeleton);
  if (!compiled) {
    std::fprintf(stderr, "consumer: %s\n", compiled.error().message.c_str());
    return 1;
  }
  batch::SamplingContext context(**compiled);
  std::vector<Transform> local((*compiled)->joint_count());
  std::vector<float> floats((*compiled)->float_count());
  Pose pose;
  for (const double t : {0.0, 0.3, 0.71}) {
    batch::sample(**compiled, context, t, LoopMode::kLoop, local, floats);
    reference::sample_clip(clip, asset->skeleton, t, LoopMode::kLoop, pose);
    for (std::size_t j = 0; j < local.size(); ++j) {
      if (std::abs(local[j].translation.x - pose.local[j].translation.x) > 1e-4f) {
        std::fprintf(stderr, "consumer: joint %zu differs at %g\n", j, t);
        return 1;
      }
    }
  }
  Result<client::HostPort> address = client::parse_host_port("127.0.0.1:7450");
  if (!address || address->port != 7450) {
    std::fprintf(stderr, "consumer: parse_host_port\n");
    return 1;
  }
  std::printf("ok\n");
  return 0;
}
