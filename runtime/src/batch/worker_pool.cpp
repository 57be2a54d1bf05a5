#include "inbetween/batch/worker_pool.h"

#include <algorithm>
#include <cassert>
#include <chrono>

#include "layout.h"
#include "sampling_steps.h"

namespace inbetween::batch {

// One run's work, cut into chunks of "units". For a SampleJob an instance is 1 + blocks units
// (unit 0 copies its rest-pose fields, unit 1 + b samples block b), so a big instance spreads over
// every thread; for a LocalToModelJob an instance is one unit; a ChunkFunction says what its units
// are.
//
// Each thread starts on a home range of chunks (thread t of T: the t-th T-th), front to back, then
// takes what is left of the others' from their back ends; a chunk goes to whoever claims its flag
// first. Home ranges keep the same instances and blocks on the same core from run to run, so their
// keys, contexts and outputs stay in that core's cache (with one shared counter they would hop
// between cores every frame), and stealing from the back keeps what moves small and the same.
struct WorkerPool::Work {
  const SampleJob* sample = nullptr;
  const LocalToModelJob* model = nullptr;
  WorkerPool::ChunkFunction function = nullptr;
  void* function_context = nullptr;
  std::size_t total_units = 0;
  std::size_t chunk_units = 1;
  std::size_t chunk_count = 0;
  std::size_t threads = 1;
  std::atomic<std::uint8_t>* claimed = nullptr;  // chunk_count flags, cleared before the run
};

namespace {

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

// How long a thread spins for the next run (or for the workers to finish) before it sleeps:
// back-to-back runs, as in a tick that samples then converts, then pay no wake-up latency.
constexpr auto kSpin = std::chrono::microseconds(50);

std::size_t units_of(const SampleInstance& instance) {
  return 1 + instance.clip->layout().blocks.size();
}

void process(WorkerPool::Work& work, std::size_t home) {
  const detail::KernelTable& kernels = detail::active_kernels();
  const std::size_t count = work.chunk_count;
  const std::size_t per_thread = (count + work.threads - 1) / work.threads;
  const std::size_t start = std::min(home * per_thread, count);
  const std::size_t home_end = std::min(start + per_thread, count);
  std::size_t instance = 0;
  std::size_t instance_first = 0;  // the instance's first unit
  for (std::size_t i = 0; i < count; ++i) {
    // Home chunks forward, then the others backward from just before home (wrapping).
    const std::size_t chunk = start + i < home_end
                                  ? start + i
                                  : (start + 2 * count - 1 - (i - (home_end - start))) % count;
    if (work.claimed[chunk].load(std::memory_order_relaxed) != 0 ||
        work.claimed[chunk].exchange(1, std::memory_order_acq_rel) != 0) {
      continue;
    }
    const std::size_t begin = chunk * work.chunk_units;
    const std::size_t end = std::min(begin + work.chunk_units, work.total_units);
    if (work.function != nullptr) {
      work.function(work.function_context, begin, end, home);
      continue;
    }
    if (work.model != nullptr) {
      for (std::size_t m = begin; m < end; ++m) {
        const ModelInstance& mi = work.model->instances[m];
        kernels.local_to_model(*mi.skeleton, mi.local.data(), mi.model.data());
      }
      continue;
    }
    const std::span<const SampleInstance> instances = work.sample->instances;
    while (begin < instance_first) {  // a chunk before the last one: scan back
      --instance;
      instance_first -= units_of(instances[instance]);
    }
    while (instance_first + units_of(instances[instance]) <= begin) {
      instance_first += units_of(instances[instance]);
      ++instance;
    }
    std::size_t unit = begin;
    while (unit < end) {
      const SampleInstance& si = instances[instance];
      const detail::ClipLayout& layout = si.clip->layout();
      const std::size_t units = 1 + layout.blocks.size();
      std::size_t lo = unit - instance_first;
      const std::size_t hi = std::min(end - instance_first, units);
      if (lo == 0 && hi == units) {
        // The whole instance on this thread (its context is bound already: binding again reads
        // the clip id and returns).
        kernels.sample_instance(si, work.sample->rotation_blend, work.sample->outputs);
      } else {
        const detail::InstanceRun run =
            detail::begin_instance(layout, si, work.sample->rotation_blend, false);
        if (lo == 0) {
          // Split across threads: only the rest-pose fields no other thread writes.
          if (detail::claim_rest(work.sample->outputs, si.context->cursors().rest_written,
                                 run.local)) {
            detail::copy_rest_exact(layout, run.local);
          }
          lo = 1;
        }
        if (lo < hi) kernels.sample_blocks(layout, lo - 1, hi - 1, run);
      }
      unit = instance_first + hi;
      if (hi == units) {
        instance_first += units;
        ++instance;
      }
    }
  }
}

}  // namespace

WorkerPool::WorkerPool(std::size_t threads)
    : claimed_(std::make_unique<std::atomic<std::uint8_t>[]>(kChunksPerThread * threads)) {
  assert(threads >= 1);
  workers_.reserve(threads - 1);
  for (std::size_t i = 1; i < threads; ++i) workers_.emplace_back([this, i] { worker_main(i); });
}

namespace {

constexpr std::uint64_t kGateOpen = std::uint64_t(1) << 31;
constexpr std::uint64_t kGateCount = kGateOpen - 1;

// Spins on `load` until it differs from `old` or kSpin passes, then waits on the atomic.
template <class Atomic>
std::uint32_t wait_change(Atomic& atomic, std::uint32_t old) {
  std::uint32_t now = atomic.load(std::memory_order_acquire);
  if (now != old) return now;
  const auto until = std::chrono::steady_clock::now() + kSpin;
  for (int i = 0; now == old; ++i) {
    cpu_relax();
    now = atomic.load(std::memory_order_acquire);
    if ((i & 63) == 63 && std::chrono::steady_clock::now() > until) break;
  }
  while (now == old) {
    atomic.wait(old, std::memory_order_acquire);
    now = atomic.load(std::memory_order_acquire);
  }
  return now;
}

}  // namespace

WorkerPool::~WorkerPool() {
  stop_.store(true, std::memory_order_relaxed);
  epoch_.fetch_add(1, std::memory_order_release);
  epoch_.notify_all();
  for (std::thread& worker : workers_) worker.join();
}

void WorkerPool::worker_main(std::size_t home) {
  std::uint32_t seen = 0;
  for (;;) {
    seen = wait_change(epoch_, seen);
    if (stop_.load(std::memory_order_relaxed)) return;
    // Get in while the gate of this run is open, or miss the run.
    std::uint64_t gate = gate_.load(std::memory_order_acquire);
    bool in = false;
    while ((gate >> 32) == seen && (gate & kGateOpen) != 0) {
      if (gate_.compare_exchange_weak(gate, gate + 1, std::memory_order_acq_rel)) {
        in = true;
        break;
      }
    }
    if (!in) continue;
    process(*work_, home);
    done_.fetch_add(1, std::memory_order_release);
    done_.notify_one();
  }
}

void WorkerPool::dispatch(Work& work) {
  work.threads = thread_count();
  work.chunk_count = (work.total_units + work.chunk_units - 1) / work.chunk_units;
  assert(work.chunk_count <= kChunksPerThread * work.threads);
  work.claimed = claimed_.get();
  for (std::size_t c = 0; c < work.chunk_count; ++c) {
    work.claimed[c].store(0, std::memory_order_relaxed);
  }
  if (workers_.empty()) {
    process(work, 0);
    return;
  }
  work_ = &work;
  done_.store(0, std::memory_order_relaxed);
  const std::uint32_t epoch = epoch_.load(std::memory_order_relaxed) + 1;
  gate_.store((std::uint64_t(epoch) << 32) | kGateOpen, std::memory_order_release);
  epoch_.store(epoch, std::memory_order_release);
  epoch_.notify_all();
  process(work, 0);
  // Every chunk is taken: close the gate, then wait for the workers that got in.
  const std::uint32_t in =
      std::uint32_t(gate_.fetch_and(~kGateOpen, std::memory_order_acq_rel) & kGateCount);
  std::uint32_t done = done_.load(std::memory_order_acquire);
  while (done != in) done = wait_change(done_, done);
  work_ = nullptr;
}

void WorkerPool::run(const SampleJob& job) {
  assert(job.validate().ok());
  Work work;
  work.sample = &job;
  for (const SampleInstance& instance : job.instances) {
    // Here, before any thread samples it, since the threads of a big instance share its context.
    detail::bind_context(*instance.context, instance.clip->layout());
    work.total_units += units_of(instance);
  }
  // About 16 chunks per thread: enough to even out a thread that gets less CPU, few enough that
  // handing them out costs nothing next to sampling them.
  work.chunk_units = std::max<std::size_t>(8, work.total_units / (16 * thread_count()) + 1);
  static_assert(kChunksPerThread >= 17);
  dispatch(work);
}

void WorkerPool::run(const LocalToModelJob& job) {
  assert(job.validate().ok());
  Work work;
  work.model = &job;
  work.total_units = job.instances.size();
  work.chunk_units = std::max<std::size_t>(1, work.total_units / (16 * thread_count()) + 1);
  dispatch(work);
}

void WorkerPool::run(std::size_t units, ChunkFunction fn, void* context) {
  if (units == 0) return;
  Work work;
  work.function = fn;
  work.function_context = context;
  work.total_units = units;
  const std::size_t max_chunks = 16 * thread_count();
  work.chunk_units = (units + max_chunks - 1) / max_chunks;
  dispatch(work);
}

}  // namespace inbetween::batch
