#include "inbetween/nats/nats_client.h"

#include <nats/nats.h>

#include <algorithm>
#include <cstring>
#include <utility>

#include "inbetween/protocol/websocket_message.h"
#include "inbetween/protocol/wire.h"
#include "nats_connection.h"

namespace inbetween::nats {

namespace {

using protocol::Message;

std::string str(const flatbuffers::String* s) { return s ? s->str() : std::string(); }

client::ServerError to_server_error(const protocol::Error& e) {
  return {e.code(), str(e.message()), e.subscription_id(), e.fatal()};
}

std::string error_text(const client::ServerError& e) {
  return protocol::error_code_name(e.code) + ": " + e.message;
}

// A size-prefixed envelope in builder, without its prefix: what goes on NATS.
std::span<const std::uint8_t> body_of(const flatbuffers::FlatBufferBuilder& builder) {
  return builder.GetBufferSpan().subspan(protocol::kSizePrefixBytes);
}

bool valid_prefix(std::string_view prefix) {
  if (prefix.empty()) return false;
  std::size_t start = 0;
  for (;;) {
    const std::size_t dot = std::min(prefix.find('.', start), prefix.size());
    if (!is_subject_token(prefix.substr(start, dot - start))) return false;
    if (dot == prefix.size()) return true;
    start = dot + 1;
  }
}

Result<Character> character_of(const protocol::Envelope& envelope, std::string_view asked) {
  const protocol::Subscribed& s = *envelope.message_as_Subscribed();
  Result<std::shared_ptr<const client::SubscriptionInfo>> info = client::read_subscription(s);
  if (!info) return info.error();
  Character character{str(s.character()), std::move(*info)};
  if (character.name.empty()) character.name = std::string(asked);
  if (!asked.empty() && character.name != asked) {
    return make_error("asked for character '", asked, "', the server answered for '",
                      character.name, "'");
  }
  if (!is_subject_token(character.name)) {
    return make_error("the server named its character '", character.name,
                      "', which is not a subject token");
  }
  return character;
}

}  // namespace

bool is_subject_token(std::string_view name) {
  if (name.empty()) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
           c == '_';
  });
}

Result<const protocol::Envelope*> read_nats_message(std::span<const std::uint8_t> data,
                                                    std::uint32_t max_message_bytes,
                                                    std::vector<std::uint8_t>& buffer,
                                                    std::string_view what) {
  if (data.size() > max_message_bytes) {
    return make_error("a message of ", data.size(), " bytes on ", what, " exceeds the limit of ",
                      max_message_bytes);
  }
  // verify_websocket_message wants free bytes in front of the body (a fresh vector's storage is
  // 8-byte aligned).
  buffer.assign(protocol::kWebSocketHeadroom + data.size(), 0);
  std::copy(data.begin(), data.end(), buffer.begin() + protocol::kWebSocketHeadroom);
  Result<const protocol::Envelope*> envelope = protocol::verify_websocket_message(buffer);
  if (!envelope) {
    return make_error("a malformed message on ", what, ": ", envelope.error().message);
  }
  if (!protocol::is_known_message((*envelope)->message_type())) {
    return make_error("a message on ", what, " of a type this client does not know (",
                      protocol::message_name((*envelope)->message_type()), ")");
  }
  return envelope;
}

// ---------------------------------------------------------------------------------------------

Result<std::shared_ptr<NatsConnection>> NatsConnection::connect(const std::string& servers,
                                                                const std::string& name,
                                                                Duration timeout,
                                                                bool global_message_delivery) {
  natsOptions* options = nullptr;
  if (natsOptions_Create(&options) != NATS_OK) return make_error("cnats: no memory for options");
  struct OptionsGuard {
    natsOptions* o;
    ~OptionsGuard() { natsOptions_Destroy(o); }
  } guard{options};
  // Each URL of the list on its own (trimmed): cnats' own parsing of a comma-separated URL.
  std::vector<std::string> urls;
  for (std::size_t start = 0; start <= servers.size();) {
    const std::size_t comma = std::min(servers.find(',', start), servers.size());
    std::string url = servers.substr(start, comma - start);
    url.erase(0, url.find_first_not_of(' '));
    url.erase(url.find_last_not_of(' ') + 1);
    if (!url.empty()) urls.push_back(std::move(url));
    start = comma + 1;
  }
  if (urls.empty()) return make_error("no NATS URL given");
  std::vector<const char*> url_pointers;
  for (const std::string& url : urls) url_pointers.push_back(url.c_str());
  natsStatus s = natsOptions_SetServers(options, url_pointers.data(), int(url_pointers.size()));
  if (s == NATS_OK) s = natsOptions_SetName(options, name.c_str());
  if (s == NATS_OK) s = natsOptions_SetTimeout(options, timeout.count());
  // Reconnecting: to another node of the list when one goes away, for about 10 s.
  if (s == NATS_OK) s = natsOptions_SetMaxReconnect(options, 40);
  if (s == NATS_OK) s = natsOptions_SetReconnectWait(options, 250);
  if (s == NATS_OK && global_message_delivery) {
    s = natsOptions_UseGlobalMessageDelivery(options, true);
  }
  if (s != NATS_OK) {
    return make_error("NATS URL(s) '", servers, "': ", natsStatus_GetText(s));
  }
  natsConnection* connection = nullptr;
  s = natsConnection_Connect(&connection, options);
  if (s != NATS_OK) {
    return make_error("cannot connect to NATS at ", servers, ": ", natsStatus_GetText(s),
                      s == NATS_NO_SERVER ? " (is nats-server running there?)" : "");
  }
  return std::shared_ptr<NatsConnection>(new NatsConnection(connection));
}

NatsConnection::~NatsConnection() {
  natsConnection_Close(connection_);
  natsConnection_Destroy(connection_);
}

std::string NatsConnection::connected_url() const {
  char url[256] = {};
  if (natsConnection_GetConnectedUrl(connection_, url, sizeof url) != NATS_OK) return {};
  return url;
}

// ---------------------------------------------------------------------------------------------

CharacterWatch::CharacterWatch(std::shared_ptr<NatsConnection> connection,
                               natsSubscription* subscription, std::string name,
                               std::shared_ptr<const client::SubscriptionInfo> info,
                               std::uint32_t max_message_bytes)
    : connection_(std::move(connection)),
      subscription_(subscription),
      name_(std::move(name)),
      decoder_(std::in_place, std::move(info)),
      max_message_bytes_(max_message_bytes) {}

CharacterWatch::CharacterWatch(CharacterWatch&& other) noexcept
    : connection_(std::move(other.connection_)),
      subscription_(std::exchange(other.subscription_, nullptr)),
      name_(std::move(other.name_)),
      decoder_(std::move(other.decoder_)),
      max_message_bytes_(other.max_message_bytes_),
      resubscriptions_(other.resubscriptions_),
      frames_skipped_(other.frames_skipped_) {}

CharacterWatch& CharacterWatch::operator=(CharacterWatch&& other) noexcept {
  if (this != &other) {
    if (subscription_ != nullptr) natsSubscription_Destroy(subscription_);
    connection_ = std::move(other.connection_);
    subscription_ = std::exchange(other.subscription_, nullptr);
    name_ = std::move(other.name_);
    decoder_ = std::move(other.decoder_);
    max_message_bytes_ = other.max_message_bytes_;
    resubscriptions_ = other.resubscriptions_;
    frames_skipped_ = other.frames_skipped_;
  }
  return *this;
}

CharacterWatch::~CharacterWatch() {
  // Before connection_ is released: a subscription must not outlive its connection.
  if (subscription_ != nullptr) {
    natsSubscription_Unsubscribe(subscription_);
    natsSubscription_Destroy(subscription_);
  }
}

std::uint64_t CharacterWatch::frames_dropped_by_nats() const {
  std::int64_t dropped = 0;
  if (subscription_ == nullptr || natsSubscription_GetDropped(subscription_, &dropped) != NATS_OK) {
    return 0;
  }
  return std::uint64_t(std::max<std::int64_t>(dropped, 0));
}

Result<client::Frame> CharacterWatch::next_frame(Duration timeout) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point deadline = Clock::now() + timeout;
  const std::string what = "the frames of character '" + name_ + "'";
  std::vector<std::uint8_t> buffer;
  for (;;) {
    const auto left = std::max<std::int64_t>(
        std::chrono::duration_cast<Duration>(deadline - Clock::now()).count(), 0);
    natsMsg* raw = nullptr;
    const natsStatus s = natsSubscription_NextMsg(&raw, subscription_, left);
    if (s == NATS_TIMEOUT) {
      return make_error("no frame of character '", name_, "' within ", timeout.count(),
                        " ms (is its owner alive?)");
    }
    // Messages cnats dropped for a slow reader: a gap in the sequence, nothing to stop for.
    if (s == NATS_SLOW_CONSUMER) continue;
    if (s != NATS_OK) {
      return make_error("receiving ", what, " failed: ", natsStatus_GetText(s));
    }
    const std::unique_ptr<natsMsg, void (*)(natsMsg*)> msg(raw, natsMsg_Destroy);
    const auto* data = reinterpret_cast<const std::uint8_t*>(natsMsg_GetData(msg.get()));
    Result<const protocol::Envelope*> envelope = read_nats_message(
        {data, std::size_t(natsMsg_GetDataLength(msg.get()))}, max_message_bytes_, buffer, what);
    if (!envelope) return envelope.error();
    const protocol::Envelope& e = **envelope;
    switch (e.message_type()) {
      case Message::PoseFrame: {
        const protocol::PoseFrame& f = *e.message_as_PoseFrame();
        if (f.subscription_id() != decoder_->subscription()->id) {
          ++frames_skipped_;
          continue;
        }
        client::Frame frame;
        if (Status decoded = decoder_->decode(f, frame); !decoded) {
          return make_error("character '", name_, "': ", decoded.error().message);
        }
        return frame;
      }
      case Message::Subscribed: {
        Result<std::shared_ptr<const client::SubscriptionInfo>> info =
            client::read_subscription(*e.message_as_Subscribed());
        if (!info) return make_error("character '", name_, "': ", info.error().message);
        // A new decoder: the new subscription's Compact deltas never refer to the old frames.
        decoder_.emplace(std::move(*info));
        ++resubscriptions_;
        continue;
      }
      case Message::Error:
        return make_error("character '", name_,
                          "' ended: ", error_text(to_server_error(*e.message_as_Error())));
      case Message::Unsubscribed:
        return make_error("character '", name_, "' was removed");
      default:
        continue;  // nothing else belongs on a frames subject; a newer server's addition
    }
  }
}

// ---------------------------------------------------------------------------------------------

NatsClient::NatsClient(std::shared_ptr<NatsConnection> connection, NatsOptions options)
    : connection_(std::move(connection)), options_(std::move(options)) {}
NatsClient::NatsClient(NatsClient&&) noexcept = default;
NatsClient& NatsClient::operator=(NatsClient&&) noexcept = default;
NatsClient::~NatsClient() = default;

Result<NatsClient> NatsClient::connect(const NatsOptions& options) {
  if (!valid_prefix(options.prefix)) {
    return make_error("NATS prefix '", options.prefix,
                      "' is not a subject (tokens of letters, digits, '-' and '_', joined by "
                      "dots)");
  }
  Result<std::shared_ptr<NatsConnection>> connection =
      NatsConnection::connect(options.servers, options.client_name, options.connect_timeout);
  if (!connection) return connection.error();
  return NatsClient(std::move(*connection), options);
}

std::string NatsClient::connected_url() const { return connection_->connected_url(); }

Result<std::string> NatsClient::character_subject(std::string_view name,
                                                  std::string_view leaf) const {
  if (!is_subject_token(name)) {
    return make_error("character name '", name,
                      "' is not a subject token (letters, digits, '-' and '_' only)");
  }
  return options_.prefix + ".character." + std::string(name) + "." + std::string(leaf);
}

Result<const protocol::Envelope*> NatsClient::request(const std::string& subject,
                                                      flatbuffers::FlatBufferBuilder& builder,
                                                      protocol::Message expected,
                                                      const std::string& what) {
  last_failure_ = RequestFailure::kOther;
  last_server_error_.reset();
  const std::span<const std::uint8_t> body = body_of(builder);
  natsMsg* raw = nullptr;
  const natsStatus s =
      natsConnection_Request(&raw, connection_->get(), subject.c_str(), body.data(),
                             int(body.size()), options_.request_timeout.count());
  if (s == NATS_NO_RESPONDERS) {
    last_failure_ = RequestFailure::kNoResponders;
    return make_error(what, ": no responders on ", subject, " (no pose server of prefix '",
                      options_.prefix, "' listens there, or no such character)");
  }
  if (s == NATS_TIMEOUT) {
    last_failure_ = RequestFailure::kTimeout;
    return make_error(what, ": no answer on ", subject, " within ",
                      options_.request_timeout.count(), " ms");
  }
  if (s != NATS_OK) return make_error(what, " on ", subject, " failed: ", natsStatus_GetText(s));
  const std::unique_ptr<natsMsg, void (*)(natsMsg*)> msg(raw, natsMsg_Destroy);
  const auto* data = reinterpret_cast<const std::uint8_t*>(natsMsg_GetData(msg.get()));
  Result<const protocol::Envelope*> envelope =
      read_nats_message({data, std::size_t(natsMsg_GetDataLength(msg.get()))},
                        options_.max_message_bytes, reply_, "the reply to " + what);
  if (!envelope) return envelope.error();
  const protocol::Envelope& e = **envelope;
  if (e.message_type() == Message::Error) {
    last_failure_ = RequestFailure::kRefused;
    last_server_error_ = to_server_error(*e.message_as_Error());
    return make_error("the server refused ", what, ": ", error_text(*last_server_error_));
  }
  if (e.message_type() != expected) {
    return make_error(what, ": the server answered with ", protocol::message_name(e.message_type()),
                      " instead of ", protocol::message_name(expected));
  }
  last_failure_ = RequestFailure::kNone;
  return envelope;
}

Result<std::vector<client::ClipInfo>> NatsClient::list_clips() {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, next_request_id_++, protocol::CreateListClips(b));
  Result<const protocol::Envelope*> reply =
      request(options_.prefix + ".clips", b, Message::ClipList, "ListClips");
  if (!reply) return reply.error();
  std::vector<client::ClipInfo> clips;
  const protocol::ClipList& list = *(*reply)->message_as_ClipList();
  if (list.clips()) {
    for (const protocol::ClipInfo* c : *list.clips()) {
      clips.push_back(
          {str(c->name()), c->duration(), c->joint_count(), c->start_time(), c->float_count()});
    }
  }
  return clips;
}

Result<Character> NatsClient::create(const client::SubscribeOptions& o, std::string_view name) {
  if (!o.composition.empty()) {
    return make_error(
        "creating a character from a composition is not supported over NATS by "
        "this client; give a clip");
  }
  if (!name.empty() && !is_subject_token(name)) {
    return make_error("character name '", name,
                      "' is not a subject token (letters, digits, '-' and '_' only)");
  }
  flatbuffers::FlatBufferBuilder b;
  const auto joints = o.joints.empty() ? 0 : b.CreateVectorOfStrings(o.joints);
  flatbuffers::Offset<protocol::RootMotionRequest> root_motion;
  if (o.root_motion) {
    root_motion = protocol::CreateRootMotionRequest(
        b, o.root_motion->empty() ? 0 : b.CreateString(*o.root_motion));
  }
  const auto clip = b.CreateString(o.clip);
  const auto character = name.empty() ? 0 : b.CreateString(name);
  protocol::SubscribeBuilder s(b);
  s.add_clip(clip);
  s.add_rate(o.rate);
  s.add_start_time(o.start_time_s);
  s.add_loop_mode(static_cast<protocol::LoopMode>(o.loop));
  s.add_space(o.space == client::Space::kModel ? protocol::Space::Model : protocol::Space::Local);
  if (!joints.IsNull()) s.add_joints(joints);
  s.add_send_hz(o.send_hz);
  s.add_paused(o.paused);
  s.add_encoding(o.encoding == client::Encoding::kCompact ? protocol::Encoding::Compact
                                                          : protocol::Encoding::Float32);
  if (!root_motion.IsNull()) s.add_root_motion(root_motion);
  if (!character.IsNull()) s.add_character(character);
  protocol::finish_envelope(b, next_request_id_++, s.Finish());
  const std::string what =
      name.empty() ? "creating a character of '" + o.clip + "'"
                   : "creating character '" + std::string(name) + "' of '" + o.clip + "'";
  Result<const protocol::Envelope*> reply =
      request(options_.prefix + ".create", b, Message::Subscribed, what);
  if (!reply) return reply.error();
  return character_of(**reply, name);
}

Result<Character> NatsClient::describe(std::string_view name) {
  Result<std::string> subject = character_subject(name, "describe");
  if (!subject) return subject.error();
  // The owner answers anything here; a Ping is the smallest message that says nothing else.
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, next_request_id_++, protocol::CreatePing(b, 0));
  Result<const protocol::Envelope*> reply =
      request(*subject, b, Message::Subscribed, "describing character '" + std::string(name) + "'");
  if (!reply) return reply.error();
  return character_of(**reply, name);
}

Result<CharacterWatch> NatsClient::watch(std::string_view name) {
  Result<std::string> subject = character_subject(name, "frames");
  if (!subject) return subject.error();
  natsSubscription* subscription = nullptr;
  natsStatus s = natsConnection_SubscribeSync(&subscription, connection_->get(), subject->c_str());
  // The subscription must be on the NATS server before describe's answer, or frames between
  // the two would be lost.
  if (s == NATS_OK)
    s = natsConnection_FlushTimeout(connection_->get(), options_.request_timeout.count());
  if (s != NATS_OK) {
    natsSubscription_Destroy(subscription);
    return make_error("subscribing to ", *subject, " failed: ", natsStatus_GetText(s));
  }
  Result<Character> character = describe(name);
  if (!character) {
    natsSubscription_Destroy(subscription);
    return character.error();
  }
  return CharacterWatch(connection_, subscription, character->name,
                        std::move(character->subscription), options_.max_message_bytes);
}

Result<client::PlaybackState> NatsClient::change_playback(std::string_view name,
                                                          const client::PlaybackChange& change) {
  Result<std::string> subject = character_subject(name, "control");
  if (!subject) return subject.error();
  flatbuffers::FlatBufferBuilder b;
  auto optional = [](const auto& value) {
    using T = typename std::decay_t<decltype(value)>::value_type;
    return value ? flatbuffers::Optional<T>(*value)
                 : flatbuffers::Optional<T>(flatbuffers::nullopt);
  };
  protocol::finish_envelope(
      b, next_request_id_++,
      protocol::CreateChangePlayback(b, 0, optional(change.paused), optional(change.seek_time_s),
                                     optional(change.rate)));
  Result<const protocol::Envelope*> reply =
      request(*subject, b, Message::PlaybackChanged,
              "changing the playback of character '" + std::string(name) + "'");
  if (!reply) return reply.error();
  const protocol::PlaybackChanged& p = *(*reply)->message_as_PlaybackChanged();
  return client::PlaybackState{p.subscription_id(), p.tick(), p.time(), p.rate(), p.paused()};
}

Status NatsClient::remove(std::string_view name) {
  Result<std::string> subject = character_subject(name, "control");
  if (!subject) return subject.error();
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, next_request_id_++, protocol::CreateUnsubscribe(b, 0));
  Result<const protocol::Envelope*> reply =
      request(*subject, b, Message::Unsubscribed, "removing character '" + std::string(name) + "'");
  if (!reply) return reply.error();
  return {};
}

}  // namespace inbetween::nats
