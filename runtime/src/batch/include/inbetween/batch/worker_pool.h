// A fixed pool of threads for large batches, created once at start-up. The calling thread works
// too, so a pool of N threads starts N − 1 workers. Between runs the workers spin briefly, then
// sleep (an atomic wait). A run is cut into chunks; each thread starts on chunks of its own (the
// same ones every run, so their data stays in its core's cache) and then takes whatever the others
// have not claimed yet, so a thread that gets less CPU does less of the job, and one that is not
// running at all is not waited for.
// No allocation, lock or exception in a run.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <thread>
#include <vector>

#include "inbetween/batch/local_to_model_job.h"
#include "inbetween/batch/sample_job.h"

namespace inbetween::batch {

class WorkerPool {
 public:
  // threads ≥ 1 (1: everything runs on the caller). Starts threads − 1 workers.
  explicit WorkerPool(std::size_t threads);
  ~WorkerPool();  // stops and joins the workers
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // The threads a run uses, the caller included.
  std::size_t thread_count() const { return workers_.size() + 1; }

  // Runs the job across the pool and returns when all of it is done. Large instances are split
  // into chunks of blocks, so even one big skeleton uses every thread. The job must be valid
  // (validate()). One run at a time: run() must not be called from two threads at once.
  void run(const SampleJob& job);
  void run(const LocalToModelJob& job);
  // Runs fn(context, begin, end, thread) over the units [0, units) in chunks across the pool,
  // the same way, and returns when every unit is done: other per-tick work a caller spreads over
  // the same threads (the server's encoding and socket writes). thread (0: the caller, else
  // 1 … thread_count() − 1) says which thread runs the chunk, for scratch of its own: no two
  // chunks of one thread run at once. fn must not throw; units ≤ 16 × thread_count() gives each
  // unit a chunk of its own.
  using ChunkFunction = void (*)(void* context, std::size_t begin, std::size_t end,
                                 std::size_t thread);
  void run(std::size_t units, ChunkFunction fn, void* context);

  // Internal: what one run shares with the workers.
  struct Work;

 private:
  void worker_main(std::size_t home);
  void dispatch(Work& work);

  std::vector<std::thread> workers_;
  // A run: the caller bumps epoch_ (workers wait on it) and opens gate_; a worker takes part only
  // if it gets through the gate while it is open, so a worker that the OS has not scheduled in
  // time simply misses the run instead of holding it up. The caller closes the gate once every
  // chunk is taken and waits only for the workers that got in (done_ counts them out).
  // epoch_ and done_ are 32-bit so that waiting on them is a plain futex wait.
  std::atomic<std::uint32_t> epoch_{0};
  std::atomic<std::uint64_t> gate_{0};  // epoch << 32 | open bit << 31 | workers that got in
  std::atomic<std::uint32_t> done_{0};
  std::atomic<bool> stop_{false};
  Work* work_ = nullptr;  // published by gate_ (release/acquire)
  // One flag per chunk of a run, claimed by the thread that samples it (sized at start-up).
  static constexpr std::size_t kChunksPerThread = 32;
  std::unique_ptr<std::atomic<std::uint8_t>[]> claimed_;
};

}  // namespace inbetween::batch
