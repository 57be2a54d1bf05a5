// ConnectionHost: all that a Connection may use of the server (Asio's chat room: join, leave,
// deliver). A connection parses, limits and frames a client's messages; the host owns what is
// shared between clients: the library, the tick's subscription table, the per-peer and server
// budgets, the clock of ticks and the counters. Server::Impl implements it; a test can drive a
// Connection against a fake one. Everything is called on the I/O thread.
#pragma once

#include <flatbuffers/flatbuffers.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "inbetween/protocol/wire.h"
#include "inbetween/result.h"
#include "inbetween/server/outbox.h"
#include "inbetween/server/refusal.h"
#include "inbetween/server/server.h"
#include "inbetween/server/tick_scheduler.h"

namespace spdlog {
class logger;
}

namespace inbetween::server {

// Who a new subscription is for: its connection, the id it gets there, and the connection's remote
// address, whose budgets it is charged to; held is how many the connection holds already.
struct SubscriptionOwner {
  std::uint64_t connection = 0;
  std::uint32_t subscription_id = 0;
  std::string peer_address;
  std::size_t held = 0;
};

class ConnectionHost {
 public:
  // What a connection counts for the server's metrics.
  enum class Counter {
    kBytesSent,
    kFramesSent,
    kFramesDropped,
    kIdleDisconnect,            // took no data for idle_timeout
    kRequestTimeoutDisconnect,  // asked nothing, or trickled a message, for request_timeout
    kRefusedConnection,         // spoke text, not the protocol
  };

  // The limits and timeouts a connection enforces, and the log it writes to.
  virtual const ServerConfig& server_config() const = 0;
  virtual spdlog::logger& logger() = 0;
  // Scratch for the replies a connection builds itself (an Error, Unsubscribed): copy the reply
  // out before calling the host again, which may build in it too.
  virtual flatbuffers::FlatBufferBuilder& reply_scratch() = 0;

  // A connection from peer_address starts / has closed (the per-peer connection limit).
  virtual void connected(const std::string& peer_address) = 0;
  virtual void disconnected(const std::string& peer_address) = 0;

  // Validates a Subscribe against the library, the limits and the budgets of owner.peer_address,
  // then adds it to the tick from the next tick on, charged to that peer, and sets ref; or
  // refuses it, adding nothing.
  virtual std::optional<Refusal> join(const protocol::Subscribe& request,
                                      const SubscriptionOwner& owner, SubscriptionRef& ref) = 0;
  // The subscription a ref from join() names; null once it has left.
  virtual Subscription* subscription(SubscriptionRef ref) = 0;
  // Removes it from the tick and gives its cost back to peer_address's budgets.
  virtual void leave(const std::string& peer_address, SubscriptionRef ref) = 0;
  // Applies a change from the next tick on (a composition's charged to peer_address), or refuses
  // it leaving sub unchanged.
  virtual std::optional<Refusal> change(Subscription& sub,
                                        const protocol::ChangePlayback& change) = 0;
  virtual std::optional<Refusal> change(const std::string& peer_address, Subscription& sub,
                                        const protocol::ChangeComposition& change) = 0;
  // A reload replaced clips sub plays: moves it onto the library's current versions, restarting
  // on the next tick and charged again; or says why it cannot go on (it must then leave).
  virtual Status renew(const std::string& peer_address, Subscription& sub) = 0;

  // The replies that carry the server's state, size-prefixed, answering request_id.
  virtual Message welcome(std::uint32_t request_id) = 0;
  virtual Message subscribed(const Subscription& sub, protocol::SubscribedReason reason,
                             std::uint32_t request_id) = 0;
  virtual Message playback_changed(const Subscription& sub, std::uint32_t request_id) = 0;
  virtual Message composition_changed(const Subscription& sub, std::uint32_t request_id) = 0;
  virtual Message clip_list(std::uint32_t request_id) = 0;
  virtual Message pong(std::uint32_t request_id, std::int64_t client_time_ns) = 0;

  virtual void count(Counter counter, std::uint64_t n = 1) = 0;
  // An Error message sent.
  virtual void count_error(protocol::ErrorCode code) = 0;

 protected:
  ~ConnectionHost() = default;
};

}  // namespace inbetween::server
