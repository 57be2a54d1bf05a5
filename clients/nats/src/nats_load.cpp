#include "inbetween/nats/nats_load.h"

#include <nats/nats.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <thread>

#include "inbetween/nats/nats_client.h"
#include "nats_connection.h"

namespace inbetween::nats {

namespace {

using Clock = std::chrono::steady_clock;  // CLOCK_MONOTONIC: the owner stamps frames with it

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
      .count();
}

// The measured window, shared by every watcher: frames received in [start, end) count.
struct Window {
  std::atomic<std::int64_t> start_ns{std::numeric_limits<std::int64_t>::max()};
  std::atomic<std::int64_t> end_ns{std::numeric_limits<std::int64_t>::max()};
  std::atomic<std::uint64_t> received{0};
  bool contains(std::int64_t t) const {
    return t >= start_ns.load(std::memory_order_relaxed) &&
           t < end_ns.load(std::memory_order_relaxed);
  }
};

// One subscription to a character's frames. cnats delivers a subscription's messages one at a
// time, but from a pool thread while the generator reads the counters: hence the mutex.
struct Watcher {
  Window* window = nullptr;
  std::uint32_t max_message_bytes = 0;
  double send_hz = 0.0;
  natsSubscription* subscription = nullptr;

  std::mutex mutex;
  bool any = false;
  std::int64_t first_received_ns = 0;
  std::uint64_t first_sequence = 0, last_sequence = 0, received = 0, bytes = 0;
  std::vector<float> latencies_ms;
  std::size_t latencies_reported = 0;  // for the progress line
  std::uint64_t malformed = 0;
  std::vector<std::uint8_t> buffer;
};

void on_message(natsConnection*, natsSubscription*, natsMsg* raw, void* closure) {
  const std::int64_t received_ns = now_ns();
  const std::unique_ptr<natsMsg, void (*)(natsMsg*)> msg(raw, natsMsg_Destroy);
  Watcher& w = *static_cast<Watcher*>(closure);
  if (!w.window->contains(received_ns)) return;
  const std::lock_guard lock(w.mutex);
  const auto* data = reinterpret_cast<const std::uint8_t*>(natsMsg_GetData(msg.get()));
  const std::size_t size = std::size_t(natsMsg_GetDataLength(msg.get()));
  Result<const protocol::Envelope*> envelope =
      read_nats_message({data, size}, w.max_message_bytes, w.buffer, "a frames subject");
  if (!envelope) {
    ++w.malformed;
    return;
  }
  // A Subscribed (a takeover) needs nothing here: the sequence numbers continue.
  const protocol::PoseFrame* frame = (*envelope)->message_as_PoseFrame();
  if (frame == nullptr) return;
  if (!w.any) {
    w.any = true;
    w.first_received_ns = received_ns;
    w.first_sequence = frame->sequence();
  }
  w.last_sequence = std::max(w.last_sequence, frame->sequence());
  ++w.received;
  w.bytes += size;
  w.latencies_ms.push_back(float(double(received_ns - frame->time_ns()) * 1e-6));
  w.window->received.fetch_add(1, std::memory_order_relaxed);
}


// Sequence gaps so far, over every watcher.
std::uint64_t gaps(std::vector<std::unique_ptr<Watcher>>& watchers) {
  std::uint64_t dropped = 0;
  for (auto& w : watchers) {
    const std::lock_guard lock(w->mutex);
    if (w->any) dropped += (w->last_sequence - w->first_sequence + 1) - w->received;
  }
  return dropped;
}

bool stopped(const NatsLoadOptions& o) {
  return o.stop != nullptr && o.stop->load(std::memory_order_relaxed);
}

// Sleeps until deadline in 50 ms steps, reporting progress about once a second; false when the
// stop flag ended it early.
bool wait_until(Clock::time_point deadline, const NatsLoadOptions& options, Window& window,
                std::vector<std::unique_ptr<Watcher>>& watchers,
                const std::function<void(const load::Progress&)>& on_progress, bool measuring) {
  Clock::time_point next_progress = Clock::now() + std::chrono::seconds(1);
  std::uint64_t received_before = window.received.load();
  while (Clock::now() < deadline) {
    if (stopped(options)) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (measuring && on_progress && Clock::now() >= next_progress) {
      std::vector<float> recent;
      for (auto& w : watchers) {
        const std::lock_guard lock(w->mutex);
        recent.insert(recent.end(), w->latencies_ms.begin() + std::ptrdiff_t(w->latencies_reported),
                      w->latencies_ms.end());
        w->latencies_reported = w->latencies_ms.size();
      }
      const std::uint64_t received = window.received.load();
      const double elapsed_s = double(now_ns() - window.start_ns.load()) * 1e-9;
      on_progress({elapsed_s, double(received - received_before), gaps(watchers),
                   load::summarize(recent).p99_ms});
      received_before = received;
      next_progress += std::chrono::seconds(1);
    }
  }
  return true;
}

}  // namespace

Result<load::LoadReport> run_nats_load(
    const NatsLoadOptions& options, const std::function<void(const load::Progress&)>& on_progress) {
  if (options.characters < 1 || options.watchers_per_character < 1 || options.connections < 1) {
    return make_error("characters, watchers per character and connections must each be ≥ 1");
  }
  if (!(options.seconds > 0.0) || !(options.warmup_s >= 0.0)) {
    return make_error("--seconds must be positive and the warm-up not negative");
  }
  const Duration timeout(std::int64_t(options.connect_timeout_s * 1000.0));
  NatsOptions control_options;
  control_options.servers = options.servers;
  control_options.prefix = options.prefix;
  control_options.client_name = "inbetween-load";
  control_options.connect_timeout = timeout;
  control_options.request_timeout = timeout;
  control_options.max_message_bytes = options.max_message_bytes;
  Result<NatsClient> control = NatsClient::connect(control_options);
  if (!control) return control.error();

  std::vector<std::string> clips = options.clips;
  if (clips.empty()) {
    Result<std::vector<client::ClipInfo>> listed = control->list_clips();
    if (!listed) return listed.error();
    for (const client::ClipInfo& c : *listed) clips.push_back(c.name);
    if (clips.empty()) return make_error("the cluster serves no clips");
  }

  // Deliveries from cnats' pool (a thread per core), not a thread per watcher.
  nats_SetMessageDeliveryPoolSize(int(std::max(1u, std::thread::hardware_concurrency())));
  std::vector<std::shared_ptr<NatsConnection>> connections;
  for (int i = 0; i < options.connections; ++i) {
    Result<std::shared_ptr<NatsConnection>> c =
        NatsConnection::connect(options.servers, "inbetween-load-watchers", timeout,
                                /*global_message_delivery=*/true);
    if (!c) return c.error();
    connections.push_back(std::move(*c));
  }

  // Names unique to this run, so that two generators on one cluster do not collide.
  const std::string stem =
      "load-" + std::to_string(::getpid()) + "-" + std::to_string(now_ns() % 1000000) + "-";
  std::vector<std::string> created;
  Window window;
  std::vector<std::unique_ptr<Watcher>> watchers;
  auto clean_up = [&] {
    for (auto& w : watchers) {
      if (w->subscription != nullptr) {
        natsSubscription_Unsubscribe(w->subscription);
        // Waits for a callback in progress: no delivery touches w after this.
        natsSubscription_Destroy(w->subscription);
        w->subscription = nullptr;
      }
    }
    for (const std::string& name : created) (void)control->remove(name);
  };

  Status failure;
  for (int c = 0; c < options.characters && failure; ++c) {
    client::SubscribeOptions subscribe;
    subscribe.clip = clips[std::size_t(c) % clips.size()];
    subscribe.encoding = options.compact ? client::Encoding::kCompact : client::Encoding::kFloat32;
    Result<Character> character = control->create(subscribe, stem + std::to_string(c));
    if (!character) {
      failure = character.error();
      break;
    }
    created.push_back(character->name);
    const std::string subject = options.prefix + ".character." + character->name + ".frames";
    for (int k = 0; k < options.watchers_per_character; ++k) {
      auto w = std::make_unique<Watcher>();
      w->window = &window;
      w->max_message_bytes = options.max_message_bytes;
      w->send_hz = character->subscription->send_hz;
      const auto& connection = connections[watchers.size() % connections.size()];
      const natsStatus s = natsConnection_Subscribe(&w->subscription, connection->get(),
                                                    subject.c_str(), on_message, w.get());
      if (s != NATS_OK) {
        failure = make_error("subscribing to ", subject, " failed: ", natsStatus_GetText(s));
        break;
      }
      watchers.push_back(std::move(w));
    }
  }
  if (!failure) {
    clean_up();
    return failure.error();
  }
  for (auto& c : connections) natsConnection_FlushTimeout(c->get(), timeout.count());

  const auto subscribed_at = Clock::now();
  const auto warmup =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options.warmup_s));
  const auto measured =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options.seconds));
  load::LoadReport report;
  bool finished = wait_until(subscribed_at + warmup, options, window, watchers, {}, false);
  window.start_ns = now_ns();
  if (finished) {
    finished =
        wait_until(subscribed_at + warmup + measured, options, window, watchers, on_progress, true);
  }
  window.end_ns = now_ns();
  report.interrupted = !finished;
  clean_up();

  report.connections = int(connections.size());
  report.tick_hz = watchers.empty() ? 0.0 : watchers.front()->send_hz;
  const std::int64_t start_ns = std::min(window.start_ns.load(), window.end_ns.load());
  report.seconds = double(window.end_ns - start_ns) * 1e-9;
  std::vector<float> latencies;
  std::uint64_t bytes = 0;
  for (auto& w : watchers) {
    ++report.subscriptions;
    if (w->any) report.frames_expected += w->last_sequence - w->first_sequence + 1;
    report.frames_received += w->received;
    bytes += w->bytes;
    const std::int64_t from = w->any ? w->first_received_ns : start_ns;
    const double span_s = double(std::max<std::int64_t>(0, window.end_ns - from)) * 1e-9;
    report.frames_expected_by_clock += std::uint64_t(std::ceil(span_s * w->send_hz));
    latencies.insert(latencies.end(), w->latencies_ms.begin(), w->latencies_ms.end());
  }
  report.dropped =
      report.frames_expected - std::min(report.frames_expected, report.frames_received);
  report.missing = report.frames_expected_by_clock -
                   std::min(report.frames_expected_by_clock, report.frames_received);
  const double seconds = std::max(report.seconds, 1e-9);
  report.frames_per_second = report.seconds > 0.0 ? double(report.frames_received) / seconds : 0.0;
  report.bytes_per_second = report.seconds > 0.0 ? double(bytes) / seconds : 0.0;
  report.latency = load::summarize(latencies);
  return report;
}

}  // namespace inbetween::nats
