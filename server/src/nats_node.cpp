#include "nats_node.h"

#include <flatbuffers/base.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <random>

#include "inbetween/log_escape.h"
#include "inbetween/protocol/websocket_message.h"

namespace inbetween::server {

namespace {

using protocol::ErrorCode;

// Names are one subject token: letters, digits, '-' and '_', at most this long.
constexpr std::size_t kMaxNameLength = 64;

bool valid_name(std::string_view name) {
  if (name.empty() || name.size() > kMaxNameLength) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           c == '-' || c == '_';
  });
}

std::uint64_t fnv1a(std::string_view text, std::uint64_t h = 14695981039346656037ull) {
  for (const char c : text) {
    h ^= std::uint8_t(c);
    h *= 1099511628211ull;
  }
  return h;
}

// The rendezvous weight of a (character, server) pair: every server computes the same, so they
// agree on a new owner without talking. FNV-1a, then SplitMix64's finaliser to spread it.
std::uint64_t rendezvous(std::string_view name, std::string_view server) {
  std::uint64_t h = fnv1a(server, fnv1a(std::string_view("\0", 1), fnv1a(name)));
  h ^= h >> 30;
  h *= 0xbf58476d1ce4e5b9ull;
  h ^= h >> 27;
  h *= 0x94d049bb133111ebull;
  return h ^ (h >> 31);
}

// A character's subscription id: its name's hash (never 0), the same on every owner, so a
// watcher's frames keep their id across a takeover.
std::uint32_t character_id(std::string_view name) {
  const std::uint64_t h = fnv1a(name);
  const auto id = std::uint32_t(h ^ (h >> 32));
  return id == 0 ? 1 : id;
}

std::int64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return std::int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string random_hex(std::size_t digits) {
  std::random_device device;
  std::mt19937_64 rng(device());
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < digits; ++i) out += kHex[rng() & 15];
  return out;
}

std::string nats_error(natsStatus status) {
  const char* last = nats_GetLastError(nullptr);
  return std::string(natsStatus_GetText(status)) + (last && *last ? std::string(": ") + last : "");
}

}  // namespace

// What a cnats callback may reach: the I/O context while the node is open.
struct NatsNode::Mailbox {
  std::mutex mutex;
  asio::io_context* io = nullptr;
  NatsNode* node = nullptr;
  std::uint32_t max_message_bytes = 0;
};

// One per NATS subscription, freed by cnats' completion callback (after its last message).
struct NatsNode::Closure {
  std::shared_ptr<Mailbox> mailbox;
  Kind kind;
  std::string name;
};

Result<std::unique_ptr<NatsNode>> NatsNode::connect(Server::Impl& server) {
  const ServerConfig& config = server.config;
  if (!valid_name(config.nats_prefix)) {
    return make_error("the NATS prefix must be letters, digits, '-' and '_' (one subject token), "
                      "got '",
                      escape_for_log(config.nats_prefix), "'");
  }
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  std::string id = std::string(host) + "-" + std::to_string(getpid()) + "-" + random_hex(8);
  std::replace_if(id.begin(), id.end(), [](char c) { return c == '.' || c == ' '; }, '_');

  natsOptions* options = nullptr;
  std::vector<const char*> urls;
  for (const std::string& url : config.nats_servers) urls.push_back(url.c_str());
  std::string joined;
  for (const std::string& url : config.nats_servers) joined += (joined.empty() ? "" : ",") + url;
  natsStatus status = natsOptions_Create(&options);
  if (status == NATS_OK) status = natsOptions_SetServers(options, urls.data(), int(urls.size()));
  if (status == NATS_OK) status = natsOptions_SetName(options, ("inbetween " + id).c_str());
  // One delivery pool instead of a thread per subscription (two per character).
  if (status == NATS_OK) status = natsOptions_UseGlobalMessageDelivery(options, true);
  // Its own heartbeats and frames are of no use to it.
  if (status == NATS_OK) status = natsOptions_SetNoEcho(options, true);
  if (status == NATS_OK) status = natsOptions_SetReconnectWait(options, 250);
  if (status == NATS_OK) status = natsOptions_SetMaxReconnect(options, -1);
  natsConnection* connection = nullptr;
  if (status == NATS_OK) status = natsConnection_Connect(&connection, options);
  natsOptions_Destroy(options);
  if (status != NATS_OK) {
    return make_error("cannot connect to NATS at ", escape_for_log(joined), ": ",
                      nats_error(status));
  }
  server.log->info("NATS: connected to {} as server {} (prefix {})", escape_for_log(joined), id,
                   config.nats_prefix);
  return std::unique_ptr<NatsNode>(new NatsNode(server, connection, std::move(id)));
}

NatsNode::NatsNode(Server::Impl& server, natsConnection* connection, std::string id)
    : server_(server),
      connection_(connection),
      id_(std::move(id)),
      prefix_(server.config.nats_prefix),
      mailbox_(std::make_shared<Mailbox>()),
      heartbeat_timer_(server.io) {
  mailbox_->io = &server.io;
  mailbox_->node = this;
  mailbox_->max_message_bytes = server.config.max_message_bytes;
}

NatsNode::~NatsNode() {
  {
    std::lock_guard lock(mailbox_->mutex);
    mailbox_->node = nullptr;
  }
  for (auto& [id, character] : characters_) {
    unsubscribe(character.control);
    unsubscribe(character.describe);
  }
  unsubscribe(clips_);
  unsubscribe(create_);
  unsubscribe(heartbeats_);
  if (!closed_) natsConnection_Close(connection_);
  natsConnection_Destroy(connection_);
}

void NatsNode::start() {
  clips_ = subscribe(prefix_ + ".clips", Kind::kClips, prefix_ + ".servers");
  create_ = subscribe(prefix_ + ".create", Kind::kCreate, prefix_ + ".servers");
  heartbeats_ = subscribe(prefix_ + ".heartbeat", Kind::kHeartbeat);
  // Subscribed at the NATS server before the first heartbeat says this server is there.
  if (const natsStatus status = natsConnection_FlushTimeout(connection_, 2000); status != NATS_OK) {
    server_.log->warn("NATS: subscriptions not confirmed: {}", nats_error(status));
  }
  send_heartbeat();
  heartbeat_timer_.expires_after(server_.config.nats_heartbeat);
  heartbeat_timer_.async_wait([this](const std::error_code& ec) {
    if (!ec) on_heartbeat_timer();
  });
}

void NatsNode::on_heartbeat_timer() {
  if (closed_) return;
  check_peers();
  if (draining_ && !busy()) {
    finish();
    return;
  }
  send_heartbeat();
  heartbeat_timer_.expires_after(server_.config.nats_heartbeat);
  heartbeat_timer_.async_wait([this](const std::error_code& ec) {
    if (!ec) on_heartbeat_timer();
  });
}

natsSubscription* NatsNode::subscribe(const std::string& subject, Kind kind,
                                      const std::string& queue, const std::string& name) {
  auto* closure = new Closure{mailbox_, kind, name};
  natsSubscription* subscription = nullptr;
  const natsStatus status =
      queue.empty()
          ? natsConnection_Subscribe(&subscription, connection_, subject.c_str(), on_message,
                                     closure)
          : natsConnection_QueueSubscribe(&subscription, connection_, subject.c_str(),
                                          queue.c_str(), on_message, closure);
  if (status != NATS_OK) {
    delete closure;
    server_.log->error("NATS: cannot subscribe to {}: {}", escape_for_log(subject),
                       nats_error(status));
    return nullptr;
  }
  natsSubscription_SetOnCompleteCB(subscription, on_complete, closure);
  return subscription;
}

void NatsNode::unsubscribe(natsSubscription*& subscription) {
  if (subscription == nullptr) return;
  natsSubscription_Unsubscribe(subscription);
  natsSubscription_Destroy(subscription);
  subscription = nullptr;
}

void NatsNode::on_complete(void* closure) { delete static_cast<Closure*>(closure); }

// On a cnats thread: copy, post, return.
void NatsNode::on_message(natsConnection*, natsSubscription*, natsMsg* msg, void* closure_ptr) {
  const auto& closure = *static_cast<Closure*>(closure_ptr);
  Received received{closure.kind, closure.name, {}, {}, false};
  if (const char* reply = natsMsg_GetReply(msg)) received.reply = reply;
  const auto length = std::size_t(std::max(0, natsMsg_GetDataLength(msg)));
  std::lock_guard lock(closure.mailbox->mutex);
  if (closure.mailbox->node == nullptr) {
    natsMsg_Destroy(msg);
    return;
  }
  // Heartbeats are bounded by NATS' payload limit; requests by the server's message limit.
  if (closure.kind != Kind::kHeartbeat && length > closure.mailbox->max_message_bytes) {
    received.too_large = true;
  } else {
    received.data.resize(protocol::kWebSocketHeadroom + length);
    if (length > 0) {
      std::memcpy(received.data.data() + protocol::kWebSocketHeadroom, natsMsg_GetData(msg),
                  length);
    }
  }
  natsMsg_Destroy(msg);
  NatsNode* node = closure.mailbox->node;
  asio::post(*closure.mailbox->io, [node, received = std::move(received), length]() mutable {
    node->handle(received, length);
  });
}

void NatsNode::handle(Received& message, std::size_t length) {
  if (closed_) return;
  if (message.too_large) {
    reply_error(message.reply, ErrorCode::MessageTooLarge,
                fmt::format("a message of {} bytes is over this server's limit of {} bytes", length,
                            server_.config.max_message_bytes),
                0);
    return;
  }
  // The body as it came (verification may move it), for a Subscribe that becomes a character.
  const std::vector<std::uint8_t> body(message.data.begin() + protocol::kWebSocketHeadroom,
                                       message.data.end());
  Result<const protocol::Envelope*> verified =
      protocol::verify_websocket_message(std::span(message.data));
  Character* character = nullptr;
  if (message.kind == Kind::kControl || message.kind == Kind::kDescribe) {
    character = find(message.name);
    if (character == nullptr) return;  // removed while the message was on its way
  }
  if (message.kind == Kind::kDescribe) {
    // Anything asks for it, an empty message too: the request id is the only thing read.
    if (const Subscription* sub = server_.scheduler.table().find(character->ref)) {
      server_.encode_subscribed(*sub, protocol::SubscribedReason::Subscribed,
                                verified ? (*verified)->request_id() : 0, character->name);
      publish_reply(message.reply);
    }
    return;
  }
  if (!verified) {
    if (message.kind == Kind::kHeartbeat) {
      server_.log->warn("NATS: a malformed heartbeat ({} bytes): {}", length,
                        escape_for_log(verified.error().message));
      return;
    }
    reply_error(message.reply, ErrorCode::MalformedMessage,
                "not a valid Envelope: " + verified.error().message, 0);
    return;
  }
  const protocol::Envelope& envelope = **verified;
  const protocol::Message type = envelope.message_type();
  const std::uint32_t rid = envelope.request_id();
  if (!protocol::is_known_message(type)) {
    if (message.kind != Kind::kHeartbeat) {
      reply_error(message.reply, ErrorCode::UnknownMessage,
                  "message type " + std::to_string(unsigned(type)) + " is not part of protocol " +
                      std::to_string(protocol::kProtocolMajor) + "." +
                      std::to_string(protocol::kProtocolMinor),
                  rid);
    }
    return;
  }
  switch (message.kind) {
    case Kind::kHeartbeat:
      if (type == protocol::Message::Heartbeat) on_heartbeat(*envelope.message_as_Heartbeat());
      return;
    case Kind::kClips:
      if (type != protocol::Message::ListClips) {
        reply_error(message.reply, ErrorCode::BadRequest,
                    prefix_ + ".clips takes ListClips, not " + protocol::message_name(type), rid);
        return;
      }
      return on_clips(rid, message.reply);
    case Kind::kCreate:
      return on_create(envelope, body, message.reply);
    case Kind::kControl:
      return on_control(*character, envelope, message.reply);
    case Kind::kDescribe:
      return;
  }
}

void NatsNode::on_clips(std::uint32_t rid, const std::string& reply) {
  flatbuffers::FlatBufferBuilder& b = server_.reply_builder;
  b.Clear();
  const auto list = server_.build_clip_list(b);
  protocol::finish_envelope(b, rid, list);
  publish_reply(reply);
}

void NatsNode::on_create(const protocol::Envelope& envelope, std::span<const std::uint8_t> body,
                         const std::string& reply) {
  const std::uint32_t rid = envelope.request_id();
  if (draining_) {
    reply_error(reply, ErrorCode::ShuttingDown, "this server is draining: ask again", rid);
    return;
  }
  const protocol::Subscribe* request = envelope.message_as_Subscribe();
  if (request == nullptr) {
    reply_error(reply, ErrorCode::BadRequest,
                prefix_ + ".create takes Subscribe, not " +
                    protocol::message_name(envelope.message_type()),
                rid);
    return;
  }
  std::string name;
  if (request->character() != nullptr && request->character()->size() > 0) {
    name = request->character()->str();
    if (!valid_name(name)) {
      reply_error(reply, ErrorCode::BadRequest,
                  fmt::format("character name '{}' must be 1 to {} letters, digits, '-' or '_' "
                              "(it is a NATS subject token)",
                              escape_for_log(name.substr(0, 200)), kMaxNameLength),
                  rid);
      return;
    }
    if (live_anywhere(name)) {
      reply_error(reply, ErrorCode::BadRequest,
                  "character '" + name + "' is already live in the cluster", rid);
      return;
    }
  } else {
    do name = "c-" + random_hex(12);
    while (live_anywhere(name));
  }
  if (std::optional<Refusal> refusal = create(name, *request, body, nullptr, 0)) {
    reply_error(reply, refusal->code, refusal->message, rid);
    return;
  }
  const Character& character = characters_.at(character_id(name));
  server_.encode_subscribed(*server_.scheduler.table().find(character.ref),
                            protocol::SubscribedReason::Subscribed, rid, name);
  publish_reply(reply);
}

std::optional<Refusal> NatsNode::create(const std::string& name,
                                        const protocol::Subscribe& request,
                                        std::span<const std::uint8_t> request_bytes,
                                        const RemoteCharacter* from,
                                        std::int64_t from_wall_clock_ns) {
  const std::uint32_t id = character_id(name);
  if (const auto it = characters_.find(id); it != characters_.end()) {
    return Refusal{ErrorCode::BadRequest, "character name '" + name + "' hashes like '" +
                                              it->second.name + "', live here: choose another"};
  }
  Subscription sub;
  if (std::optional<Refusal> refusal =
          server_.subscription_for(request, kPeer, 0, SIZE_MAX, sub)) {
    return refusal;
  }
  sub.connection = kConnection;
  sub.id = id;
  if (from != nullptr) {
    ++takeovers_;
    // Resume where the old owner's state says it is now (at the next tick's instant).
    const double hz = server_.config.tick_hz;
    const Clock::time_point now = Clock::now();
    const std::int64_t wall_at_tick =
        realtime_ns() + std::chrono::duration_cast<std::chrono::nanoseconds>(
                            server_.tick_time(server_.next_tick) - now)
                            .count();
    const double elapsed_s = std::max(0.0, double(wall_at_tick - from_wall_clock_ns) * 1e-9);
    const double time_s =
        from->paused ? from->time_s : from->time_s + double(from->rate) * elapsed_s;
    sub.playback = Playback(server_.next_tick, time_s, from->rate, from->paused);
    // The frames the old owner may have sent since its state was taken: never repeat a number.
    sub.sequence =
        from->sequence + std::uint64_t(std::ceil(elapsed_s * sub.schedule.send_hz(hz)));
  }
  server_.charge(kPeer, sub.cost, +1);
  const std::string subject = prefix_ + ".character." + name;
  Character character;
  character.name = name;
  character.frames_subject = subject + ".frames";
  character.request.assign(request_bytes.begin(), request_bytes.end());
  character.ref = server_.scheduler.table().add(std::move(sub));
  character.control = subscribe(subject + ".control", Kind::kControl, {}, name);
  character.describe = subscribe(subject + ".describe", Kind::kDescribe, {}, name);
  characters_.emplace(id, std::move(character));
  return std::nullopt;
}

void NatsNode::remove(std::uint32_t id, const std::string& why) {
  const auto it = characters_.find(id);
  if (it == characters_.end()) return;
  Character& character = it->second;
  server_.log->info("NATS: character {} ends here: {}", character.name, why);
  unsubscribe(character.control);
  unsubscribe(character.describe);
  if (const Subscription* sub = server_.scheduler.table().find(character.ref)) {
    server_.charge(kPeer, sub->cost, -1);
    server_.scheduler.table().remove(character.ref);
  }
  characters_.erase(it);
}

NatsNode::Character* NatsNode::find(const std::string& name) {
  const auto it = characters_.find(character_id(name));
  return it != characters_.end() && it->second.name == name ? &it->second : nullptr;
}

bool NatsNode::live_anywhere(const std::string& name) const {
  if (const auto it = characters_.find(character_id(name));
      it != characters_.end() && it->second.name == name) {
    return true;
  }
  for (const auto& [id, peer] : peers_) {
    for (const RemoteCharacter& c : peer.characters) {
      if (c.name == name) return true;
    }
  }
  return false;
}

void NatsNode::on_control(Character& character, const protocol::Envelope& envelope,
                          const std::string& reply) {
  const std::uint32_t rid = envelope.request_id();
  Subscription* sub = server_.scheduler.table().find(character.ref);
  if (sub == nullptr) return;
  if (const protocol::ChangePlayback* change = envelope.message_as_ChangePlayback()) {
    if (std::optional<Refusal> refusal = server_.change_playback(*sub, *change)) {
      reply_error(reply, refusal->code, refusal->message, rid);
      return;
    }
    server_.encode_playback_changed(*sub, rid);
    publish_reply(reply);
    return;
  }
  if (envelope.message_type() == protocol::Message::Unsubscribe) {
    const std::uint32_t id = sub->id;
    remove(id, "unsubscribed");
    flatbuffers::FlatBufferBuilder& b = server_.reply_builder;
    b.Clear();
    protocol::finish_envelope(b, rid, protocol::CreateUnsubscribed(b, id));
    publish_reply(reply);
    return;
  }
  reply_error(reply, ErrorCode::BadRequest,
              "a character's control subject takes ChangePlayback or Unsubscribe, not " +
                  protocol::message_name(envelope.message_type()),
              rid);
}

void NatsNode::on_heartbeat(const protocol::Heartbeat& heartbeat) {
  if (heartbeat.server() == nullptr || heartbeat.server()->size() == 0) return;
  const std::string server = heartbeat.server()->str();
  if (server == id_) return;
  auto [it, joined] = peers_.try_emplace(server);
  Peer& peer = it->second;
  if (joined) server_.log->info("NATS: server {} joined", escape_for_log(server));
  if (heartbeat.draining() && !peer.draining) {
    server_.log->info("NATS: server {} drains", escape_for_log(server));
  }
  peer.last_seen = Clock::now();
  peer.draining = heartbeat.draining();
  peer.wall_clock_ns = heartbeat.wall_clock_ns();
  peer.characters.clear();
  if (heartbeat.characters() == nullptr) return;
  for (const protocol::CharacterState* state : *heartbeat.characters()) {
    if (state == nullptr || state->name() == nullptr || state->request() == nullptr) continue;
    RemoteCharacter c;
    c.name = state->name()->str();
    c.request.assign(state->request()->begin(), state->request()->end());
    c.time_s = state->time();
    c.rate = state->rate();
    c.paused = state->paused();
    c.sequence = state->sequence();
    // Two owners (a takeover seen late, or a race of creates): the hash decides, and a drain
    // ends here once someone else has it.
    if (find(c.name) != nullptr) {
      if (draining_) {
        remove(character_id(c.name), "handed over to " + server);
      } else if (!peer.draining && rendezvous(c.name, server) > rendezvous(c.name, id_)) {
        remove(character_id(c.name), server + " owns it too, and the hash prefers it");
      }
    }
    peer.characters.push_back(std::move(c));
  }
}

bool NatsNode::picks_me(const std::string& name) const {
  if (draining_) return false;
  const std::uint64_t mine = rendezvous(name, id_);
  for (const auto& [id, peer] : peers_) {
    if (!peer.draining && rendezvous(name, id) > mine) return false;
  }
  return true;
}

void NatsNode::check_peers() {
  const Clock::time_point now = Clock::now();
  std::vector<std::pair<std::string, Peer>> dead;
  for (auto it = peers_.begin(); it != peers_.end();) {
    if (now - it->second.last_seen <= server_.config.nats_dead_after) {
      ++it;
      continue;
    }
    server_.log->warn("NATS: server {} is silent for {:.0f} ms: dead; its {} characters move",
                      escape_for_log(it->first),
                      std::chrono::duration<double, std::milli>(now - it->second.last_seen).count(),
                      it->second.characters.size());
    dead.emplace_back(it->first, std::move(it->second));
    it = peers_.erase(it);
  }
  if (draining_) return;
  auto adopt = [this](const std::string& from, const Peer& peer, const RemoteCharacter& c) {
    if (find(c.name) != nullptr || !picks_me(c.name)) return;
    for (const auto& [id, other] : peers_) {
      if (other.draining) continue;
      for (const RemoteCharacter& theirs : other.characters) {
        if (theirs.name == c.name) return;  // someone has it already
      }
    }
    std::vector<std::uint8_t> buffer(protocol::kWebSocketHeadroom + c.request.size());
    std::copy(c.request.begin(), c.request.end(), buffer.begin() + protocol::kWebSocketHeadroom);
    Result<const protocol::Envelope*> verified = protocol::verify_websocket_message(buffer);
    const protocol::Subscribe* request =
        verified ? (*verified)->message_as_Subscribe() : nullptr;
    std::optional<Refusal> refusal;
    if (request == nullptr) {
      refusal = Refusal{ErrorCode::MalformedMessage, "its request is not a valid Subscribe"};
    } else if (!valid_name(c.name) || !std::isfinite(c.time_s) || !std::isfinite(c.rate) ||
               std::fabs(c.rate) > 1000.0f) {
      refusal = Refusal{ErrorCode::BadRequest, "its state is out of range"};
    } else {
      refusal = create(c.name, *request, c.request, &c, peer.wall_clock_ns);
    }
    if (refusal) {
      server_.log->error("NATS: cannot take over character {} from {}: {}",
                         escape_for_log(c.name), escape_for_log(from),
                         escape_for_log(refusal->message));
      return;
    }
    const Character& mine = characters_.at(character_id(c.name));
    server_.log->info("NATS: took over character {} from {}", c.name, escape_for_log(from));
    server_.encode_subscribed(*server_.scheduler.table().find(mine.ref),
                              protocol::SubscribedReason::Reloaded, 0, c.name);
    publish_reply(mine.frames_subject);
  };
  for (const auto& [id, peer] : dead) {
    for (const RemoteCharacter& c : peer.characters) adopt(id, peer, c);
  }
  for (const auto& [id, peer] : peers_) {
    if (!peer.draining) continue;
    for (const RemoteCharacter& c : peer.characters) adopt(id, peer, c);
  }
}

void NatsNode::send_heartbeat() {
  const double hz = server_.config.tick_hz;
  const std::uint64_t tick = server_.next_tick;
  // Every state at the next tick's instant, told in wall-clock time.
  const std::int64_t wall_at_tick =
      realtime_ns() + std::chrono::duration_cast<std::chrono::nanoseconds>(
                          server_.tick_time(tick) - Clock::now())
                          .count();
  flatbuffers::FlatBufferBuilder& b = heartbeat_builder_;
  b.Clear();
  std::vector<flatbuffers::Offset<protocol::CharacterState>> states;
  for (const auto& [id, character] : characters_) {
    const Subscription* sub = server_.scheduler.table().find(character.ref);
    if (sub == nullptr) continue;
    states.push_back(protocol::CreateCharacterState(
        b, b.CreateString(character.name), b.CreateVector(character.request),
        sub->playback.time_at(tick, hz), float(sub->playback.rate()), sub->playback.paused(),
        sub->sequence));
  }
  const auto heartbeat = protocol::CreateHeartbeat(b, b.CreateString(id_), draining_,
                                                   wall_at_tick, b.CreateVector(states));
  protocol::finish_envelope(b, 0, heartbeat);
  const auto bytes = b.GetBufferSpan();
  const std::string subject = prefix_ + ".heartbeat";
  if (const natsStatus status = natsConnection_Publish(connection_, subject.c_str(),
                                                       bytes.data() + 4, int(bytes.size() - 4));
      status != NATS_OK) {
    server_.log->warn("NATS: heartbeat not published: {}", nats_error(status));
  }
}

void NatsNode::begin_drain() {
  if (draining_ || closed_) return;
  draining_ = true;
  drain_deadline_ = Clock::now() + server_.config.nats_drain_timeout;
  unsubscribe(create_);
  server_.log->info("NATS: draining: {} characters to hand over", characters_.size());
  send_heartbeat();
}

bool NatsNode::busy() const {
  if (closed_ || !draining_ || characters_.empty()) return false;
  if (Clock::now() >= drain_deadline_) return false;
  // With no other live server nobody will take them: no reason to wait.
  return std::any_of(peers_.begin(), peers_.end(),
                     [](const auto& entry) { return !entry.second.draining; });
}

void NatsNode::finish() {
  if (!characters_.empty()) {
    server_.log->warn("NATS: {} characters were not taken over before the drain ended",
                      characters_.size());
  }
  while (!characters_.empty()) remove(characters_.begin()->first, "the server stops");
  send_heartbeat();
  unsubscribe(clips_);
  unsubscribe(create_);
  unsubscribe(heartbeats_);
  natsConnection_FlushTimeout(connection_, 1000);
  natsConnection_Close(connection_);
  closed_ = true;
  server_.log->info("NATS: left the cluster; {} frames published ({} failed)", frames_published_,
                    publish_failures_);
}

void NatsNode::publish_frame(const Subscription& sub, std::uint64_t sequence,
                             const SharedFrame& frame) {
  const auto it = characters_.find(sub.id);
  if (it == characters_.end() || closed_) return;
  // The frame without its size prefix, this character's id and sequence written in: a copy into
  // grow-only scratch (cnats copies it again into its write buffer).
  const std::uint8_t* bytes = frame.bytes.data();
  frame_scratch_.assign(bytes + 4, bytes + frame.bytes.size());
  flatbuffers::WriteScalar(frame_scratch_.data() + frame.patch.subscription_id_offset - 4, sub.id);
  flatbuffers::WriteScalar(frame_scratch_.data() + frame.patch.sequence_offset - 4, sequence);
  const natsStatus status =
      natsConnection_Publish(connection_, it->second.frames_subject.c_str(), frame_scratch_.data(),
                             int(frame_scratch_.size()));
  if (status == NATS_OK) {
    ++frames_published_;
    server_.bytes_sent += frame_scratch_.size();
    ++server_.frames_sent;
  } else if (publish_failures_++ == 0) {
    server_.log->warn("NATS: frames not published ({}): counting, not repeating this",
                      nats_error(status));
  }
}

void NatsNode::publish_reply(const std::string& subject) {
  if (subject.empty()) return;  // a request that asks for no answer
  const auto bytes = server_.reply_builder.GetBufferSpan();
  if (const natsStatus status = natsConnection_Publish(connection_, subject.c_str(),
                                                       bytes.data() + 4, int(bytes.size() - 4));
      status != NATS_OK) {
    server_.log->warn("NATS: reply to {} not published: {}", escape_for_log(subject),
                      nats_error(status));
  }
}

void NatsNode::reply_error(const std::string& subject, ErrorCode code, const std::string& text,
                           std::uint32_t request_id) {
  server_.log->debug("NATS: {} error for request {}: {}", protocol::error_code_name(code),
                     request_id, escape_for_log(text));
  server_.count_error(code);
  flatbuffers::FlatBufferBuilder& b = server_.reply_builder;
  b.Clear();
  const auto error = protocol::CreateError(b, code, b.CreateString(text), 0, false);
  protocol::finish_envelope(b, request_id, error);
  publish_reply(subject);
}

NatsNode::Stats NatsNode::stats() const {
  return {characters_.size(), peers_.size(), frames_published_, publish_failures_, takeovers_};
}

}  // namespace inbetween::server
