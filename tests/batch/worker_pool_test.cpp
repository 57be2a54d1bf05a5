// WorkerPool: a run on any number of threads gives exactly what the same job gives on one
// thread, for many small instances and for one big instance split across threads.
#include "inbetween/batch/worker_pool.h"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstring>
#include <random>

#include "batch_test_support.h"
#include "random_clip.h"

namespace inbetween::batch {
namespace {

using testing::Rng;

struct Instances {
  std::vector<SamplingContext> contexts;
  std::vector<std::vector<Transform>> locals;
  std::vector<std::vector<float>> floats;
  std::vector<SampleInstance> list;
};

Instances make_instances(const std::vector<std::shared_ptr<const CompiledClip>>& clips, int count,
                         Rng& rng) {
  Instances in;
  in.contexts.reserve(std::size_t(count));
  for (int i = 0; i < count; ++i) {
    const CompiledClip& c = *clips[std::size_t(i) % clips.size()];
    in.contexts.emplace_back(c);
    in.locals.emplace_back(c.joint_count());
    in.floats.emplace_back(c.float_count());
  }
  for (int i = 0; i < count; ++i) {
    in.list.push_back({clips[std::size_t(i) % clips.size()].get(), &in.contexts[std::size_t(i)],
                       double(testing::uniform(rng, -2.0f, 5.0f)), LoopMode::kLoop,
                       in.locals[std::size_t(i)], in.floats[std::size_t(i)]});
  }
  return in;
}

bool same_bits(const Instances& a, const Instances& b) {
  for (std::size_t i = 0; i < a.locals.size(); ++i) {
    if (std::memcmp(a.locals[i].data(), b.locals[i].data(),
                    a.locals[i].size() * sizeof(Transform)) != 0 ||
        a.floats[i] != b.floats[i]) {
      return false;
    }
  }
  return true;
}

class WorkerPoolTest : public testing::EveryTarget {};
INBETWEEN_EVERY_TARGET(WorkerPoolTest);

TEST_P(WorkerPoolTest, RunsEqualOneThreadForSmallAndBigInstances) {
  Rng rng(17);
  for (const int joints : {8, 3000}) {
    testing::RandomClipOptions options;
    options.min_joints = joints / 2;
    options.max_joints = joints;
    std::vector<testing::RandomAsset> assets;
    std::vector<std::shared_ptr<const CompiledClip>> clips;
    for (int c = 0; c < 3; ++c) {
      assets.push_back(testing::random_asset(rng, options));
      clips.push_back(*CompiledClip::compile(assets.back().clip, assets.back().skeleton));
    }
    const int count = joints > 100 ? 3 : 200;
    for (const std::size_t threads : {1u, 2u, 3u}) {
      WorkerPool pool(threads);
      EXPECT_EQ(pool.thread_count(), threads);
      Rng times_a(5), times_b(5);
      Instances serial = make_instances(clips, count, times_a);
      Instances parallel = make_instances(clips, count, times_b);
      for (int run = 0; run < 5; ++run) {
        for (std::size_t i = 0; i < serial.list.size(); ++i) {
          serial.list[i].time_s += 0.05;
          parallel.list[i].time_s += 0.05;
        }
        // The pool's job promises its outputs are kept (Outputs::kKept): rest fields are then
        // written by the first run only, by whichever thread samples an instance's first unit,
        // and every later run must still equal the serial job, which rewrites them every run.
        const SampleJob serial_job{serial.list};
        const SampleJob parallel_job{parallel.list, RotationBlend::kSlerp, Outputs::kKept};
        ASSERT_TRUE(parallel_job.validate().ok());
        serial_job.run();
        pool.run(parallel_job);
        ASSERT_TRUE(same_bits(serial, parallel)) << threads << " threads, run " << run;
      }
      // And the pool's result is the reference's, not merely self-consistent.
      for (std::size_t i = 0; i < parallel.list.size(); ++i) {
        const testing::RandomAsset& asset = assets[i % assets.size()];
        Pose pose;
        reference::sample_clip(asset.clip, asset.skeleton, parallel.list[i].time_s, LoopMode::kLoop,
                               pose);
        ASSERT_EQ(testing::compare_pose(pose, parallel.locals[i], parallel.floats[i],
                                        "instance " + std::to_string(i)),
                  0);
      }
    }
  }
}

TEST(WorkerPool, AnEmptyJobReturnsAtOnce) {
  // An empty job gives the workers nothing to do, so a run of one must come straight back: a
  // run that waited on a worker it never needed (a missed wake-up, a sleep, a gate left shut)
  // costs at least a scheduler tick, and 400 of them would take far longer than the bound. The
  // bound is loose because this machine is shared; a healthy run takes microseconds.
  WorkerPool pool(3);
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < 200; ++i) {
    pool.run(SampleJob{});
    pool.run(LocalToModelJob{});
  }
  const auto elapsed = std::chrono::steady_clock::now() - start;
  EXPECT_LT(elapsed, std::chrono::seconds(1))
      << "400 empty runs took "
      << std::chrono::duration_cast<std::chrono::milliseconds>(elapsed).count() << " ms";

  // And the empty runs leave the pool as they found it: the next real job still gives what the
  // same job gives on one thread.
  Rng rng(23);
  testing::RandomClipOptions options;
  options.min_joints = 20;
  options.max_joints = 40;
  const testing::RandomAsset asset = testing::random_asset(rng, options);
  const std::vector<std::shared_ptr<const CompiledClip>> clips = {
      *CompiledClip::compile(asset.clip, asset.skeleton)};
  Rng times_a(3), times_b(3);
  Instances serial = make_instances(clips, 50, times_a);
  Instances parallel = make_instances(clips, 50, times_b);
  SampleJob{serial.list}.run();
  pool.run(SampleJob{parallel.list});
  EXPECT_TRUE(same_bits(serial, parallel));
}

}  // namespace
}  // namespace inbetween::batch

namespace inbetween::batch {
namespace {

// run(units, fn, context): every unit is visited exactly once, in chunks that tile [0, units),
// whatever the count of units and threads (more units than chunks, fewer, one, none).
TEST(WorkerPool, AChunkFunctionVisitsEveryUnitOnce) {
  for (const std::size_t threads : {1u, 2u, 3u}) {
    WorkerPool pool(threads);
    for (const std::size_t units : {0u, 1u, 2u, 7u, 31u, 48u, 100u, 1000u, 4099u}) {
      std::vector<std::atomic<int>> visits(units);
      // Each thread index is held by one chunk at a time: per-thread scratch is safe.
      struct Context {
        std::vector<std::atomic<int>>* visits;
        std::size_t threads = 0;
        std::atomic<int> calls{0};
        std::atomic<int> bad_thread{0};
        std::array<std::atomic<int>, 4> running{};
      } context{&visits, threads};
      pool.run(
          units,
          [](void* c, std::size_t begin, std::size_t end, std::size_t thread) {
            auto& ctx = *static_cast<Context*>(c);
            ctx.calls.fetch_add(1);
            if (thread >= ctx.threads || ctx.running[thread].fetch_add(1) != 0) {
              ctx.bad_thread.fetch_add(1);
            }
            for (std::size_t u = begin; u < end; ++u) (*ctx.visits)[u].fetch_add(1);
            if (thread < ctx.threads) ctx.running[thread].fetch_sub(1);
          },
          &context);
      EXPECT_EQ(context.bad_thread.load(), 0) << units << " units, " << threads << " threads";
      for (std::size_t u = 0; u < units; ++u) {
        ASSERT_EQ(visits[u].load(), 1)
            << "unit " << u << " of " << units << ", " << threads << " threads";
      }
      // At most 16 chunks a thread (the pool's claim flags), and one per unit when that fits.
      EXPECT_LE(std::size_t(context.calls.load()), std::min(units, 16 * threads));
      if (units <= 16 * threads) {
        EXPECT_EQ(std::size_t(context.calls.load()), units);
      }
    }
  }
}

}  // namespace
}  // namespace inbetween::batch
