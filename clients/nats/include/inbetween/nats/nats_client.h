// The C++ client of an Inbetween cluster on NATS (schema/README.md, "A cluster on NATS"): list
// clips, create a character, describe it, change its playback, remove it, and watch its frames
// from any NATS node. Requests go through the servers' queue group (PREFIX.clips, PREFIX.create)
// or to a character's owner (PREFIX.character.NAME.control / .describe); frames arrive on
// PREFIX.character.NAME.frames. Every message is one Envelope as a plain FlatBuffer, verified
// before use. Built on cnats; every call blocks with a deadline.
//
// A NatsClient may be used by one thread at a time; a CharacterWatch by one thread at a time,
// independently of its client (cnats connections are thread-safe). A watch keeps the connection
// it was made on alive.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "inbetween/client/client.h"
#include "inbetween/result.h"

struct __natsConnection;
struct __natsSubscription;

namespace inbetween::nats {

using client::Duration;

struct NatsOptions {
  // One NATS URL or several, comma-separated ("nats://a:4222,nats://b:4222"); cnats picks one and
  // fails over to the others.
  std::string servers = "nats://127.0.0.1:4222";
  // The cluster's subject prefix (serve --nats-prefix).
  std::string prefix = "inbetween";
  // For the NATS server's connection list.
  std::string client_name = "inbetween-nats-client";
  Duration connect_timeout{3000};
  Duration request_timeout{5000};  // each request's wait for its reply
  // The largest message accepted; a larger one is an error naming its size.
  std::uint32_t max_message_bytes = 64u << 20;
};

// A cluster's character as its owner described it (Subscribed with character set).
struct Character {
  std::string name;
  std::shared_ptr<const client::SubscriptionInfo> subscription;
};

// Why a request failed, besides the message: callers (the CLI, tests) branch on it.
enum class RequestFailure {
  kNone,
  kNoResponders,  // no server (or no owner of the character) listens on the subject
  kTimeout,       // a listener took longer than request_timeout
  kRefused,       // the server answered Error (last_server_error() has it)
  kOther,         // the connection, a malformed or unexpected reply
};

class NatsConnection;  // the shared cnats connection (private)

// The frames of one character, decoded with the skeleton they belong to. A Subscribed (reason
// Reloaded) on the frames subject replaces the subscription: a reload, or a new owner after a
// takeover; frames of another subscription id than the current one (an old owner still
// draining) are skipped and counted.
class CharacterWatch {
 public:
  CharacterWatch(CharacterWatch&&) noexcept;
  CharacterWatch& operator=(CharacterWatch&&) noexcept;
  ~CharacterWatch();

  // The next frame, waiting at most timeout. An error on timeout (naming the character), when the
  // owner ends the character (an Error or Unsubscribed on the frames subject), on a frame that
  // does not decode, or when the connection is closed.
  Result<client::Frame> next_frame(Duration timeout);

  const std::string& name() const { return name_; }
  const std::shared_ptr<const client::SubscriptionInfo>& subscription() const {
    return decoder_->subscription();
  }
  // How many times a Subscribed replaced the subscription (reloads and takeovers).
  std::uint64_t resubscriptions() const { return resubscriptions_; }
  // Frames skipped because they belonged to another subscription id than the current one.
  std::uint64_t frames_skipped() const { return frames_skipped_; }
  // Messages cnats discarded because this watcher fell behind (its pending limit).
  std::uint64_t frames_dropped_by_nats() const;

 private:
  friend class NatsClient;
  CharacterWatch(std::shared_ptr<NatsConnection> connection, __natsSubscription* subscription,
                 std::string name, std::shared_ptr<const client::SubscriptionInfo> info,
                 std::uint32_t max_message_bytes);

  std::shared_ptr<NatsConnection> connection_;
  __natsSubscription* subscription_ = nullptr;
  std::string name_;
  std::optional<client::FrameDecoder> decoder_;
  std::uint32_t max_message_bytes_ = 0;
  std::uint64_t resubscriptions_ = 0;
  std::uint64_t frames_skipped_ = 0;
};

class NatsClient {
 public:
  // Connects to one of options.servers within options.connect_timeout. The prefix must be a
  // valid subject (tokens of letters, digits, '-' and '_', separated by dots).
  static Result<NatsClient> connect(const NatsOptions& options);

  NatsClient(NatsClient&&) noexcept;
  NatsClient& operator=(NatsClient&&) noexcept;
  ~NatsClient();

  // PREFIX.clips: the clips of whichever server answers (every server of a cluster serves the
  // same library).
  Result<std::vector<client::ClipInfo>> list_clips();
  // PREFIX.create: a new character playing options (a clip; compositions are not sent over NATS
  // by this client), named name, or by the server when name is empty. options.clip and the
  // playback fields mean what they mean for Client::subscribe.
  Result<Character> create(const client::SubscribeOptions& options, std::string_view name = {});
  // PREFIX.character.NAME.describe: the character's current subscription, from its owner.
  Result<Character> describe(std::string_view name);
  // Subscribes to the character's frames, then describes it (so no frame after the description
  // is missed).
  Result<CharacterWatch> watch(std::string_view name);
  // PREFIX.character.NAME.control with ChangePlayback.
  Result<client::PlaybackState> change_playback(std::string_view name,
                                                const client::PlaybackChange& change);
  // PREFIX.character.NAME.control with Unsubscribe: the character ends.
  Status remove(std::string_view name);

  // Why the last failed request failed, and the Error the server answered it with, if any.
  RequestFailure last_failure() const { return last_failure_; }
  const std::optional<client::ServerError>& last_server_error() const { return last_server_error_; }
  const NatsOptions& options() const { return options_; }
  // The URL cnats is connected to now ("nats://127.0.0.1:4222").
  std::string connected_url() const;

 private:
  NatsClient(std::shared_ptr<NatsConnection> connection, NatsOptions options);
  // Sends the finished envelope in builder to subject and waits for the reply, which must be
  // expected (an Error becomes an error recorded in last_server_error_). The reply's bytes are
  // kept in reply_ while the caller reads the returned envelope.
  Result<const protocol::Envelope*> request(const std::string& subject,
                                            flatbuffers::FlatBufferBuilder& builder,
                                            protocol::Message expected, const std::string& what);
  Result<std::string> character_subject(std::string_view name, std::string_view leaf) const;

  std::shared_ptr<NatsConnection> connection_;
  NatsOptions options_;
  std::uint32_t next_request_id_ = 1;
  std::vector<std::uint8_t> reply_;
  RequestFailure last_failure_ = RequestFailure::kNone;
  std::optional<client::ServerError> last_server_error_;
};

// True when name can be one subject token: non-empty, letters, digits, '-' and '_' only (a
// character name or a prefix's token).
bool is_subject_token(std::string_view name);

// Verifies a message received from NATS (a plain FlatBuffer, or a size-prefixed one sent without
// its prefix) into buffer (resized; it keeps the envelope's bytes) and checks its union tag is
// one this build knows. what names the subject in errors.
Result<const protocol::Envelope*> read_nats_message(std::span<const std::uint8_t> data,
                                                    std::uint32_t max_message_bytes,
                                                    std::vector<std::uint8_t>& buffer,
                                                    std::string_view what);

}  // namespace inbetween::nats
