#include "inbetween/client/client.h"

#include <algorithm>

namespace inbetween::client {

namespace {

using protocol::Message;
using Clock = std::chrono::steady_clock;

std::string str(const flatbuffers::String* s) { return s ? s->str() : std::string(); }

ServerError to_server_error(const protocol::Error& e) {
  return {e.code(), str(e.message()), e.subscription_id(), e.fatal()};
}

std::string describe(const ServerError& e) {
  return protocol::error_code_name(e.code) + ": " + e.message;
}

}  // namespace

namespace {

flatbuffers::Offset<protocol::CompositionLayer> layer_to_wire(flatbuffers::FlatBufferBuilder& b,
                                                               const CompositionLayer& layer) {
  flatbuffers::Offset<protocol::JointMask> mask;
  if (layer.mask_root) {
    mask = protocol::CreateJointMask(b, b.CreateString(*layer.mask_root));
  } else if (layer.mask_joints) {
    std::vector<flatbuffers::Offset<protocol::MaskJoint>> joints;
    for (const auto& [name, weight] : *layer.mask_joints) {
      joints.push_back(protocol::CreateMaskJoint(b, b.CreateString(name), weight));
    }
    mask = protocol::CreateJointMask(b, 0, b.CreateVector(joints));
  }
  flatbuffers::Offset<protocol::LayerFade> fade;
  if (layer.fade) {
    fade = protocol::CreateLayerFade(
        b, layer.fade->start_s, layer.fade->duration_s, layer.fade->from, layer.fade->to,
        layer.fade->smoothstep ? protocol::FadeCurve::Smoothstep : protocol::FadeCurve::Linear);
  }
  const auto clip = b.CreateString(layer.clip);
  protocol::CompositionLayerBuilder l(b);
  l.add_clip(clip);
  l.add_weight(layer.weight);
  l.add_mode(layer.additive ? protocol::BlendMode::Additive : protocol::BlendMode::Override);
  l.add_time_offset(layer.time_offset_s);
  l.add_rate(layer.rate);
  l.add_loop_mode(static_cast<protocol::LoopMode>(layer.loop));
  if (!mask.IsNull()) l.add_mask(mask);
  if (layer.reference_time_s) l.add_reference_time(*layer.reference_time_s);
  if (!fade.IsNull()) l.add_fade(fade);
  return l.Finish();
}

std::vector<CompositionLayer> layers_from_wire(
    const flatbuffers::Vector<flatbuffers::Offset<protocol::CompositionLayer>>* wire) {
  std::vector<CompositionLayer> layers;
  if (wire == nullptr) return layers;
  for (const protocol::CompositionLayer* w : *wire) {
    CompositionLayer layer;
    layer.clip = str(w->clip());
    layer.weight = w->weight();
    layer.additive = w->mode() == protocol::BlendMode::Additive;
    layer.time_offset_s = w->time_offset();
    layer.rate = w->rate();
    layer.loop = static_cast<LoopMode>(w->loop_mode());
    if (const protocol::JointMask* mask = w->mask()) {
      if (mask->root()) {
        layer.mask_root = mask->root()->str();
      } else if (mask->joints()) {
        layer.mask_joints.emplace();
        for (const protocol::MaskJoint* j : *mask->joints()) {
          layer.mask_joints->emplace_back(str(j->name()), j->weight());
        }
      }
    }
    if (w->reference_time()) layer.reference_time_s = *w->reference_time();
    if (const protocol::LayerFade* f = w->fade()) {
      layer.fade = LayerFade{f->start(), f->duration(), f->from_weight(), f->to_weight(),
                             f->curve() == protocol::FadeCurve::Smoothstep};
    }
    layers.push_back(std::move(layer));
  }
  return layers;
}

}  // namespace

CompositionChange CompositionChange::set_weight(std::uint32_t index, float weight) {
  CompositionChange c;
  c.kind = Kind::kSetWeight;
  c.layer_index = index;
  c.weight = weight;
  return c;
}

CompositionChange CompositionChange::add_layer(CompositionLayer layer) {
  CompositionChange c;
  c.kind = Kind::kAddLayer;
  c.layer = std::move(layer);
  return c;
}

CompositionChange CompositionChange::remove_layer(std::uint32_t index) {
  CompositionChange c;
  c.kind = Kind::kRemoveLayer;
  c.layer_index = index;
  return c;
}

CompositionChange CompositionChange::crossfade_to(CompositionLayer layer, double duration_s,
                                                  bool smoothstep, bool restart) {
  CompositionChange c;
  c.kind = Kind::kCrossfade;
  c.layer = std::move(layer);
  c.duration_s = duration_s;
  c.smoothstep = smoothstep;
  c.restart = restart;
  return c;
}

Result<std::shared_ptr<const SubscriptionInfo>> read_subscription(const protocol::Subscribed& s) {
  auto info = std::make_shared<SubscriptionInfo>();
  info->id = s.subscription_id();
  info->clip = str(s.clip());
  info->reloaded = s.reason() == protocol::SubscribedReason::Reloaded;
  info->duration_s = s.duration();
  info->start_time_s = s.start_time();
  info->loop = static_cast<LoopMode>(s.loop_mode());
  info->space = s.space() == protocol::Space::Model ? Space::kModel : Space::kLocal;
  std::vector<std::string> names;
  if (s.joint_names()) {
    for (const auto* name : *s.joint_names()) names.push_back(str(name));
  }
  std::vector<std::int32_t> parents;
  if (s.parents()) parents.assign(s.parents()->begin(), s.parents()->end());
  std::vector<Transform> rest;
  if (s.rest_pose()) {
    for (const protocol::Transform* t : *s.rest_pose()) rest.push_back(protocol::from_wire(*t));
  }
  Result<Skeleton> skeleton = Skeleton::make(std::move(names), std::move(parents), std::move(rest));
  if (!skeleton) {
    return make_error("subscription ", info->id, " to '", info->clip,
                      "' came with an invalid skeleton: ", skeleton.error().message);
  }
  info->skeleton = std::move(*skeleton);
  if (s.joints()) info->joints.assign(s.joints()->begin(), s.joints()->end());
  for (std::uint32_t j : info->joints) {
    if (j >= info->skeleton.joint_count()) {
      return make_error("subscription ", info->id, " streams joint ", j, " of a skeleton of ",
                        info->skeleton.joint_count());
    }
  }
  if (s.float_names()) {
    for (const auto* name : *s.float_names()) info->float_names.push_back(str(name));
  }
  info->send_hz = s.send_hz();
  info->rate = s.rate();
  info->paused = s.paused();
  info->tick = s.tick();
  if (s.encoding() == protocol::Encoding::Compact) {
    if (info->space != Space::kLocal) {
      return make_error("subscription ", info->id,
                        " is Compact in model space, which the "
                        "protocol does not define");
    }
    Result<protocol::CompactScheme> scheme =
        protocol::read_compact_scheme(s.compact(), info->joints.size());
    if (!scheme) return make_error("subscription ", info->id, ": ", scheme.error().message);
    info->encoding = Encoding::kCompact;
    info->compact = std::move(*scheme);
  } else if (s.encoding() != protocol::Encoding::Float32) {
    return make_error("subscription ", info->id, " uses encoding ", unsigned(s.encoding()),
                      ", which this client does not know");
  }
  if (s.composition()) info->composition = layers_from_wire(s.composition()->layers());
  if (s.root_motion_joint() >= 0) {
    if (std::size_t(s.root_motion_joint()) >= info->skeleton.joint_count()) {
      return make_error("subscription ", info->id, ": root motion joint ", s.root_motion_joint(),
                        " is not in its skeleton of ", info->skeleton.joint_count(), " joints");
    }
    info->root_motion_joint = s.root_motion_joint();
  }
  return std::shared_ptr<const SubscriptionInfo>(std::move(info));
}

Client::Client(MessageStream stream, ClientOptions options)
    : stream_(std::move(stream)), options_(std::move(options)) {}
Client::Client(Client&&) noexcept = default;
Client& Client::operator=(Client&&) noexcept = default;
Client::~Client() = default;

Result<Client> Client::connect(std::string_view host_port, const ClientOptions& options) {
  Result<HostPort> address = parse_host_port(host_port);
  if (!address) return address.error();
  return connect(*address, options);
}

Result<Client> Client::connect(const HostPort& address, const ClientOptions& options) {
  const Clock::time_point deadline = Clock::now() + options.connect_timeout;
  Result<MessageStream> stream =
      MessageStream::connect(address, options.connect_timeout, options.max_message_bytes);
  if (!stream) return stream.error();
  Client client(std::move(*stream), options);

  flatbuffers::FlatBufferBuilder b;
  const std::uint32_t rid = client.next_request_id();
  protocol::finish_envelope(b, rid,
                            protocol::CreateHello(b, options.protocol_major, options.protocol_minor,
                                                  b.CreateString(options.client_name)));
  const std::string& peer = client.stream_.peer();
  if (Status sent = client.stream_.send(b.GetBufferSpan(), options.connect_timeout); !sent) {
    return sent.error();
  }
  for (;;) {
    const auto left = std::chrono::duration_cast<Duration>(deadline - Clock::now());
    Result<std::optional<ReceivedMessage>> received =
        client.stream_.receive(std::max(left, Duration(0)));
    if (!received)
      return make_error("handshake with ", peer, " failed: ", received.error().message);
    if (!*received) {
      return make_error("handshake with ", peer, " failed: no Welcome within ",
                        options.connect_timeout.count(), " ms (is it an Inbetween server?)");
    }
    const protocol::Envelope& e = (*received)->envelope();
    if (e.message_type() == Message::Error) {
      client.last_server_error_ = to_server_error(*e.message_as_Error());
      client.close();
      if (client.last_server_error_->code == protocol::ErrorCode::VersionMismatch) {
        return make_error("the server at ", peer, " refused protocol version ",
                          options.protocol_major, ".", options.protocol_minor, ": ",
                          client.last_server_error_->message);
      }
      return make_error("the server at ", peer,
                        " refused the connection: ", describe(*client.last_server_error_));
    }
    if (e.message_type() != Message::Welcome) continue;  // nothing else is expected yet
    const protocol::Welcome& w = *e.message_as_Welcome();
    if (w.protocol_major() != options.protocol_major) {
      client.close();
      return make_error("the server at ", peer, " speaks protocol ", w.protocol_major(), ".",
                        w.protocol_minor(), ", this client ", options.protocol_major, ".",
                        options.protocol_minor);
    }
    client.server_ = {str(w.server_name()), str(w.server_version()),
                      w.protocol_major(),   w.protocol_minor(),
                      w.tick_hz(),          w.clock_ns(),
                      w.start_clock_ns(),   w.max_message_bytes(),
                      w.max_subscriptions()};
    return client;
  }
}

bool Client::is_open() const { return stream_.is_open(); }
void Client::close() { stream_.close(); }

std::shared_ptr<const SubscriptionInfo> Client::subscription(std::uint32_t id) const {
  auto it = subscriptions_.find(id);
  return it == subscriptions_.end() ? nullptr : it->second;
}

void Client::queue(Event event) {
  if (events_.size() >= options_.max_buffered_events) {
    // Keep notices; make room by discarding the oldest frame.
    auto oldest = std::find_if(events_.begin(), events_.end(),
                               [](const Event& e) { return e.kind == Event::Kind::kFrame; });
    if (oldest != events_.end()) {
      events_.erase(oldest);
      ++frames_discarded_;
    }
  }
  events_.push_back(std::move(event));
}

Status Client::on_unsolicited(const ReceivedMessage& message) {
  const protocol::Envelope& e = message.envelope();
  switch (e.message_type()) {
    case Message::PoseFrame: {
      const protocol::PoseFrame& f = *e.message_as_PoseFrame();
      auto decoder = decoders_.find(f.subscription_id());
      // Frames of a subscription this client ended are none of its business any more.
      if (decoder == decoders_.end()) return {};
      Event event;
      event.kind = Event::Kind::kFrame;
      if (Status s = decoder->second.decode(f, event.frame); !s) return s;
      if (decoder->second.subscription()->encoding == Encoding::kCompact &&
          options_.acknowledge_compact_frames) {
        if (Status s = acknowledge(f.subscription_id(), f.sequence()); !s) return s;
      }
      queue(std::move(event));
      return {};
    }
    case Message::Subscribed: {
      Result<std::shared_ptr<const SubscriptionInfo>> info =
          read_subscription(*e.message_as_Subscribed());
      if (!info) return info.error();
      add_subscription(*info);
      Event event;
      event.kind = Event::Kind::kResubscribed;
      event.subscription = *info;
      queue(std::move(event));
      return {};
    }
    case Message::Error: {
      Event event;
      event.error = to_server_error(*e.message_as_Error());
      event.kind = Event::Kind::kServerError;
      if (event.error.subscription_id != 0 &&
          subscriptions_.erase(event.error.subscription_id) > 0) {
        decoders_.erase(event.error.subscription_id);
        event.kind = Event::Kind::kSubscriptionEnded;
      }
      if (event.error.fatal) close();
      queue(std::move(event));
      return {};
    }
    default:
      // A message type a newer server added: ignore it, as the schema's evolution rules ask.
      return {};
  }
}

Result<ReceivedMessage> Client::request(flatbuffers::FlatBufferBuilder& builder, std::uint32_t rid,
                                        Message expected, const char* what) {
  last_server_error_.reset();
  if (Status sent = stream_.send(builder.GetBufferSpan(), options_.request_timeout); !sent) {
    return sent.error();
  }
  const Clock::time_point deadline = Clock::now() + options_.request_timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<Duration>(deadline - Clock::now());
    Result<std::optional<ReceivedMessage>> received = stream_.receive(std::max(left, Duration(0)));
    if (!received) return make_error(what, " failed: ", received.error().message);
    if (!*received) {
      return make_error(what, ": no answer from the server within ",
                        options_.request_timeout.count(), " ms");
    }
    const ReceivedMessage& message = **received;
    if (message.request_id() != rid) {
      if (Status status = on_unsolicited(message); !status) {
        close();
        return make_error(what, " failed: ", status.error().message);
      }
      if (!is_open()) {
        const ServerError& error = events_.back().error;
        return make_error(what, " failed: the server closed the connection: ", describe(error));
      }
      continue;
    }
    if (message.type() == Message::Error) {
      last_server_error_ = to_server_error(*message.envelope().message_as_Error());
      if (last_server_error_->fatal) close();
      return make_error("the server refused ", what, ": ", describe(*last_server_error_));
    }
    if (message.type() != expected) {
      return make_error(what, ": the server answered with ", protocol::message_name(message.type()),
                        " instead of ", protocol::message_name(expected));
    }
    return std::move(**received);
  }
}

Result<std::vector<ClipInfo>> Client::list_clips() {
  flatbuffers::FlatBufferBuilder b;
  const std::uint32_t rid = next_request_id();
  protocol::finish_envelope(b, rid, protocol::CreateListClips(b));
  Result<ReceivedMessage> reply = request(b, rid, Message::ClipList, "ListClips");
  if (!reply) return reply.error();
  std::vector<ClipInfo> clips;
  const protocol::ClipList& list = *reply->envelope().message_as_ClipList();
  if (list.clips()) {
    for (const protocol::ClipInfo* c : *list.clips()) {
      clips.push_back(
          {str(c->name()), c->duration(), c->joint_count(), c->start_time(), c->float_count()});
    }
  }
  return clips;
}

Result<std::shared_ptr<const SubscriptionInfo>> Client::subscribe(const SubscribeOptions& o) {
  flatbuffers::FlatBufferBuilder b;
  const std::uint32_t rid = next_request_id();
  const auto joints = o.joints.empty() ? 0 : b.CreateVectorOfStrings(o.joints);
  flatbuffers::Offset<protocol::Composition> composition;
  if (!o.composition.empty()) {
    std::vector<flatbuffers::Offset<protocol::CompositionLayer>> layers;
    for (const CompositionLayer& layer : o.composition) layers.push_back(layer_to_wire(b, layer));
    composition = protocol::CreateComposition(b, b.CreateVector(layers));
  }
  flatbuffers::Offset<protocol::RootMotionRequest> root_motion;
  if (o.root_motion) {
    root_motion = protocol::CreateRootMotionRequest(
        b, o.root_motion->empty() ? 0 : b.CreateString(*o.root_motion));
  }
  const auto subscribe = protocol::CreateSubscribe(
      b, o.composition.empty() ? b.CreateString(o.clip) : 0, o.rate, o.start_time_s, static_cast<protocol::LoopMode>(o.loop),
      o.space == Space::kModel ? protocol::Space::Model : protocol::Space::Local, joints, o.send_hz,
      o.paused,
      o.encoding == Encoding::kCompact ? protocol::Encoding::Compact : protocol::Encoding::Float32,
      composition, root_motion);
  protocol::finish_envelope(b, rid, subscribe);
  const std::string what = o.composition.empty()
                               ? "Subscribe to '" + o.clip + "'"
                               : "Subscribe to a composition of " +
                                     std::to_string(o.composition.size()) + " layers";
  Result<ReceivedMessage> reply = request(b, rid, Message::Subscribed, what.c_str());
  if (!reply) return reply.error();
  Result<std::shared_ptr<const SubscriptionInfo>> info =
      read_subscription(*reply->envelope().message_as_Subscribed());
  if (!info) return info.error();
  add_subscription(*info);
  return info;
}

void Client::add_subscription(std::shared_ptr<const SubscriptionInfo> info) {
  // A reload starts a new decoder: the new skeleton's frames never refer to the old ones.
  decoders_.insert_or_assign(info->id, FrameDecoder(info));
  subscriptions_[info->id] = std::move(info);
}

Status Client::acknowledge(std::uint32_t subscription_id, std::uint64_t sequence) {
  flatbuffers::FlatBufferBuilder b(64);
  protocol::finish_envelope(b, 0, protocol::CreateAck(b, subscription_id, sequence));
  return stream_.send(b.GetBufferSpan(), options_.request_timeout);
}

Result<PlaybackState> Client::change_playback(std::uint32_t id, const PlaybackChange& change) {
  flatbuffers::FlatBufferBuilder b;
  const std::uint32_t rid = next_request_id();
  auto optional = [](const auto& value) {
    using T = typename std::decay_t<decltype(value)>::value_type;
    return value ? flatbuffers::Optional<T>(*value)
                 : flatbuffers::Optional<T>(flatbuffers::nullopt);
  };
  protocol::finish_envelope(
      b, rid,
      protocol::CreateChangePlayback(b, id, optional(change.paused), optional(change.seek_time_s),
                                     optional(change.rate)));
  Result<ReceivedMessage> reply = request(b, rid, Message::PlaybackChanged, "ChangePlayback");
  if (!reply) return reply.error();
  const protocol::PlaybackChanged& p = *reply->envelope().message_as_PlaybackChanged();
  return PlaybackState{p.subscription_id(), p.tick(), p.time(), p.rate(), p.paused()};
}

Result<CompositionState> Client::change_composition(std::uint32_t id,
                                                    const CompositionChange& change) {
  flatbuffers::FlatBufferBuilder b;
  const std::uint32_t rid = next_request_id();
  using Kind = CompositionChange::Kind;
  flatbuffers::Offset<void> body;
  protocol::CompositionChange type = protocol::CompositionChange::NONE;
  switch (change.kind) {
    case Kind::kSetWeight:
      type = protocol::CompositionChange::SetLayerWeight;
      body = protocol::CreateSetLayerWeight(b, change.layer_index, change.weight).Union();
      break;
    case Kind::kAddLayer:
      type = protocol::CompositionChange::AddLayer;
      body = protocol::CreateAddLayer(b, layer_to_wire(b, change.layer)).Union();
      break;
    case Kind::kRemoveLayer:
      type = protocol::CompositionChange::RemoveLayer;
      body = protocol::CreateRemoveLayer(b, change.layer_index).Union();
      break;
    case Kind::kCrossfade:
      type = protocol::CompositionChange::CrossfadeTo;
      body = protocol::CreateCrossfadeTo(
                 b, layer_to_wire(b, change.layer), change.duration_s,
                 change.smoothstep ? protocol::FadeCurve::Smoothstep : protocol::FadeCurve::Linear,
                 change.restart)
                 .Union();
      break;
  }
  protocol::finish_envelope(b, rid, protocol::CreateChangeComposition(b, id, type, body));
  Result<ReceivedMessage> reply =
      request(b, rid, Message::CompositionChanged, "ChangeComposition");
  if (!reply) return reply.error();
  const protocol::CompositionChanged& c = *reply->envelope().message_as_CompositionChanged();
  return CompositionState{c.subscription_id(), c.tick(), c.time(), layers_from_wire(c.layers())};
}

Status Client::unsubscribe(std::uint32_t id) {
  flatbuffers::FlatBufferBuilder b;
  const std::uint32_t rid = next_request_id();
  protocol::finish_envelope(b, rid, protocol::CreateUnsubscribe(b, id));
  Result<ReceivedMessage> reply = request(b, rid, Message::Unsubscribed, "Unsubscribe");
  if (!reply) return reply.error();
  subscriptions_.erase(id);
  decoders_.erase(id);
  // Frames that arrived before the answer are dropped too: none is handed out after this call.
  std::erase_if(events_, [id](const Event& e) {
    return e.kind == Event::Kind::kFrame && e.frame.subscription->id == id;
  });
  return {};
}

Result<PingResult> Client::ping() {
  flatbuffers::FlatBufferBuilder b;
  const std::uint32_t rid = next_request_id();
  const auto sent_at = Clock::now();
  protocol::finish_envelope(
      b, rid,
      protocol::CreatePing(
          b, std::chrono::duration_cast<std::chrono::nanoseconds>(sent_at.time_since_epoch())
                 .count()));
  Result<ReceivedMessage> reply = request(b, rid, Message::Pong, "Ping");
  if (!reply) return reply.error();
  const protocol::Pong& pong = *reply->envelope().message_as_Pong();
  PingResult result;
  result.round_trip = Clock::now() - sent_at;
  result.server_clock_ns = pong.clock_ns();
  result.tick = pong.tick();
  if (const protocol::ServerStats* s = pong.stats()) {
    result.stats = ServerStats{s->uptime_s(),
                               s->ticks(),
                               s->ticks_skipped(),
                               s->tick_time_p50_us(),
                               s->tick_time_p99_us(),
                               s->tick_time_max_us(),
                               s->tick_lateness_p99_us(),
                               s->connections(),
                               s->subscriptions(),
                               s->frames_sent(),
                               s->frames_dropped(),
                               s->bytes_sent(),
                               s->bytes_per_second(),
                               s->window_s()};
  }
  return result;
}

Result<std::optional<Event>> Client::next_event(Duration timeout) {
  const Clock::time_point deadline = Clock::now() + timeout;
  while (events_.empty()) {
    const auto left = std::chrono::duration_cast<Duration>(deadline - Clock::now());
    Result<std::optional<ReceivedMessage>> received = stream_.receive(std::max(left, Duration(0)));
    if (!received) return received.error();
    if (!*received) return std::optional<Event>();
    // Replies to requests nobody waits for any more (a timed-out call) are dropped.
    if ((*received)->request_id() != 0 && (*received)->type() != Message::Error) continue;
    if (Status status = on_unsolicited(**received); !status) {
      close();
      return status.error();
    }
  }
  Event event = std::move(events_.front());
  events_.pop_front();
  return std::optional<Event>(std::move(event));
}

Result<Frame> Client::next_frame(Duration timeout) {
  const Clock::time_point deadline = Clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<Duration>(deadline - Clock::now());
    Result<std::optional<Event>> event = next_event(std::max(left, Duration(0)));
    if (!event) return event.error();
    if (!*event) return make_error("no frame within ", timeout.count(), " ms");
    switch ((*event)->kind) {
      case Event::Kind::kFrame:
        return std::move((*event)->frame);
      case Event::Kind::kResubscribed:
        continue;  // applied already; frames follow
      case Event::Kind::kSubscriptionEnded:
        return make_error("subscription ", (*event)->error.subscription_id,
                          " ended: ", describe((*event)->error));
      case Event::Kind::kServerError:
        return make_error(
            (*event)->error.fatal ? "the server closed the connection: " : "server error: ",
            describe((*event)->error));
    }
  }
}

}  // namespace inbetween::client
