#include "inbetween/load/load_generator.h"

#include <algorithm>
#include <atomic>
#include <asio.hpp>
#include <asio/experimental/as_tuple.hpp>
#include <asio/experimental/awaitable_operators.hpp>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <deque>
#include <mutex>
#include <optional>
#include <thread>

#include "inbetween/protocol/host_port.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/websocket/frame.h"

namespace inbetween::load {

namespace {

namespace proto = inbetween::protocol;
using asio::ip::tcp;
using namespace asio::experimental::awaitable_operators;
using Clock = std::chrono::steady_clock;  // CLOCK_MONOTONIC: the server stamps frames with it
constexpr auto use_tuple = asio::experimental::as_tuple(asio::use_awaitable);

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
      .count();
}

struct SubscriptionCounters {
  std::uint32_t id = 0;
  double send_hz = 0.0;  // from Subscribed: frames per second the server means to send
  bool any = false;
  std::int64_t first_received_ns = 0;  // the first frame in the window
  std::uint64_t first_sequence = 0;
  std::uint64_t last_sequence = 0;
  std::uint64_t received = 0;
};

// The request ids of the two Pings that bracket the measured window.
constexpr std::uint32_t kStartPing = 3;
constexpr std::uint32_t kEndPing = 4;

// What the connections of one receiving thread measured. Its thread holds the lock while it
// dispatches what one read brought (not per frame), so the progress report can read it between.
struct Tally {
  std::mutex mutex;
  std::vector<float> latencies_ms;
  std::uint64_t bytes = 0;
  std::uint64_t received = 0;
};

// What every connection shares, on every receiving thread. The window is set once, by the
// control thread, before the Ping that opens it.
struct Measurement {
  std::atomic<std::int64_t> window_start_ns{0};
  std::atomic<std::int64_t> window_end_ns{0};
  std::atomic<bool> stopping{false};
  std::deque<Tally> tallies;  // one per receiving thread

  bool in_window(std::int64_t t) const {
    return t >= window_start_ns.load(std::memory_order_relaxed) &&
           t < window_end_ns.load(std::memory_order_relaxed);
  }
  bool failed() const { return failed_.load(std::memory_order_acquire); }
  // The first fatal problem (read once every thread has stopped).
  const std::optional<std::string>& failure() const { return failure_; }
  void fail(std::string message) {
    const std::lock_guard lock(failure_mutex_);
    if (!failure_ && !stopping.load()) {
      failure_ = std::move(message);
      failed_.store(true, std::memory_order_release);
    }
  }

 private:
  std::mutex failure_mutex_;
  std::optional<std::string> failure_;
  std::atomic<bool> failed_{false};
};

// One connection. Its socket, reader and writes live on its receiving thread's io_context; the
// control coroutine (run(), on the first thread) reads only what is atomic here, and the rest
// after every thread has stopped, except the first connection's replies (the first connection is
// on the control thread).
class Connection {
 public:
  Connection(asio::io_context& io, Measurement& m, Tally& tally, std::uint32_t max_bytes,
             std::uint32_t seed)
      : socket_(io), m_(m), tally_(tally), max_bytes_(max_bytes), mask_state_(seed | 1u) {}

  tcp::socket& socket() { return socket_; }
  Tally& tally() { return tally_; }
  std::size_t subscribed() const { return subscribed_.load(std::memory_order_acquire); }
  // Under tally().mutex, or once the threads have stopped.
  std::span<const SubscriptionCounters> subscriptions() const { return subs_; }
  double tick_hz() const { return tick_hz_.load(std::memory_order_relaxed); }
  bool welcomed() const { return welcomed_.load(std::memory_order_acquire); }
  // The server's figures from the Pong to the Ping with request id kStartPing or kEndPing.
  const std::optional<ServerFigures>& server_figures(std::uint32_t ping) const {
    return ping == kStartPing ? server_at_start_ : server_at_end_;
  }
  const std::vector<std::string>& listed_clips() const { return listed_; }
  bool listed() const { return list_done_; }

  // Sends a message from any thread: the write runs on the connection's own thread.
  asio::awaitable<void> send(std::vector<std::uint8_t> bytes) {
    auto write = asio::co_spawn(socket_.get_executor(), write_now(std::move(bytes)),
                                asio::use_awaitable);
    co_await std::move(write);
  }

  // The WebSocket opening handshake on the connected socket; false (with m_ failed) when the
  // server does not switch protocols.
  asio::awaitable<bool> open_websocket(const std::string& host_port, const std::string& path) {
    websocket_ = true;
    const std::string request = "GET " + path + " HTTP/1.1\r\nHost: " + host_port +
                                "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                                "Sec-WebSocket-Key: aW5iZXR3ZWVuLWxvYWQtMQ==\r\n"
                                "Sec-WebSocket-Version: 13\r\n\r\n";
    auto [wec, wn] = co_await asio::async_write(socket_, asio::buffer(request), use_tuple);
    std::string head;
    auto [ec, n] = co_await asio::async_read_until(socket_, asio::dynamic_buffer(head, 16 * 1024),
                                                   "\r\n\r\n", use_tuple);
    if (wec || ec || !head.starts_with("HTTP/1.1 101")) {
      m_.fail("no WebSocket at " + host_port + path + ": " +
              (wec || ec ? (wec ? wec : ec).message() : head.substr(0, head.find('\r'))));
      co_return false;
    }
    already_read_.assign(head.begin() + std::ptrdiff_t(n), head.end());
    co_return true;
  }

  // Reads and dispatches messages until the socket closes or the run stops.
  // (On the connection's thread, as every read and write of its socket.) One read takes
  // whatever the socket holds (a tick's frames for this connection, usually), so the generator
  // spends a system call per burst rather than two per message, and measures the server rather
  // than itself. Every message of a read shares that read's receive time.
  asio::awaitable<void> read_loop() {
    if (websocket_) {
      co_await read_websocket();
      co_return;
    }
    constexpr std::size_t kPrefix = proto::kSizePrefixBytes;
    std::vector<std::uint8_t> buffer(256 * 1024);
    std::vector<std::uint8_t> aligned;  // for a message that does not start 8-byte aligned
    std::size_t begin = 0, end = 0;
    for (;;) {
      auto [ec, n] = co_await socket_.async_read_some(
          asio::buffer(buffer.data() + end, buffer.size() - end), use_tuple);
      if (ec) {
        if (!m_.stopping) m_.fail("the server closed a connection: " + ec.message());
        co_return;
      }
      const std::int64_t received_ns = now_ns();
      end += n;
      std::size_t needed = kPrefix;
      const std::lock_guard lock(tally_.mutex);
      while (end - begin >= kPrefix) {
        const std::uint32_t size = proto::read_size_prefix(
            std::span<const std::uint8_t, kPrefix>(buffer.data() + begin, kPrefix));
        if (size > max_bytes_) {
          m_.fail("the server announced a message of " + std::to_string(size) +
                  " bytes, above the limit of " + std::to_string(max_bytes_));
          co_return;
        }
        needed = kPrefix + size;
        if (end - begin < needed) break;
        std::span<const std::uint8_t> message(buffer.data() + begin, needed);
        if (reinterpret_cast<std::uintptr_t>(message.data()) % 8 != 0) {
          aligned.assign(message.begin(), message.end());
          message = aligned;
        }
        Result<const proto::Envelope*> envelope = proto::verify_envelope(message);
        if (!envelope) {
          m_.fail("a message from the server is malformed: " + envelope.error().message);
          co_return;
        }
        dispatch(**envelope, needed, received_ns);
        begin += needed;
        needed = kPrefix;
      }
      // Keep the unread tail at the front, with room for the rest of its message.
      if (begin > 0) std::memmove(buffer.data(), buffer.data() + begin, end - begin);
      end -= begin;
      begin = 0;
      if (buffer.size() < needed) buffer.resize(needed);
    }
  }

 private:
  // The size-prefixed message as one masked binary frame, as a client must send it.
  std::vector<std::uint8_t> websocket_frame(const std::vector<std::uint8_t>& prefixed) {
    const std::span<const std::uint8_t> body =
        std::span(prefixed).subspan(proto::kSizePrefixBytes);
    // xorshift32: the key only has to vary (RFC 6455 wants it unpredictable to a browser's page,
    // which a load generator has no use for).
    mask_state_ ^= mask_state_ << 13;
    mask_state_ ^= mask_state_ >> 17;
    mask_state_ ^= mask_state_ << 5;
    const std::array<std::uint8_t, 4> key{std::uint8_t(mask_state_), std::uint8_t(mask_state_ >> 8),
                                          std::uint8_t(mask_state_ >> 16),
                                          std::uint8_t(mask_state_ >> 24)};
    return websocket::whole_frame(websocket::Opcode::kBinary, body, &key);
  }

  // read_loop for a WebSocket: each binary message gets its size prefix back in the reader's
  // headroom, so it is verified and dispatched as a TCP message. Counted bytes include the frame
  // header, as the TCP figures include the prefix.
  asio::awaitable<void> read_websocket() {
    websocket::ReaderLimits limits;
    limits.max_message_bytes = max_bytes_;
    limits.require_masked = false;
    limits.headroom = proto::kSizePrefixBytes;
    websocket::FrameReader reader(limits);
    std::vector<std::uint8_t> buffer(256 * 1024);
    std::span<const std::uint8_t> input = already_read_;
    std::int64_t received_ns = now_ns();
    for (;;) {
      if (input.empty()) {
        auto [ec, n] = co_await socket_.async_read_some(asio::buffer(buffer), use_tuple);
        if (ec) {
          if (!m_.stopping) m_.fail("the server closed a connection: " + ec.message());
          co_return;
        }
        received_ns = now_ns();
        input = std::span<const std::uint8_t>(buffer.data(), n);
      }
      const std::lock_guard lock(tally_.mutex);
      websocket::Event event;
      input = input.subspan(reader.read(input, event));
      using Kind = websocket::Event::Kind;
      if (event.kind == Kind::kClose || event.kind == Kind::kError || event.kind == Kind::kText) {
        if (!m_.stopping) {
          m_.fail("the WebSocket ended: " + (event.kind == Kind::kClose
                                                 ? "Close " + std::to_string(unsigned(event.code))
                                                 : event.reason));
        }
        co_return;
      }
      if (event.kind != Kind::kMessage) continue;
      std::span<std::uint8_t> message = reader.message_with_headroom();
      const std::size_t body = message.size() - proto::kSizePrefixBytes;
      flatbuffers::WriteScalar<flatbuffers::uoffset_t>(message.data(), flatbuffers::uoffset_t(body));
      Result<const proto::Envelope*> envelope =
          proto::verify_envelope(std::span<const std::uint8_t>(message.data(), message.size()));
      if (!envelope) {
        m_.fail("a message from the server is malformed: " + envelope.error().message);
        co_return;
      }
      const std::size_t header = body < 126 ? 2 : body < 65536 ? 4 : 10;
      dispatch(**envelope, header + body, received_ns);
    }
  }

  // Under tally_.mutex.
  void dispatch(const proto::Envelope& envelope, std::size_t bytes, std::int64_t received_ns) {
    switch (envelope.message_type()) {
      case proto::Message::PoseFrame:
        return on_frame(*envelope.message_as_PoseFrame(), bytes, received_ns);
      case proto::Message::Welcome:
        tick_hz_.store(envelope.message_as_Welcome()->tick_hz(), std::memory_order_relaxed);
        welcomed_.store(true, std::memory_order_release);
        return;
      case proto::Message::ClipList: {
        const auto* clips = envelope.message_as_ClipList()->clips();
        if (clips) {
          for (const auto* clip : *clips) {
            if (clip->name()) listed_.push_back(clip->name()->str());
          }
        }
        list_done_ = true;
        return;
      }
      case proto::Message::Subscribed: {
        const auto* s = envelope.message_as_Subscribed();
        if (s->reason() == proto::SubscribedReason::Subscribed) {
          subs_.push_back({s->subscription_id(), s->send_hz() > 0.0 ? s->send_hz() : tick_hz()});
          subscribed_.store(subs_.size(), std::memory_order_release);
        }
        return;
      }
      case proto::Message::Pong: {
        ServerFigures figures;
        if (const auto* stats = envelope.message_as_Pong()->stats()) {
          figures.present = true;
          figures.tick_time_p50_us = stats->tick_time_p50_us();
          figures.tick_time_p99_us = stats->tick_time_p99_us();
          figures.tick_time_max_us = stats->tick_time_max_us();
          figures.frames_dropped = stats->frames_dropped();
          figures.ticks_skipped = stats->ticks_skipped();
        }
        if (envelope.request_id() == kStartPing) server_at_start_ = figures;
        if (envelope.request_id() == kEndPing) server_at_end_ = figures;
        return;
      }
      case proto::Message::Error: {
        const auto* e = envelope.message_as_Error();
        m_.fail("the server answered with " + proto::error_code_name(e->code()) + ": " +
                (e->message() ? e->message()->str() : std::string()));
        return;
      }
      default:
        return;  // other answers and unknown tags carry nothing to measure
    }
  }

  void on_frame(const proto::PoseFrame& frame, std::size_t bytes, std::int64_t received_ns) {
    if (!m_.in_window(received_ns)) return;
    auto sub = std::find_if(subs_.begin(), subs_.end(), [&](const SubscriptionCounters& s) {
      return s.id == frame.subscription_id();
    });
    if (sub == subs_.end()) return;
    if (!sub->any) {
      sub->any = true;
      sub->first_received_ns = received_ns;
      sub->first_sequence = frame.sequence();
    }
    sub->last_sequence = std::max(sub->last_sequence, frame.sequence());
    ++sub->received;
    ++tally_.received;
    tally_.bytes += bytes;
    tally_.latencies_ms.push_back(float(double(received_ns - frame.time_ns()) * 1e-6));
  }

  asio::awaitable<void> write_now(std::vector<std::uint8_t> bytes) {
    if (websocket_) bytes = websocket_frame(bytes);
    auto [ec, n] = co_await asio::async_write(socket_, asio::buffer(bytes), use_tuple);
    if (ec) m_.fail("write failed: " + ec.message());
  }

  tcp::socket socket_;
  Measurement& m_;
  Tally& tally_;
  std::uint32_t max_bytes_;
  bool websocket_ = false;
  std::uint32_t mask_state_;
  std::vector<std::uint8_t> already_read_;  // what the upgrade's response read past its head
  std::atomic<double> tick_hz_{0.0};
  std::atomic<bool> welcomed_{false};
  std::atomic<std::size_t> subscribed_{0};
  bool list_done_ = false;
  std::vector<std::string> listed_;
  std::vector<SubscriptionCounters> subs_;
  std::optional<ServerFigures> server_at_start_;
  std::optional<ServerFigures> server_at_end_;
};

std::vector<std::uint8_t> hello_message() {
  flatbuffers::FlatBufferBuilder b;
  auto hello = proto::CreateHelloDirect(b, proto::kProtocolMajor, proto::kProtocolMinor,
                                        "inbetween-load/0.1");
  return proto::encode_envelope(b, 1, hello);
}

std::vector<std::uint8_t> list_message() {
  flatbuffers::FlatBufferBuilder b;
  return proto::encode_envelope(b, 2, proto::CreateListClips(b));
}

std::vector<std::uint8_t> subscribe_message(const std::string& clip, std::uint32_t request_id,
                                            bool compact) {
  flatbuffers::FlatBufferBuilder b;
  const auto name = b.CreateString(clip);
  proto::SubscribeBuilder request(b);
  request.add_clip(name);
  if (compact) request.add_encoding(proto::Encoding::Compact);
  const auto subscribe = request.Finish();
  return proto::encode_envelope(b, request_id, subscribe);
}

std::vector<std::uint8_t> ping_message(std::uint32_t request_id) {
  flatbuffers::FlatBufferBuilder b;
  return proto::encode_envelope(b, request_id, proto::CreatePing(b, now_ns()));
}

bool stop_requested(const LoadOptions& options) {
  return options.stop != nullptr && options.stop->load(std::memory_order_relaxed);
}

// Waits until the instant end_ns (the now_ns() clock), in steps short enough to notice a stop
// request or a failure soon; false when one of those cut the wait short.
asio::awaitable<bool> sleep_until(std::int64_t end_ns, const LoadOptions& options,
                                  const Measurement& m) {
  constexpr std::int64_t kStepNs = 50'000'000;
  asio::steady_timer timer(co_await asio::this_coro::executor);
  for (std::int64_t t = now_ns(); t < end_ns; t = now_ns()) {
    if (m.failed() || stop_requested(options)) co_return false;
    timer.expires_after(std::chrono::nanoseconds(std::min(kStepNs, end_ns - t)));
    co_await timer.async_wait(use_tuple);
  }
  co_return !m.failed() && !stop_requested(options);
}

// Waits until done() holds, the run failed, or the deadline passes (checked every millisecond).
template <class Done>
asio::awaitable<bool> wait_until(Done done, const Measurement& m, Clock::time_point deadline) {
  asio::steady_timer timer(co_await asio::this_coro::executor);
  while (!done()) {
    if (m.failed() || Clock::now() > deadline) co_return false;
    timer.expires_after(std::chrono::milliseconds(1));
    co_await timer.async_wait(use_tuple);
  }
  co_return true;
}


// Connects, upgrades to a WebSocket when asked, starts the reader and says Hello: on the
// connection's own thread (run it there with co_spawn). False, with m failed, when it cannot.
asio::awaitable<bool> open_connection(Connection& connection, const tcp::resolver::results_type& endpoints,
                                      const LoadOptions& options, Clock::duration timeout,
                                      Measurement& m) {
  auto executor = co_await asio::this_coro::executor;
  asio::steady_timer timer(executor, timeout);
  auto result = co_await (asio::async_connect(connection.socket(), endpoints, use_tuple) ||
                          timer.async_wait(use_tuple));
  if (result.index() == 1) {
    m.fail("timed out connecting to " + options.host + ":" + std::to_string(options.port));
    co_return false;
  }
  if (auto [ec, ep] = std::get<0>(result); ec) {
    m.fail("cannot connect to " + options.host + ":" + std::to_string(options.port) + ": " +
           ec.message());
    co_return false;
  }
  connection.socket().set_option(tcp::no_delay(true));
  if (!options.websocket_path.empty() &&
      !co_await connection.open_websocket(proto::host_port_text(options.host, options.port),
                                          options.websocket_path)) {
    co_return false;
  }
  asio::co_spawn(executor, connection.read_loop(), asio::detached);
  co_await connection.send(hello_message());
  co_return true;
}

// Room for every latency the window will bring, claimed and touched before it opens. A vector
// that doubled mid-run would copy megabytes and fault in fresh pages on a receiving thread, and at
// 10,000 subscriptions that stall (tens of milliseconds, both threads at once, as they fill at the
// same rate) was the worst latency measured, and took the CPU the server's own threads wanted.
void reserve_latencies(const LoadOptions& options,
                       const std::vector<std::unique_ptr<Connection>>& connections,
                       Measurement& m) {
  for (Tally& tally : m.tallies) {
    const std::lock_guard lock(tally.mutex);  // its thread writes its connections' counters
    double frames = 0.0;
    for (const auto& c : connections) {
      if (&c->tally() != &tally) continue;
      for (const SubscriptionCounters& s : c->subscriptions()) frames += s.send_hz * options.seconds;
    }
    // At most 256 MiB a thread up front (3.7 minutes of 10,000 subscriptions on two threads): a
    // longer run grows the record as it goes, as every run did before.
    constexpr double kMostUpFront = double(std::size_t(64) << 20);
    const auto wanted = std::size_t(std::min(frames * 1.05 + 1024.0, kMostUpFront));
    const std::size_t kept = tally.latencies_ms.size();
    tally.latencies_ms.resize(kept + wanted);  // writes every page now, not one a frame later
    tally.latencies_ms.resize(kept);
  }
}

// The control coroutine, on the first receiving thread: connects (connection c on thread
// c mod threads), subscribes, measures the window and collects the server's figures.
asio::awaitable<void> run(const LoadOptions& options, Measurement& m,
                          std::span<asio::io_context> threads,
                          std::vector<std::unique_ptr<Connection>>& connections,
                          const std::function<void(const Progress&)>& on_progress,
                          LoadReport& report) {
  auto executor = co_await asio::this_coro::executor;
  tcp::resolver resolver(executor);
  auto [rec, endpoints] =
      co_await resolver.async_resolve(options.host, std::to_string(options.port), use_tuple);
  if (rec) {
    m.fail("cannot resolve " + options.host + ": " + rec.message());
    co_return;
  }
  const auto timeout = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(options.connect_timeout_s));

  for (int c = 0; c < options.connections; ++c) {
    const std::size_t thread = std::size_t(c) % threads.size();
    auto connection = std::make_unique<Connection>(threads[thread], m, m.tallies[thread],
                                                   options.max_message_bytes, std::uint32_t(c) + 1);
    auto open = asio::co_spawn(threads[thread],
                               open_connection(*connection, endpoints, options, timeout, m),
                               asio::use_awaitable);
    const bool opened = co_await std::move(open);
    connections.push_back(std::move(connection));
    if (!opened) co_return;
  }

  const Clock::time_point deadline = Clock::now() + timeout;
  Connection& first = *connections.front();
  if (!co_await wait_until([&] { return first.welcomed(); }, m, deadline)) {
    m.fail("no Welcome from the server within the timeout");
    co_return;
  }
  std::vector<std::string> clips = options.clips;
  if (clips.empty()) {
    co_await first.send(list_message());
    if (!co_await wait_until([&] { return first.listed(); }, m, deadline)) co_return;
    clips = first.listed_clips();
    if (clips.empty()) {
      m.fail("the server lists no clips");
      co_return;
    }
  }

  // Subscribe round-robin over the clips, every connection's requests pipelined.
  std::size_t next_clip = 0;
  for (int s = 0; s < options.subscriptions_per_connection; ++s) {
    for (auto& connection : connections) {
      co_await connection->send(subscribe_message(clips[next_clip++ % clips.size()],
                                                  std::uint32_t(100 + s), options.compact));
    }
  }
  const std::size_t wanted = std::size_t(options.subscriptions_per_connection);
  const bool all_subscribed = co_await wait_until(
      [&] {
        return std::all_of(connections.begin(), connections.end(),
                           [&](const auto& c) { return c->subscribed() >= wanted && c->welcomed(); });
      },
      m, Clock::now() + timeout + std::chrono::seconds(options.connections / 100));
  if (!all_subscribed) {
    m.fail("not every subscription was confirmed in time");
    co_return;
  }

  reserve_latencies(options, connections, m);
  const std::int64_t start = now_ns() + std::int64_t(options.warmup_s * 1e9);
  const std::int64_t end = start + std::int64_t(options.seconds * 1e9);
  m.window_end_ns.store(end);
  m.window_start_ns.store(start);
  auto window_end = [&] { return m.window_end_ns.load(); };
  // A stop during the warm-up leaves an empty window; one while measuring ends it there.
  auto stop_now = [&] {
    report.interrupted = true;
    m.window_end_ns.store(std::max(start, std::min(window_end(), now_ns())));
  };
  if (!co_await sleep_until(start, options, m)) {
    if (m.failed()) co_return;
    stop_now();
  }
  // The server's counters as the window opens; its answer is read while frames are measured.
  co_await first.send(ping_message(kStartPing));
  // Per receiving thread, the frames counted at the last progress report.
  std::vector<std::uint64_t> last_received(m.tallies.size(), 0);
  std::int64_t last_ns = start;
  while (!report.interrupted && now_ns() < window_end()) {
    const bool slept =
        co_await sleep_until(std::min(last_ns + 1'000'000'000, window_end()), options, m);
    if (m.failed()) co_return;
    if (!slept) stop_now();
    if (on_progress) {
      const std::int64_t t = std::min(now_ns(), window_end());
      // Every tally locked at once (in order): a consistent second of every thread.
      std::vector<std::unique_lock<std::mutex>> locks;
      for (Tally& tally : m.tallies) locks.emplace_back(tally.mutex);
      std::vector<float> recent;
      std::uint64_t received = 0;
      std::size_t thread = 0;
      for (Tally& tally : m.tallies) {
        const std::size_t fresh = std::min<std::size_t>(tally.latencies_ms.size(),
                                                        tally.received - last_received[thread]);
        recent.insert(recent.end(), tally.latencies_ms.end() - std::ptrdiff_t(fresh),
                      tally.latencies_ms.end());
        received += tally.received - last_received[thread];
        last_received[thread++] = tally.received;
      }
      std::uint64_t dropped = 0;
      for (const auto& c : connections) {
        for (const auto& s : c->subscriptions()) {
          if (s.any) dropped += s.last_sequence - s.first_sequence + 1 - s.received;
        }
      }
      locks.clear();
      const LatencySummary l = summarize(recent);
      on_progress({double(t - start) * 1e-9,
                   double(received) / std::max(1e-9, double(t - last_ns) * 1e-9), dropped,
                   l.p99_ms});
      last_ns = t;
    } else {
      last_ns = std::min(now_ns(), window_end());
    }
  }

  // The server's own figures, and how its counters grew while this run measured.
  co_await first.send(ping_message(kEndPing));
  (void)co_await wait_until([&] { return first.server_figures(kEndPing).has_value(); }, m,
                            Clock::now() + timeout);
  if (first.server_figures(kEndPing)) {
    report.server = *first.server_figures(kEndPing);
    if (const auto& at_start = first.server_figures(kStartPing)) {
      report.server.frames_dropped_during_run =
          report.server.frames_dropped -
          std::min(report.server.frames_dropped, at_start->frames_dropped);
      report.server.ticks_skipped_during_run =
          report.server.ticks_skipped -
          std::min(report.server.ticks_skipped, at_start->ticks_skipped);
    }
  }
  report.tick_hz = first.tick_hz();
}

}  // namespace

Result<LoadReport> run_load(const LoadOptions& options,
                            const std::function<void(const Progress&)>& on_progress) {
  if (options.connections < 1 || options.subscriptions_per_connection < 1) {
    return make_error("--connections and --subscriptions-per-connection must be at least 1");
  }
  if (options.threads < 1) return make_error("--threads must be at least 1");
  if (!(options.seconds > 0.0) || !(options.warmup_s >= 0.0)) {
    return make_error("--seconds must be positive and the warm-up not negative");
  }
  // One io_context per receiving thread; the first also runs the control coroutine.
  const std::size_t thread_count =
      std::size_t(std::clamp(options.threads, 1, options.connections));
  std::vector<asio::io_context> threads(thread_count);
  Measurement m;
  m.tallies.resize(thread_count);
  std::vector<std::unique_ptr<Connection>> connections;
  LoadReport report;
  using WorkGuard = asio::executor_work_guard<asio::io_context::executor_type>;
  std::vector<WorkGuard> keep_running;
  for (std::size_t t = 1; t < thread_count; ++t) keep_running.emplace_back(threads[t].get_executor());
  std::vector<std::thread> receivers;
  for (std::size_t t = 1; t < thread_count; ++t) {
    receivers.emplace_back([&io = threads[t]] { io.run(); });
  }
  asio::co_spawn(threads[0], run(options, m, threads, connections, on_progress, report),
                 [&](std::exception_ptr e) {
                   if (e) m.fail("internal error in the load generator");
                   m.stopping = true;
                   // Each socket is closed on its own thread, which then runs out of work.
                   for (auto& c : connections) {
                     asio::post(c->socket().get_executor(), [&socket = c->socket()] {
                       asio::error_code ignored;
                       socket.close(ignored);
                     });
                   }
                   keep_running.clear();
                 });
  threads[0].run();
  for (std::thread& receiver : receivers) receiver.join();
  if (m.failure()) return Error{*m.failure()};

  // Every thread has stopped: the tallies and the connections' counters are still.
  std::vector<float> latencies_ms;
  std::uint64_t received = 0, bytes = 0;
  for (Tally& tally : m.tallies) {
    latencies_ms.insert(latencies_ms.end(), tally.latencies_ms.begin(), tally.latencies_ms.end());
    received += tally.received;
    bytes += tally.bytes;
  }
  const std::int64_t window_start_ns = m.window_start_ns.load();
  const std::int64_t window_end_ns = m.window_end_ns.load();
  report.connections = options.connections;
  report.seconds = double(window_end_ns - window_start_ns) * 1e-9;
  for (const auto& c : connections) {
    for (const auto& s : c->subscriptions()) {
      ++report.subscriptions;
      if (s.any) report.frames_expected += s.last_sequence - s.first_sequence + 1;
      // The ticks from its first frame (which counts) to the window's end, at its send rate.
      const std::int64_t from = s.any ? s.first_received_ns : window_start_ns;
      const double span_s = double(std::max<std::int64_t>(0, window_end_ns - from)) * 1e-9;
      report.frames_expected_by_clock += std::uint64_t(std::ceil(span_s * s.send_hz));
    }
  }
  report.frames_received = received;
  report.dropped = report.frames_expected - std::min(report.frames_expected, received);
  report.missing =
      report.frames_expected_by_clock - std::min(report.frames_expected_by_clock, received);
  const double seconds = std::max(report.seconds, 1e-9);
  report.frames_per_second = report.seconds > 0.0 ? double(received) / seconds : 0.0;
  report.bytes_per_second = report.seconds > 0.0 ? double(bytes) / seconds : 0.0;
  report.latency = summarize(latencies_ms);
  return report;
}

std::string to_json(const LoadReport& r) {
  nlohmann::json j = {
      {"connections", r.connections},
      {"subscriptions", r.subscriptions},
      {"tick_hz", r.tick_hz},
      {"seconds", r.seconds},
      {"frames_expected", r.frames_expected},
      {"frames_received", r.frames_received},
      {"dropped", r.dropped},
      {"frames_per_second", r.frames_per_second},
      {"latency_ms",
       {{"p50", r.latency.p50_ms}, {"p99", r.latency.p99_ms}, {"max", r.latency.max_ms}}},
      {"bytes_per_second", r.bytes_per_second},
      {"frames_expected_by_clock", r.frames_expected_by_clock},
      {"missing", r.missing},
      {"interrupted", r.interrupted},
  };
  if (r.server.present) {
    j["server"] = {{"tick_time_us",
                    {{"p50", r.server.tick_time_p50_us},
                     {"p99", r.server.tick_time_p99_us},
                     {"max", r.server.tick_time_max_us}}},
                   {"frames_dropped", r.server.frames_dropped},
                   {"ticks_skipped", r.server.ticks_skipped},
                   {"frames_dropped_during_run", r.server.frames_dropped_during_run},
                   {"ticks_skipped_during_run", r.server.ticks_skipped_during_run}};
  }
  return j.dump();
}

std::string to_text(const LoadReport& r) {
  char text[1024];
  const double missing_percent =
      r.frames_expected_by_clock > 0
          ? 100.0 * double(r.missing) / double(r.frames_expected_by_clock)
          : 0.0;
  std::snprintf(text, sizeof text,
                "%d connections, %d subscriptions at %.0f Hz for %.1f s%s\n"
                "frames: %.0f/s received, %llu expected, %llu received, %llu dropped\n"
                "by the clock: %llu expected, %llu missing (%.1f %%)\n"
                "latency (tick to receive): p50 %.3f ms, p99 %.3f ms, max %.3f ms\n"
                "bandwidth: %.2f MB/s\n",
                r.connections, r.subscriptions, r.tick_hz, r.seconds,
                r.interrupted ? " (interrupted)" : "", r.frames_per_second,
                (unsigned long long)r.frames_expected, (unsigned long long)r.frames_received,
                (unsigned long long)r.dropped, (unsigned long long)r.frames_expected_by_clock,
                (unsigned long long)r.missing, missing_percent, r.latency.p50_ms, r.latency.p99_ms,
                r.latency.max_ms, r.bytes_per_second / 1e6);
  std::string out = text;
  if (r.server.present) {
    std::snprintf(text, sizeof text,
                  "server tick time: p50 %.1f us, p99 %.1f us, max %.1f us; during the run the "
                  "server dropped %llu frames and skipped %llu ticks (since it started: %llu and "
                  "%llu)\n",
                  r.server.tick_time_p50_us, r.server.tick_time_p99_us, r.server.tick_time_max_us,
                  (unsigned long long)r.server.frames_dropped_during_run,
                  (unsigned long long)r.server.ticks_skipped_during_run,
                  (unsigned long long)r.server.frames_dropped,
                  (unsigned long long)r.server.ticks_skipped);
    out += text;
  }
  return out;
}

LatencySummary summarize(std::vector<float>& latencies) {
  LatencySummary s;
  if (latencies.empty()) return s;
  auto at = [&](double q) {
    const std::size_t k = std::min(latencies.size() - 1, std::size_t(q * double(latencies.size())));
    std::nth_element(latencies.begin(), latencies.begin() + std::ptrdiff_t(k), latencies.end());
    return double(latencies[k]);
  };
  s.p50_ms = at(0.50);
  s.p99_ms = at(0.99);
  s.max_ms = double(*std::max_element(latencies.begin(), latencies.end()));
  return s;
}

}  // namespace inbetween::load
