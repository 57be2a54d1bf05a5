// LocalToModelJob against inbetween::local_to_model (pose.h), on every SIMD target and through
// the pool.
#include "inbetween/batch/local_to_model_job.h"

#include <gtest/gtest.h>

#include <random>

#include "batch_test_support.h"
#include "inbetween/batch/worker_pool.h"
#include "random_clip.h"

namespace inbetween::batch {
namespace {

using testing::Rng;

class LocalToModelJobTest : public testing::EveryTarget {};
INBETWEEN_EVERY_TARGET(LocalToModelJobTest);

TEST_P(LocalToModelJobTest, EqualsThePoseConversion) {
  Rng rng(23);
  WorkerPool pool(2);
  for (int trial = 0; trial < 40; ++trial) {
    testing::RandomClipOptions options;
    options.max_joints = 40;
    std::vector<testing::RandomAsset> assets;
    std::vector<std::vector<Transform>> locals;
    for (int i = 0; i < 8; ++i) {
      assets.push_back(testing::random_asset(rng, options));
      locals.push_back(std::vector<Transform>(assets.back().skeleton.rest_pose().begin(),
                                              assets.back().skeleton.rest_pose().end()));
    }
    std::vector<std::vector<glm::mat4>> models(assets.size());
    std::vector<ModelInstance> instances;
    for (std::size_t i = 0; i < assets.size(); ++i) {
      models[i].resize(assets[i].skeleton.joint_count());
      instances.push_back({&assets[i].skeleton, locals[i], models[i]});
    }
    const LocalToModelJob job{instances};
    ASSERT_TRUE(job.validate().ok());
    if (trial % 2) {
      job.run();
    } else {
      pool.run(job);
    }
    for (std::size_t i = 0; i < assets.size(); ++i) {
      std::vector<glm::mat4> expected(assets[i].skeleton.joint_count());
      local_to_model(assets[i].skeleton, locals[i], expected);
      for (std::size_t j = 0; j < expected.size(); ++j) {
        for (int c = 0; c < 4; ++c) {
          for (int r = 0; r < 4; ++r) {
            // Products of up to 40 levels of scales up to 2 grow large: compare relatively.
            const float want = expected[j][c][r];
            ASSERT_NEAR(models[i][j][c][r], want, 1e-5f * std::max(1.0f, std::abs(want)))
                << "instance " << i << " joint " << j << " column " << c << " row " << r;
          }
        }
      }
    }
  }
}

TEST(LocalToModelJobValidate, NamesTheInstanceAndTheProblem) {
  const Skeleton skeleton = *Skeleton::make({"a", "b"}, {kNoParent, 0}, std::vector<Transform>(2));
  std::vector<Transform> local(2);
  std::vector<glm::mat4> model(1);
  const ModelInstance instance{&skeleton, local, model};
  const Status s = LocalToModelJob{std::span<const ModelInstance>(&instance, 1)}.validate();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().message,
            "model instance 0: model has room for 1 matrices, the skeleton has 2 joints");
}

}  // namespace
}  // namespace inbetween::batch
