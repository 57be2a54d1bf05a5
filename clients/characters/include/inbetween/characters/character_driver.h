// An example game client: several networked characters, each driven by a subscription to a clip
// and played out through its own interpolation buffer a fixed delay behind the server clock.
// It renders nothing; each update() leaves every character's current local pose in pose().
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "inbetween/characters/interpolation_buffer.h"
#include "inbetween/client/client.h"
#include "inbetween/result.h"

namespace inbetween::characters {

struct CharacterOptions {
  std::vector<std::string> clips;  // one character per clip name (names may repeat)
  // How far behind the estimated server clock the characters play: it absorbs network jitter
  // and lost frames; a stall longer than this makes the buffer run dry.
  double delay_s = 0.1;
  std::size_t buffer_frames = 64;
};

struct Character {
  std::string clip;
  std::shared_ptr<const client::SubscriptionInfo> subscription;
  InterpolationBuffer buffer;
  std::vector<Transform> pose;  // one per subscription->joints entry, local space
  PlayoutState state = PlayoutState::kEmpty;
  double clip_time_s = 0.0;  // the clip time pose shows
};

class CharacterDriver {
 public:
  // Subscribes one character per clip on client (which must outlive the driver).
  static Result<CharacterDriver> start(client::Client& client, const CharacterOptions& options);

  // Takes every frame that has arrived, then plays every character at the playout time
  // (estimated server time at local_time − delay). local_time is any monotonic clock.
  Status update(std::chrono::steady_clock::time_point local_time);

  std::span<const Character> characters() const { return characters_; }
  // The server time the last update() played, on the server's clock (seconds).
  double playout_time_s() const { return playout_time_s_; }
  const ServerClock& clock() const { return clock_; }

 private:
  CharacterDriver(client::Client& client, CharacterOptions options)
      : client_(&client), options_(std::move(options)) {}
  Character* find(std::uint32_t subscription_id);

  client::Client* client_;
  CharacterOptions options_;
  std::vector<Character> characters_;
  ServerClock clock_;
  double playout_time_s_ = 0.0;
};

}  // namespace inbetween::characters
