// An example game client: several networked characters, each driven by a subscription to a clip
// and played out through its own interpolation buffer a fixed delay behind the server clock.
// It renders nothing; each update() leaves every character's current local pose in pose().
//
// With a state machine (CharacterOptions::states, protocol 1.4) each character is instead a
// composition subscription that moves through the states in order (idle → walk → run → idle …),
// each held for hold_s seconds of composition time, by asking the server for a crossfade to the
// next state's clip: the server blends, the client only says when.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "inbetween/characters/interpolation_buffer.h"
#include "inbetween/client/client.h"
#include "inbetween/result.h"

namespace inbetween::characters {

// A state of the state machine: the clip it plays (looping, from its start when entered) and how
// long it lasts, in seconds of composition time, before the crossfade to the next state.
struct CharacterState {
  std::string clip;
  double hold_s = 2.0;
};

struct CharacterOptions {
  std::vector<std::string> clips;  // one character per clip name (names may repeat)
  // Non-empty: `characters` characters run this state machine (clips is then unused); character
  // k starts in state k mod states.size(), so that they do not all change at once.
  std::vector<CharacterState> states;
  std::size_t characters = 1;
  double crossfade_s = 0.4;  // ≥ 0
  bool smoothstep = true;
  // How far behind the estimated server clock the characters play: it absorbs network jitter
  // and lost frames; a stall longer than this makes the buffer run dry.
  double delay_s = 0.1;
  std::size_t buffer_frames = 64;
};

// A crossfade the state machine asked for, and the server's answer.
struct Transition {
  std::size_t from = 0, to = 0;  // state indices
  client::CompositionState changed;  // the layers from changed.tick (composition time .time_s)
};

struct Character {
  std::string clip;  // the clip, or for a state machine the current state's clip
  std::shared_ptr<const client::SubscriptionInfo> subscription;
  InterpolationBuffer buffer;
  std::vector<Transform> pose;  // one per subscription->joints entry, local space
  PlayoutState state = PlayoutState::kEmpty;
  double clip_time_s = 0.0;  // the clip time pose shows (a state machine's: composition time)
  // State machines only: the current state, the composition time it was entered at, the
  // composition time of the latest frame, and every crossfade so far.
  std::size_t machine_state = 0;
  double state_since_s = 0.0;
  double latest_time_s = 0.0;
  std::vector<Transition> transitions = {};
};

class CharacterDriver {
 public:
  // Subscribes one character per clip on client (which must outlive the driver).
  static Result<CharacterDriver> start(client::Client& client, const CharacterOptions& options);

  // Takes every frame that has arrived, requests the crossfades that are due, then plays every
  // character at the playout time (estimated server time at local_time − delay). local_time is
  // any monotonic clock.
  Status update(std::chrono::steady_clock::time_point local_time);

  std::span<const Character> characters() const { return characters_; }
  // The server time the last update() played, on the server's clock (seconds).
  double playout_time_s() const { return playout_time_s_; }
  const ServerClock& clock() const { return clock_; }

 private:
  CharacterDriver(client::Client& client, CharacterOptions options)
      : client_(&client), options_(std::move(options)) {}
  static Result<CharacterDriver> start_state_machines(client::Client& client,
                                                      const CharacterOptions& options);
  Character* find(std::uint32_t subscription_id);
  // A state machine's character whose state has been held long enough moves to the next one.
  Status advance_states();

  client::Client* client_;
  CharacterOptions options_;
  std::vector<Character> characters_;
  ServerClock clock_;
  double playout_time_s_ = 0.0;
};

}  // namespace inbetween::characters
