// Private to the server: the state behind Server, a connection and a subscription. Everything
// here lives on the I/O thread (see server.h), so nothing here takes a lock except the snapshot.
// A Connection sees the server only through ConnectionHost (connection_host.h), which
// Server::Impl implements: the library, the subscription table and the budgets stay behind it.
#pragma once

#include <flatbuffers/flatbuffers.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <asio.hpp>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "inbetween/protocol/wire.h"
#include "inbetween/websocket/frame.h"
#include "inbetween/server/buffer_pool.h"
#include "inbetween/server/clip_library.h"
#include "inbetween/server/frame_encoder.h"
#include "inbetween/server/connection_host.h"
#include "inbetween/server/outbox.h"
#include "inbetween/server/playback.h"
#include "inbetween/server/server.h"
#include "inbetween/server/shared_frame.h"
#include "inbetween/server/tick_evaluator.h"
#include "inbetween/server/tick_scheduler.h"
#include "inbetween/server/tick_stats.h"

namespace inbetween::server {

class NatsNode;
using asio::ip::tcp;
using Clock = std::chrono::steady_clock;

// What one peer (a remote address) holds, against the per-peer limits; and, summed over every
// peer, what the server holds.
struct PeerUsage {
  std::size_t connections = 0;
  std::size_t subscriptions = 0;
  double joints_per_tick = 0;
  double bytes_per_second = 0;
  bool empty() const { return connections == 0 && subscriptions == 0; }
};

// How a connection's messages are framed: TCP's 4-byte size prefix, or one binary WebSocket
// message each (after an HTTP upgrade on the viewer port, http_session.cpp). Everything above the
// framing (verification, limits, the outbox, errors) is the same for both.
enum class Transport { kTcp, kWebSocket };

class Connection : public std::enable_shared_from_this<Connection> {
 public:
  // already_read: bytes the peer sent after its WebSocket upgrade request, read with it.
  Connection(ConnectionHost& host, tcp::socket socket, std::uint64_t id,
             Transport transport = Transport::kTcp, std::vector<std::uint8_t> already_read = {});

  // Starts the reader and writer coroutines.
  void start();
  // Closes at once (idempotent): logs why, closes the socket, ends every subscription. The
  // server reaps closed connections on its next tick.
  void close(spdlog::level::level_enum level, const std::string& reason);
  // Sends a fatal error, stops reading requests, and closes once the client has read it (or
  // after the linger timeout).
  void fail(protocol::ErrorCode code, const std::string& message, std::uint32_t request_id);
  // Queues a control message; closes the connection if its queue overflows.
  void push_control(Message message);
  // Queues the latest frame of a subscription (replacing an unsent one, counted as dropped).
  // The frame goes out on the next flush().
  void put_frame(std::uint32_t subscription_id, Message message, Message tail = Message());
  // Writes what the socket takes now, without waiting, when the writer is idle; whatever does
  // not fit is left to the writer. The tick calls it as soon as a connection's frames are
  // encoded, so the client reads them while the server encodes the next connection's.
  void flush();
  // The tick's flush of many connections, in three steps, so that their socket writes can run
  // on the worker pool: prepare_write() (I/O thread) takes the batch to write and says whether
  // there is one; write_ready() (any one thread, while the I/O thread leaves this connection
  // alone) writes what the socket takes now, touching nothing but the socket and the batch's
  // cursor; finish_write() (I/O thread) books what was written, then goes on as flush() does.
  bool prepare_write();
  void write_ready();
  void finish_write();
  void wake_writer();

  // Handshake, idle and linger deadlines; called by the server's housekeeping.
  void check_timeouts(Clock::time_point now);
  // A reload replaced or removed these clips: move subscriptions to the new version or end them.
  void on_clips_replaced(const std::vector<std::string>& names);

  bool closed() const { return closed_; }
  // Counts against max_connections: open and not on its way out.
  bool active() const { return !closed_ && !failing_; }
  bool welcomed() const { return welcomed_; }
  std::uint64_t id() const { return id_; }
  // The remote address without the port: the key of the per-peer limits.
  const std::string& peer_address() const { return peer_address_; }
  // Unsent bytes: the outbox and the batch being written.
  std::size_t backlog_bytes() const { return outbox_.pending_bytes() + in_flight_.bytes; }

 private:
  asio::awaitable<void> read_loop(std::shared_ptr<Connection> self);
  asio::awaitable<void> read_websocket();
  // A complete WebSocket message, kWebSocketHeadroom free bytes in front: verified and handled
  // as a TCP message is.
  void on_websocket_message(std::span<std::uint8_t> message_with_prefix_room);
  // Queues a WebSocket control frame (a Pong) to go out before the next batch's messages.
  void push_websocket_control(std::vector<std::uint8_t> frame);
  // Nothing queued to write: the outbox and the WebSocket control frames are empty.
  bool nothing_to_write() const { return outbox_.empty() && websocket_control_.empty(); }
  asio::awaitable<void> write_loop(std::shared_ptr<Connection> self);
  // The batch being written: taken from the outbox, then advanced by each write's progress.
  void begin_batch();
  std::span<const asio::const_buffer> unwritten() const;
  void advance(std::size_t written);
  // advance()'s two halves: moving the batch's cursor past written bytes, and booking them (and,
  // once the batch is done, its frames), which touches the server's counters.
  void consume(std::size_t written);
  void book(std::size_t written);
  bool batch_done() const { return in_flight_first_ == in_flight_buffers_.size(); }
  asio::awaitable<void> discard_until_closed();
  void on_read_error(const std::error_code& ec);

  void handle(const protocol::Envelope& envelope);
  void on_hello(std::uint32_t request_id, const protocol::Hello& hello);
  void on_list_clips(std::uint32_t request_id);
  void on_subscribe(std::uint32_t request_id, const protocol::Subscribe& subscribe);
  // The client's subscription of that id; else end() after an UnknownSubscription error answering
  // the request.
  std::map<std::uint32_t, SubscriptionRef>::iterator find_subscription(std::uint32_t subscription_id,
                                                                       std::uint32_t request_id);
  void on_change_playback(std::uint32_t request_id, const protocol::ChangePlayback& change);
  void on_unsubscribe(std::uint32_t request_id, const protocol::Unsubscribe& unsubscribe);
  void on_change_composition(std::uint32_t request_id, const protocol::ChangeComposition& change);
  void on_ping(std::uint32_t request_id, const protocol::Ping& ping);
  void on_ack(const protocol::Ack& ack);
  void send_error(protocol::ErrorCode code, const std::string& message, std::uint32_t request_id,
                  std::uint32_t subscription_id = 0);
  void send_subscribed(const Subscription& sub, protocol::SubscribedReason reason,
                       std::uint32_t request_id);
  // Every change to subs_ goes through these, so the peer's and the server's usage stay exact.
  // The subscription a ref of subs_ names (live while it is in subs_).
  Subscription& subscription(SubscriptionRef ref);
  std::map<std::uint32_t, SubscriptionRef>::iterator erase_subscription(
      std::map<std::uint32_t, SubscriptionRef>::iterator it);
  void clear_subscriptions();
  // A peer that sent text (an HTTP request, a telnet session) instead of a size prefix: says
  // what it saw in the log and, to an HTTP client, in an HTTP response; then closes.
  void refuse_text_peer(std::span<const std::uint8_t> first_bytes);

  ConnectionHost& host_;
  tcp::socket socket_;
  const std::uint64_t id_;
  const Transport transport_;
  // WebSocket only: bytes read with the upgrade request; control frames to send; the frame
  // headers of the batch being written (each message's size prefix is replaced by one); the code
  // the Close frame that ends the connection will carry, and whether it has been queued.
  std::vector<std::uint8_t> already_read_;
  std::vector<Message> websocket_control_;
  std::vector<Message> in_flight_control_;
  std::vector<std::array<std::uint8_t, 14>> websocket_headers_;
  websocket::CloseCode close_code_ = websocket::CloseCode::kNormal;
  bool close_code_set_ = false;
  bool close_frame_queued_ = false;
  std::string peer_;
  std::string peer_address_;
  std::string client_name_;
  asio::steady_timer writer_wake_;
  asio::steady_timer reader_wake_;
  Outbox outbox_;
  OutboxBatch in_flight_;
  std::vector<asio::const_buffer> in_flight_buffers_;
  std::size_t in_flight_first_ = 0;
  // What write_ready() did, for finish_write().
  std::size_t ready_written_ = 0;
  std::error_code ready_error_;
  std::vector<std::uint8_t> read_buffer_;
  // The client's subscription ids and where the scheduler's table keeps them.
  std::map<std::uint32_t, SubscriptionRef> subs_;
  std::uint32_t next_subscription_id_ = 1;
  bool welcomed_ = false;
  bool failing_ = false;
  bool closed_ = false;
  // The writer is in async_write_some (the idle clock runs), or parked waiting for messages.
  bool writing_ = false;
  bool writer_parked_ = false;
  Clock::time_point connected_at_;
  // The last complete request, and when the body of the message being read began (request_timeout).
  Clock::time_point last_request_;
  Clock::time_point body_started_;
  bool reading_body_ = false;
  std::uint64_t messages_received_ = 0;
  Clock::time_point last_write_progress_;
  Clock::time_point linger_deadline_;
  std::uint64_t frames_sent_ = 0;
  std::uint64_t frames_dropped_ = 0;
};

struct Server::Impl final : ConnectionHost {
  Impl(ServerConfig config, ClipLibrary library);
  ~Impl();

  // The instant of tick n, and the tick whose interval holds t.
  Clock::time_point tick_time(std::uint64_t n) const;
  std::uint64_t tick_at(Clock::time_point t) const;
  static std::int64_t clock_ns(Clock::time_point t) {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
  }

  asio::awaitable<void> accept_loop();
  // Makes an accepted socket a connection (refused with an error when over a limit).
  void adopt_connection(tcp::socket socket, Transport transport,
                        std::vector<std::uint8_t> already_read = {});
  // The viewer's port (http_session.cpp): accepts, and answers each request of a session.
  asio::awaitable<void> http_accept_loop();
  asio::awaitable<void> http_session(std::shared_ptr<tcp::socket> socket, std::string peer);
  // Reads the viewer's files from config.web_root (at start-up).
  void load_web_root();
  struct HttpReply {
    int status = 200;
    std::string content_type = "text/plain; charset=utf-8";
    std::string body;
    std::vector<std::string> headers;
  };
  HttpReply reply_for_library_file(std::string_view stem);
  // GET /metrics (metrics.h), /healthz (200 while the process serves) and /readyz (200, or 503
  // with the reason).
  HttpReply reply_for_probe(std::string_view path);
  asio::awaitable<void> tick_loop();
  asio::awaitable<void> housekeeping_loop();
  void wait_for_signal();
  void run_tick(std::uint64_t tick, Clock::time_point due, Clock::time_point woke);
  // Samples and encodes the plan's groups first..last, one frame each.
  void build_frames(std::size_t first, std::size_t last, std::uint64_t tick, std::int64_t time_ns);
  // Encodes pending_encodes on the worker pool, in chunks (build_frames' frames with nothing but
  // a pose: no events, no root motion, no integers the delta pass keeps).
  void encode_pending();
  // Gives every due subscriber its frame (its own head, the group's shared body), then writes
  // every connection's frames, on the worker pool.
  void deliver_frames();
  void reap_closed();
  void begin_shutdown();
  // The tick goes on: the server serves, or its drain still publishes NATS characters.
  bool ticking() const;
  // Closes the HTTP port and its sessions: when the shutdown drain ends, not when it begins, so
  // that /readyz answers 503 during the drain.
  void close_http();
  // Counts an Error message sent (metrics.h: inbetween_errors_total).
  void count_error(protocol::ErrorCode code) override {
    ++errors_sent[std::min(std::size_t(code), kErrorCodeSlots - 1)];
  }
  // Drops the clips of deleted files, then loads changed files off the I/O thread.
  void start_reload(ClipLibrary::RetryFailed retry);
  void log_stats(Clock::time_point now);
  void update_snapshot();
  std::size_t active_connections() const;
  std::size_t subscription_count() const;
  // Whether a new connection from address may stay: an empty string, or why not.
  std::string connection_refusal(const std::string& address);
  // Whether a subscription of that cost fits the server's and the peer's budgets: an empty
  // string, or the error message naming the budget; *count_limit tells a count from a cost.
  std::string subscription_refusal(const std::string& address, const SubscriptionCost& cost,
                                   bool* count_limit) const;
  // Adds (sign +1) or removes (-1) a subscription's cost for its peer and the server.
  void charge(const std::string& address, const SubscriptionCost& cost, int sign);
  // The cost of a subscription of joint_count joints and float_count floats at send_hz (0:
  // every tick).
  SubscriptionCost cost_of(std::size_t joint_count, std::size_t float_count,
                           double send_hz) const;
  // Subscribe and ChangePlayback, for a connection and a NATS character alike (nats_node.h).
  // Validates a Subscribe against the library, the limits and the budgets of peer_address (the
  // owner already holding owner_subscriptions of at most owner_limit) into sub, ready to be
  // added but for its owner and id (it starts on next_tick); or refuses it.
  std::optional<Refusal> subscription_for(const protocol::Subscribe& request,
                                          const std::string& peer_address,
                                          std::size_t owner_subscriptions, std::size_t owner_limit,
                                          Subscription& sub);
  // Applies a ChangePlayback from next_tick on, or refuses it leaving sub unchanged.
  std::optional<Refusal> change_playback(Subscription& sub, const protocol::ChangePlayback& change);
  // Builds the Subscribed of sub (its character name, if any) / its PlaybackChanged in
  // reply_builder, size-prefixed.
  void encode_subscribed(const Subscription& sub, protocol::SubscribedReason reason,
                         std::uint32_t request_id, std::string_view character = {});
  void encode_playback_changed(const Subscription& sub, std::uint32_t request_id);
  // Resolves requested joint names against clip's skeleton into joints (every joint when names
  // is empty). The error names the first unknown or repeated joint; *repeated says which.
  static Status resolve_joints(const LibraryClip& clip, const std::vector<std::string>& names,
                               std::vector<std::uint32_t>& joints, bool* repeated = nullptr);
  // (1.5) Resolves sub.root_motion against its clip (clip) or its composition's layers.
  std::optional<Refusal> resolve_root_motion_of(Subscription& sub, const LibraryClip* clip);
  // What a subscription costs the budgets (a composition: the joints every layer samples).
  SubscriptionCost cost_for(const Subscription& sub, const LibraryClip& clip,
                            double send_hz) const;
  // After sub's clip or layers changed (a reload, a ChangeComposition): its Compact scheme and
  // its cost follow the new layout, and its acknowledged bases (frames of the old one) go.
  void rebind(const std::string& peer_address, Subscription& sub);
  // The Pong stats: the last complete window, or the current one before any has completed.
  flatbuffers::Offset<protocol::ServerStats> build_stats(flatbuffers::FlatBufferBuilder& builder);
  // The answer to ListClips, for a connection and the NATS node alike: every clip, by name.
  flatbuffers::Offset<protocol::ClipList> build_clip_list(flatbuffers::FlatBufferBuilder& builder);
  // Applies one change to a composition subscription's layers at composition time now_s, or
  // refuses it leaving them unchanged (the added layers must fit peer_address's budgets).
  std::optional<Refusal> apply_change(const std::string& peer_address, Subscription& sub,
                                      const protocol::ChangeComposition& change, double now_s);

  // ConnectionHost (connection_host.h): what a connection may use of the server.
  const ServerConfig& server_config() const override { return config; }
  spdlog::logger& logger() override { return *log; }
  flatbuffers::FlatBufferBuilder& reply_scratch() override { return reply_builder; }
  void connected(const std::string& peer_address) override;
  void disconnected(const std::string& peer_address) override;
  std::optional<Refusal> join(const protocol::Subscribe& request, const SubscriptionOwner& owner,
                              SubscriptionRef& ref) override;
  Subscription* subscription(SubscriptionRef ref) override { return scheduler.table().find(ref); }
  void leave(const std::string& peer_address, SubscriptionRef ref) override;
  std::optional<Refusal> change(Subscription& sub, const protocol::ChangePlayback& change) override;
  std::optional<Refusal> change(const std::string& peer_address, Subscription& sub,
                                const protocol::ChangeComposition& change) override;
  Status renew(const std::string& peer_address, Subscription& sub) override;
  Message welcome(std::uint32_t request_id) override;
  Message subscribed(const Subscription& sub, protocol::SubscribedReason reason,
                     std::uint32_t request_id) override;
  Message playback_changed(const Subscription& sub, std::uint32_t request_id) override;
  Message composition_changed(const Subscription& sub, std::uint32_t request_id) override;
  Message clip_list(std::uint32_t request_id) override;
  Message pong(std::uint32_t request_id, std::int64_t client_time_ns) override;
  void count(Counter counter, std::uint64_t n) override;

  ServerConfig config;
  std::shared_ptr<spdlog::logger> log;
  // Every frame's memory: declared before the connections and the I/O context (whose pending
  // handlers hold connections), so it outlives every frame in an outbox.
  BufferPool frame_pool;
  // The frames the pool's other threads encode (encode_pending): one pool each, thread 1 first.
  std::vector<std::unique_ptr<BufferPool>> encode_pools;
  BufferPool head_pool;
  SharedFramePool shared_frames;
  asio::io_context io{1};
  tcp::acceptor acceptor{io};
  asio::signal_set signals{io};
  asio::steady_timer tick_timer{io};
  asio::steady_timer housekeeping_timer{io};
  ClipLibrary library;
  TickEvaluator evaluator;
  // Every subscription, for the tick; connections hold refs into its table.
  TickScheduler scheduler;
  asio::thread_pool loader{1};
  std::string bound_host;
  std::uint16_t bound_port = 0;
  tcp::acceptor http_acceptor{io};
  std::string http_bound_host;
  std::uint16_t http_bound_port = 0;
  // The viewer's files by name ("index.html"), read once.
  struct WebFile {
    std::string content_type;
    std::string bytes;
  };
  std::map<std::string, WebFile, std::less<>> web_files;
  // The HTTP sessions open now (closed at shutdown), and how many each remote address holds.
  std::map<std::uint64_t, std::weak_ptr<tcp::socket>> http_sockets;
  std::uint64_t next_http_session = 1;
  std::map<std::string, std::size_t, std::less<>> http_sessions_per_peer;

  std::map<std::uint64_t, std::shared_ptr<Connection>> connections;
  std::uint64_t next_connection_id = 1;

  Clock::time_point start;
  // The next tick to evaluate; requests take effect from it.
  std::uint64_t next_tick = 0;
  std::uint64_t last_tick = 0;
  bool stopping = false;
  Clock::time_point shutdown_deadline;
  bool reloading = false;
  bool reload_again = false;
  ClipLibrary::RetryFailed reload_again_retry = ClipLibrary::RetryFailed::kAfterBackOff;

  std::uint64_t ticks = 0;
  std::uint64_t ticks_skipped = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_dropped = 0;
  std::uint64_t bytes_sent = 0;
  std::uint64_t reloads = 0;
  std::uint64_t reload_failures = 0;
  std::uint64_t disconnects_idle = 0;
  std::uint64_t disconnects_request_timeout = 0;
  std::uint64_t refused_connections = 0;
  std::uint64_t refused_subscriptions = 0;
  std::array<std::uint64_t, kErrorCodeSlots> errors_sent{};
  TickHistogram tick_duration;
  // Per remote address (entries go when the peer holds nothing), and the sum over all.
  std::map<std::string, PeerUsage, std::less<>> peers;
  PeerUsage usage;

  // The stats window.
  TickWindow window;
  Clock::time_point window_start;
  std::uint64_t window_start_frames_sent = 0;
  std::uint64_t window_start_frames_dropped = 0;
  std::uint64_t window_start_bytes = 0;
  TickWindow::Summary last_summary;
  double last_window_s = 0.0;
  double last_bytes_per_second = 0.0;

  mutable std::mutex snapshot_mutex;
  ServerSnapshot snapshot;

  // Scratch reused by every tick.
  TickPlan plan;
  std::vector<std::uint32_t> order;
  std::vector<TickEvaluator::Instance> instances;
  // Where each group's instances start (a composition has one per layer).
  std::vector<std::size_t> first_instance;
  // The frames sampled straight into their messages (samples_in_place), and which is each
  // group's (1 + its index; 0: none). Grow-only.
  std::vector<InPlaceFrame> in_place_frames;
  std::vector<std::uint32_t> in_place_of;
  // The connections with frames to write this tick (deliver_frames).
  std::vector<Connection*> writable;
  // The frame of each group of the plan, while the tick delivers them.
  std::vector<SharedFrame*> group_frames;
  // Scratch for a Compact frame's quantised joints.
  std::vector<protocol::QuantizedJoint> quantized;
  // Frames to encode on the pool, and each pool thread's quantisation scratch.
  struct PendingEncode {
    SampledPose pose;
    FrameFields fields;
    SharedFrame* frame = nullptr;
  };
  std::vector<PendingEncode> pending_encodes;
  std::vector<std::vector<protocol::QuantizedJoint>> encode_scratch;
  // (1.3) The delta frames of acknowledging Compact subscribers and the bases they refer to.
  CompactDeltas compact_deltas{config.compact_base_cache_bytes};
  // A frame's event crossings and the events it reports (scratch, grow-only).
  std::vector<EventCrossing> crossings;
  std::vector<protocol::FrameEventView> frame_events;
  // Scratch for replies.
  flatbuffers::FlatBufferBuilder reply_builder{4 * 1024};
  // (1.5) The node in a NATS cluster, when config.nats_servers names one. Last: it goes first.
  std::unique_ptr<NatsNode> nats;
};

}  // namespace inbetween::server
