// A client that survives a lost connection: when the server goes away (restart, network cut,
// fatal error) it reconnects with exponential back-off and subscribes again to everything it was
// subscribed to, resuming each subscription at the clip time its last frame showed. Callers keep
// stable handles; the server's subscription ids change underneath.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>

#include "inbetween/client/client.h"

namespace inbetween::client {

struct ReconnectOptions {
  ClientOptions client;
  Duration initial_backoff{50};
  Duration max_backoff{2000};
  // Give up after this many failed attempts in a row (0: never).
  int max_attempts = 0;
};

struct HandleFrame {
  std::uint32_t handle = 0;  // as returned by subscribe()
  Frame frame;
};

class ReconnectingClient {
 public:
  // The first connection must succeed (a wrong address should fail at once, not retry forever).
  static Result<ReconnectingClient> connect(const HostPort& address,
                                            const ReconnectOptions& options = {});

  // Subscribes and remembers the request, to repeat it after a reconnect. Returns a handle.
  Result<std::uint32_t> subscribe(const SubscribeOptions& options);
  Status unsubscribe(std::uint32_t handle);
  // Changes a subscription's playback and remembers the pause and rate, so that a reconnect
  // resumes it as it was last set (the clip time comes from its last frame, or the seek).
  Result<PlaybackState> change_playback(std::uint32_t handle, const PlaybackChange& change);
  // The current version of a subscription (its skeleton and joints) by handle, or null.
  std::shared_ptr<const SubscriptionInfo> subscription(std::uint32_t handle) const;

  // The next frame of any subscription. A lost connection is repaired on the way (within
  // timeout); an error on timeout, on a subscription ended by the server, or when reconnecting
  // gave up.
  Result<HandleFrame> next_frame(Duration timeout);

  std::uint64_t reconnects() const { return reconnects_; }
  // Whether reconnecting gave up after options.max_attempts failed attempts in a row: the
  // connection is then lost for good (a later next_frame tries again from the first attempt).
  bool gave_up() const { return gave_up_; }
  Client& client() { return *client_; }

 private:
  struct Subscription {
    SubscribeOptions options;
    std::uint32_t server_id = 0;
    std::optional<double> last_clip_time_s;
  };
  ReconnectingClient(HostPort address, ReconnectOptions options, Client client)
      : address_(std::move(address)), options_(std::move(options)), client_(std::move(client)) {}
  // Reconnects and re-subscribes, retrying with back-off until deadline.
  Status repair(std::chrono::steady_clock::time_point deadline);

  HostPort address_;
  ReconnectOptions options_;
  std::optional<Client> client_;
  std::map<std::uint32_t, Subscription> subscriptions_;  // by handle
  std::uint32_t next_handle_ = 1;
  std::uint64_t reconnects_ = 0;
  bool gave_up_ = false;
};

}  // namespace inbetween::client
