// (1.5) The server's node in a NATS cluster (schema/README.md, "A cluster on NATS"): it answers
// PREFIX.clips and PREFIX.create in the queue group PREFIX.servers, owns the characters it
// creates (each a Subscription of the pseudo-connection kConnection, sampled by the tick like any
// other) and publishes their frames on PREFIX.character.NAME.frames; it publishes a Heartbeat
// every config.nats_heartbeat, follows the others' and takes over the characters of a server
// that died or drains when the rendezvous hash picks it.
//
// cnats calls back on its own threads: a callback only copies the message and posts it to the
// I/O thread, where everything else here runs (no lock but the mailbox's).
#pragma once

#include <nats/nats.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <memory>
#include <string>
#include <vector>

#include "inbetween/result.h"
#include "inbetween/server/shared_frame.h"
#include "inbetween/server/tick_scheduler.h"
#include "server_impl.h"

namespace inbetween::server {

class NatsNode {
 public:
  // The pseudo-connection that owns every character: above any real connection id, so the
  // tick's due list (sorted by connection) ends with the characters.
  static constexpr std::uint64_t kConnection = ~std::uint64_t(0);
  // The peer address characters are charged to (the per-peer budgets bound one node's).
  static constexpr const char* kPeer = "nats";

  // Connects to config.nats_servers; the error names them and cnats' reason.
  static Result<std::unique_ptr<NatsNode>> connect(Server::Impl& server);
  ~NatsNode();
  NatsNode(const NatsNode&) = delete;
  NatsNode& operator=(const NatsNode&) = delete;

  // Subscribes and starts the heartbeat (from Server::run, before the I/O loop runs).
  void start();
  // The server shuts down: heartbeats say draining, no more creates, and the node stays busy()
  // until its characters appear in another server's heartbeat (or nats_drain_timeout).
  void begin_drain();
  // While draining: characters to keep publishing.
  bool busy() const;
  // Publishes one due character's frame (the tick's deliver_frames).
  void publish_frame(const Subscription& sub, std::uint64_t sequence, const SharedFrame& frame);

  const std::string& id() const { return id_; }

  // For /metrics (ServerSnapshot).
  struct Stats {
    std::size_t characters = 0;  // owned now
    std::size_t peers = 0;       // other servers heard from, alive or draining
    std::uint64_t frames_published = 0;
    std::uint64_t publish_failures = 0;
    std::uint64_t takeovers = 0;  // characters re-created here from another server's state
  };
  Stats stats() const;

 private:
  enum class Kind { kClips, kCreate, kControl, kDescribe, kHeartbeat };
  struct Mailbox;
  struct Closure;
  struct Received {
    Kind kind;
    std::string name;   // kControl, kDescribe: the character
    std::string reply;  // the reply subject, or empty
    std::vector<std::uint8_t> data;  // protocol::kWebSocketHeadroom free bytes, then the body
    bool too_large = false;
  };
  // One owned character.
  struct Character {
    std::string name;
    std::string frames_subject;
    SubscriptionRef ref;
    // The Subscribe it was created from (a plain Envelope): what its heartbeat state carries.
    std::vector<std::uint8_t> request;
    natsSubscription* control = nullptr;
    natsSubscription* describe = nullptr;
  };
  // A character as another server's latest heartbeat describes it.
  struct RemoteCharacter {
    std::string name;
    std::vector<std::uint8_t> request;
    double time_s = 0;
    float rate = 1;
    bool paused = false;
    std::uint64_t sequence = 0;
  };
  struct Peer {
    std::chrono::steady_clock::time_point last_seen;
    bool draining = false;
    std::int64_t wall_clock_ns = 0;
    std::vector<RemoteCharacter> characters;
  };

  NatsNode(Server::Impl& server, natsConnection* connection, std::string id);
  static void on_message(natsConnection*, natsSubscription*, natsMsg* msg, void* closure);
  static void on_complete(void* closure);
  // Subscribes subject (in queue group, if any) with a callback that posts to the I/O thread.
  natsSubscription* subscribe(const std::string& subject, Kind kind, const std::string& queue = {},
                              const std::string& name = {});
  static void unsubscribe(natsSubscription*& subscription);

  // A message of length body bytes, on the I/O thread.
  void handle(Received& message, std::size_t length);
  void on_clips(std::uint32_t request_id, const std::string& reply);
  void on_create(const protocol::Envelope& envelope, std::span<const std::uint8_t> body,
                 const std::string& reply);
  void on_control(Character& character, const protocol::Envelope& envelope,
                  const std::string& reply);
  void on_heartbeat(const protocol::Heartbeat& heartbeat);
  // Creates a character from a verified Subscribe; on a takeover (from) it resumes from its state.
  std::optional<Refusal> create(const std::string& name, const protocol::Subscribe& request,
                                std::span<const std::uint8_t> request_bytes,
                                const RemoteCharacter* from, std::int64_t from_wall_clock_ns);
  void remove(std::uint32_t id, const std::string& why);
  Character* find(const std::string& name);
  // Whether a name is live: ours, or in a live server's latest heartbeat.
  bool live_anywhere(const std::string& name) const;

  void on_heartbeat_timer();
  void send_heartbeat();
  // The drain is over: the characters end, the node leaves the cluster.
  void finish();
  // Moves orphans (of dead and draining servers) to their new owners: those picked for this node
  // are created here.
  void check_peers();
  // Whether this node is the live, non-draining server with the highest rendezvous hash for name.
  bool picks_me(const std::string& name) const;

  // Publishes the size-prefixed message in reply_builder without its prefix.
  void publish_reply(const std::string& subject);
  void reply_error(const std::string& subject, protocol::ErrorCode code, const std::string& text,
                   std::uint32_t request_id);

  Server::Impl& server_;
  natsConnection* connection_;
  const std::string id_;
  const std::string prefix_;
  std::shared_ptr<Mailbox> mailbox_;
  natsSubscription* clips_ = nullptr;
  natsSubscription* create_ = nullptr;
  natsSubscription* heartbeats_ = nullptr;
  // Keyed by Subscription::id, the name's hash (character_id()).
  std::map<std::uint32_t, Character> characters_;
  std::map<std::string, Peer> peers_;
  bool draining_ = false;
  bool closed_ = false;
  std::chrono::steady_clock::time_point drain_deadline_;
  asio::steady_timer heartbeat_timer_;
  flatbuffers::FlatBufferBuilder heartbeat_builder_{4 * 1024};
  // A frame without its size prefix, patched for one character (grow-only).
  std::vector<std::uint8_t> frame_scratch_;
  std::uint64_t frames_published_ = 0;
  std::uint64_t publish_failures_ = 0;
  std::uint64_t takeovers_ = 0;
};

}  // namespace inbetween::server
