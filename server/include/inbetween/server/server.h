// The pose server: serves a ClipLibrary over TCP in the Inbetween protocol (schema/README.md).
//
// One I/O thread runs everything that touches connections and subscriptions (Asio, C++20
// coroutines), so none of that state needs a lock: a reader and a writer coroutine per
// connection, the tick loop, housekeeping (timeouts, stats, file watching) and signals. Each tick
// takes the due subscriptions 64 at a time: samples them in one batch pass on `threads` threads,
// encodes their frames into pooled buffers, hands those to the connections' bounded outboxes and
// writes what each socket takes at once; the writers drain the rest. File reloads are loaded and
// compiled on a separate loader thread and swapped in on the I/O thread. A connection reaches the
// rest of the server only through a narrow interface (src/inbetween/server/connection_host.h:
// join, leave and change subscriptions, the replies that carry server state, counters).
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "inbetween/result.h"
#include "inbetween/server/clip_library.h"
#include "inbetween/server/tick_histogram.h"

namespace spdlog {
class logger;
}

namespace inbetween::server {

struct ServerConfig {
  // Where to listen. Port 0 picks a free port (see Server::port()).
  std::string host = "127.0.0.1";
  std::uint16_t port = 7450;
  // False: no client port at all (`serve --listen off`), for a node of a NATS cluster whose
  // clients all come through NATS; nats_servers must then name the cluster.
  bool tcp = true;
  // The viewer's HTTP port (http_session.cpp), off unless http is set: GET / serves the files of
  // web_root (the built viewer, clients/web), GET /library/FILE-STEM a library file's glTF, and
  // /ws the protocol over WebSocket, one Envelope per binary message. Port 0 picks a free port.
  bool http = false;
  // When false, a port that cannot be bound (in use) is a warning and the server runs without it.
  bool http_required = true;
  std::string http_host = "127.0.0.1";
  std::uint16_t http_port = 7451;
  std::filesystem::path web_root;  // empty or missing: GET / says how to build the viewer
  // HTTP requests being read or answered at once, in all and per remote address (a WebSocket
  // counts as a connection once upgraded, against the connection limits).
  std::size_t max_http_sessions = 64;
  std::size_t max_http_sessions_per_peer = 16;

  // Ticks per second, in (0, 10000]. Tick N is evaluated for the instant start + N / tick_hz.
  double tick_hz = 60.0;
  // Threads a tick's batch pass runs on, the I/O thread included (≥ 1).
  std::size_t threads = 1;

  // Reload changed library files every watch_interval (SIGHUP or reload() reload regardless).
  bool watch = false;
  std::chrono::milliseconds watch_interval{500};

  // Limits. A connection beyond max_connections gets a TooManyConnections error and is closed.
  std::size_t max_connections = 256;
  std::size_t max_subscriptions_per_connection = 1024;
  // A peer is one remote address (every connection from 127.0.0.1 is one peer). A peer beyond
  // max_connections_per_peer gets TooManyConnections; the last reserved_connections of
  // max_connections (at most a quarter of them) are kept for peers that hold no connection yet,
  // so a peer that fills the server cannot lock newcomers out.
  std::size_t max_connections_per_peer = 32;
  std::size_t reserved_connections = 8;
  // Budgets: what all subscriptions together, and those of one peer, may cost. A Subscribe that
  // would exceed one is refused (TooManySubscriptions for counts, OverBudget for the rest); the
  // error names the budget and its size. A subscription's cost per tick is its joint count
  // times the fraction of ticks it is sent on; its bytes per second are its estimated frame size
  // times its send rate. The defaults fit a 2-core machine (bench/RESULTS.md: ~7,500 58-joint
  // subscriptions at 60 Hz): load tests beyond them raise them on the command line.
  std::size_t max_subscriptions = 16'384;
  std::size_t max_subscriptions_per_peer = 4'096;
  double max_joints_per_tick = 480'000;
  double max_joints_per_tick_per_peer = 240'000;
  double max_bytes_per_second_per_peer = 400e6;
  // A connection that sends no request for this long while it has no subscription, or that takes
  // longer than this to send one message it has begun, is closed with a Timeout error. A Ping
  // counts as a request, so an idle client keeps its connection by pinging.
  std::chrono::milliseconds request_timeout{30'000};
  // The largest message (size prefix excluded) a client may send; a larger prefix gets a
  // MessageTooLarge error and the connection is closed before the body is read.
  std::uint32_t max_message_bytes = 64 * 1024;
  // Replies waiting to be written, per connection: at this many the server stops reading that
  // client's requests until it reads its replies; at four times this many (only unsolicited
  // notices can get there) the connection is closed.
  std::size_t max_queued_replies = 256;
  // A client with data waiting that accepts no byte for this long is disconnected.
  std::chrono::milliseconds idle_timeout{10'000};
  // A client that has not sent Hello after this long is disconnected.
  std::chrono::milliseconds handshake_timeout{5'000};
  // After a fatal error the server waits this long for the client to read it before closing.
  std::chrono::milliseconds linger_timeout{1'000};
  // Bytes handed to one socket write at most.
  std::size_t max_write_batch_bytes = 256 * 1024;
  // SO_SNDBUF for accepted sockets (0: the system's default). Tests make it small to provoke
  // back-pressure quickly.
  int socket_send_buffer_bytes = 0;
  // (1.3) The most memory the quantised integers of recent Compact frames (the bases of delta
  // frames) take. A base evicted before its subscriber's next frame means a key frame instead.
  std::size_t compact_base_cache_bytes = std::size_t(64) << 20;

  // (1.5) A NATS cluster to join (schema/README.md, "A cluster on NATS"): its URLs
  // ("nats://127.0.0.1:4222"); empty: none. The server then also serves characters on
  // PREFIX.create and publishes their frames, with heartbeats every nats_heartbeat; a server
  // silent for nats_dead_after is dead (its characters move); a drain waits at most
  // nats_drain_timeout for its characters to move.
  std::vector<std::string> nats_servers;
  std::string nats_prefix = "inbetween";
  std::chrono::milliseconds nats_heartbeat{50};
  std::chrono::milliseconds nats_dead_after{200};
  std::chrono::milliseconds nats_drain_timeout{3'000};

  // The period of the stats log line (and of the window Pong stats cover).
  std::chrono::milliseconds stats_interval{10'000};
  // Handle SIGINT/SIGTERM (graceful shutdown) and SIGHUP (reload). Off for in-process tests.
  bool handle_signals = false;
  // Where to log (null: spdlog's default logger).
  std::shared_ptr<spdlog::logger> logger;
};

// Error messages are counted by ErrorCode value in this many slots (the last one also takes any
// code beyond it; the schema's codes are far fewer).
inline constexpr std::size_t kErrorCodeSlots = 32;

// Counters for tests, tools and /metrics; a consistent snapshot refreshed on every tick.
struct ServerSnapshot {
  std::uint64_t ticks = 0;          // ticks evaluated
  std::uint64_t ticks_skipped = 0;  // ticks not evaluated because the server fell behind
  std::uint64_t last_tick = 0;
  std::size_t connections = 0;
  std::size_t subscriptions = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_dropped = 0;
  std::uint64_t bytes_sent = 0;
  // (1.3) Compact delta frames the ticks gave out (to connections and their outboxes), the delta
  // bodies encoded for them (members of a frame with the same base share one), and the frames
  // whose integers are kept as bases now.
  std::uint64_t compact_delta_frames = 0;
  std::uint64_t compact_delta_bodies = 0;
  std::size_t compact_cached_frames = 0;
  // The largest unsent backlog (outbox bytes plus the batch being written) of any connection.
  std::size_t max_connection_backlog_bytes = 0;
  std::size_t clips = 0;
  std::uint64_t reloads = 0;           // files reloaded successfully while serving
  std::uint64_t reload_failures = 0;   // reloads refused (the old version kept serving)
  std::uint64_t disconnects_idle = 0;  // connections closed for taking nothing
  std::uint64_t disconnects_request_timeout = 0;  // closed for asking nothing (request_timeout)
  std::uint64_t refused_connections = 0;  // refused by max_connections or a per-peer limit
  std::uint64_t refused_subscriptions = 0;  // refused by a subscription limit or budget
  double joints_per_tick = 0;  // the subscriptions' cost now, against max_joints_per_tick
  // Every tick's duration (from waking to its frames handed out), since the server started.
  TickHistogram tick_duration;
  // Error messages sent, fatal ones included, by ErrorCode value (errors_sent[5]: MalformedMessage).
  std::array<std::uint64_t, kErrorCodeSlots> errors_sent{};
  bool shutting_down = false;  // the shutdown drain has begun (stop() or a signal)
  // (1.5) In a NATS cluster (ServerConfig::nats_servers): its characters and traffic.
  bool nats = false;
  std::size_t characters = 0;  // owned by this server now
  std::size_t nats_peers = 0;  // other servers of the cluster heard from
  std::uint64_t nats_frames_published = 0;
  std::uint64_t nats_publish_failures = 0;
  std::uint64_t nats_takeovers = 0;  // characters taken over from a server that died or drained
};

class Server {
 public:
  // Binds and listens, so port() is known when this returns. The error says what failed (bad
  // address, port in use, bad config).
  static Result<std::unique_ptr<Server>> create(ServerConfig config, ClipLibrary library);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // The bound address and port ("127.0.0.1", 7450); "" and 0 without a TCP port (config.tcp).
  const std::string& host() const;
  std::uint16_t port() const;
  // The viewer's HTTP port as bound (0 when config.http is off).
  std::uint16_t http_port() const;
  const std::string& http_host() const;
  // True when the bound address is a loopback one (127.0.0.0/8, ::1): no other machine can
  // connect. The server has no authentication, so anything else deserves a warning.
  bool loopback_only() const;

  // Serves until stop() (or SIGINT/SIGTERM with handle_signals) on the calling thread, which
  // becomes the I/O thread. Connections get a ShuttingDown error before they are closed.
  void run();
  // Thread-safe; run() returns soon after.
  void stop();
  // Thread-safe: reload changed library files now (what SIGHUP does).
  void reload();

  // Thread-safe.
  ServerSnapshot snapshot() const;

  struct Impl;

 private:
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace inbetween::server
