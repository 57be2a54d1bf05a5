// libFuzzer target: the server's request path up to dispatch, and the client's receive path.
// The input is a byte stream as a peer would send it: messages are cut from it the way
// Connection::read_loop reads them (size prefix checked against the server's default limit and
// the envelope minimum before the body is taken), each into a fresh buffer, verified with
// protocol::verify_envelope, checked with is_known_message, and then every field of the message
// is read, as the server's handlers (client-to-server messages) and the C++ client (the others)
// read them. After verification no read may leave the buffer: ASan checks that.
//
// Connection::handle itself needs a live Server::Impl and socket; the server's tests cover it.
// Compact frames (protocol 1.3) are decoded as the client decodes them: against the layout of the
// latest Subscribed in the same input, as key frames or as deltas against the frame decoded last.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "inbetween/protocol/compact_codec.h"
#include "inbetween/protocol/wire.h"

namespace {

using namespace inbetween::protocol;

// Connection::read_loop refuses bodies larger than ServerConfig::max_message_bytes (64 KiB by
// default) before reading them.
constexpr std::uint32_t kMaxBodyBytes = 64 * 1024;

// Everything read goes into this sum, so the compiler cannot drop the reads.
std::uint64_t g_sink = 0;

// The client's Compact state within one input (reset for each): the latest valid layout and the
// integers of the latest decoded frame (a possible delta base).
struct CompactState {
  std::optional<CompactScheme> scheme;
  std::vector<QuantizedJoint> last;
};
CompactState g_compact;

void read_compact(const PoseFrame& m) {
  if (m.compact() == nullptr || !g_compact.scheme) return;
  const CompactScheme& scheme = *g_compact.scheme;
  std::vector<QuantizedJoint> joints(scheme.joint_count());
  std::span<const QuantizedJoint> base;
  if (m.compact_base()) {
    if (g_compact.last.size() != joints.size()) return;  // the client has no base: an error
    base = g_compact.last;
  }
  const inbetween::Status s = decode_compact_joints(
      scheme, std::span<const std::uint8_t>(m.compact()->data(), m.compact()->size()), base,
      joints);
  if (!s) return;
  std::vector<inbetween::Transform> pose(joints.size());
  dequantize_pose(scheme, joints, pose);
  for (const inbetween::Transform& t : pose) g_sink += std::uint64_t(t.rotation.w * 1000.0f);
  g_compact.last = std::move(joints);
}

void touch(const flatbuffers::String* s) {
  if (s == nullptr) return;
  for (char c : s->string_view()) g_sink += std::uint8_t(c);
}

void touch(const flatbuffers::Vector<flatbuffers::Offset<flatbuffers::String>>* v) {
  if (v == nullptr) return;
  for (const flatbuffers::String* s : *v) touch(s);
}

template <class T>
void touch_structs(const flatbuffers::Vector<const T*>* v) {
  if (v == nullptr) return;
  for (const T* value : *v) {
    std::uint8_t bytes[sizeof(T)];
    std::memcpy(bytes, value, sizeof(T));
    for (std::uint8_t b : bytes) g_sink += b;
  }
}

template <class T>
void touch_scalars(const flatbuffers::Vector<T>* v) {
  if (v == nullptr) return;
  for (T value : *v) g_sink += static_cast<std::uint64_t>(value);
}

void touch_floats(const flatbuffers::Vector<float>* v) {
  if (v == nullptr) return;
  for (float value : *v) g_sink += value == value ? 1 : 2;
}

// A composition layer (1.4), every field, as the server's served_composition.cpp reads them.
void read_layer(const CompositionLayer* layer) {
  if (layer == nullptr) return;
  touch(layer->clip());
  g_sink += layer->weight() == layer->weight() && layer->rate() > 0 && layer->time_offset() > 0;
  g_sink += std::uint64_t(layer->mode()) + std::uint64_t(layer->loop_mode());
  if (layer->reference_time().has_value()) g_sink += *layer->reference_time() > 0;
  if (const JointMask* mask = layer->mask()) {
    touch(mask->root());
    if (mask->joints() != nullptr) {
      for (const MaskJoint* joint : *mask->joints()) {
        if (joint == nullptr) continue;
        touch(joint->name());
        g_sink += joint->weight() > 0;
      }
    }
  }
  if (const LayerFade* fade = layer->fade()) {
    g_sink += fade->start() > 0 && fade->duration() > 0 && fade->from_weight() < fade->to_weight();
    g_sink += std::uint64_t(fade->curve());
  }
}

void read_layers(const flatbuffers::Vector<flatbuffers::Offset<CompositionLayer>>* layers) {
  if (layers == nullptr) return;
  for (const CompositionLayer* layer : *layers) read_layer(layer);
}

void read_message(const Envelope& envelope) {
  g_sink += envelope.request_id();
  const Message type = envelope.message_type();
  g_sink += message_name(type).size();
  if (!is_known_message(type)) return;
  switch (type) {
    case Message::Hello: {
      const Hello& m = *envelope.message_as_Hello();
      g_sink += m.protocol_major() + m.protocol_minor();
      touch(m.client_name());
      break;
    }
    case Message::Welcome: {
      const Welcome& m = *envelope.message_as_Welcome();
      g_sink += m.protocol_major() + m.max_message_bytes() + std::uint64_t(m.clock_ns());
      touch(m.server_name());
      touch(m.server_version());
      break;
    }
    case Message::ListClips:
      g_sink += envelope.message_as_ListClips() != nullptr;
      break;
    case Message::ClipList: {
      const ClipList& m = *envelope.message_as_ClipList();
      if (m.clips() == nullptr) break;
      for (const ClipInfo* info : *m.clips()) {
        if (info == nullptr) continue;
        touch(info->name());
        g_sink += info->joint_count() + info->float_count();
      }
      break;
    }
    case Message::Subscribe: {
      const Subscribe& m = *envelope.message_as_Subscribe();
      touch(m.clip());
      touch(m.joints());
      g_sink += std::uint64_t(m.loop_mode()) + std::uint64_t(m.space()) + m.paused();
      g_sink += m.rate() == m.rate() && m.send_hz() == m.send_hz() && m.start_time() >= 0;
      if (const Composition* composition = m.composition()) read_layers(composition->layers());
      if (const RootMotionRequest* motion = m.root_motion()) touch(motion->joint());
      break;
    }
    case Message::ChangeComposition: {
      const ChangeComposition& m = *envelope.message_as_ChangeComposition();
      g_sink += m.subscription_id() + std::uint64_t(m.change_type());
      if (const SetLayerWeight* c = m.change_as_SetLayerWeight()) g_sink += c->layer() + (c->weight() > 0);
      if (const AddLayer* c = m.change_as_AddLayer()) read_layer(c->layer());
      if (const RemoveLayer* c = m.change_as_RemoveLayer()) g_sink += c->layer();
      if (const CrossfadeTo* c = m.change_as_CrossfadeTo()) {
        read_layer(c->layer());
        g_sink += (c->duration() > 0) + std::uint64_t(c->curve()) + c->restart();
      }
      break;
    }
    case Message::CompositionChanged: {
      const CompositionChanged& m = *envelope.message_as_CompositionChanged();
      g_sink += m.subscription_id() + m.tick() + (m.time() > 0);
      read_layers(m.layers());
      break;
    }
    case Message::Subscribed: {
      const Subscribed& m = *envelope.message_as_Subscribed();
      touch(m.clip());
      touch(m.joint_names());
      touch(m.float_names());
      touch_scalars(m.parents());
      touch_scalars(m.joints());
      touch_structs(m.rest_pose());
      g_sink += m.subscription_id() + m.tick() + std::uint64_t(m.root_motion_joint());
      if (const Composition* composition = m.composition()) read_layers(composition->layers());
      if (m.encoding() == Encoding::Compact) {
        auto scheme = read_compact_scheme(m.compact(), m.joints() ? m.joints()->size() : 0);
        g_compact.scheme.reset();
        g_compact.last.clear();
        if (scheme) g_compact.scheme = std::move(*scheme);
      }
      break;
    }
    case Message::ChangePlayback: {
      const ChangePlayback& m = *envelope.message_as_ChangePlayback();
      g_sink += m.subscription_id();
      if (m.paused().has_value()) g_sink += *m.paused();
      if (m.seek_time().has_value()) g_sink += *m.seek_time() > 0;
      if (m.rate().has_value()) g_sink += *m.rate() > 0;
      break;
    }
    case Message::PlaybackChanged: {
      const PlaybackChanged& m = *envelope.message_as_PlaybackChanged();
      g_sink += m.subscription_id() + m.tick() + m.paused();
      break;
    }
    case Message::Unsubscribe:
      g_sink += envelope.message_as_Unsubscribe()->subscription_id();
      break;
    case Message::Unsubscribed:
      g_sink += envelope.message_as_Unsubscribed()->subscription_id();
      break;
    case Message::Ping:
      g_sink += std::uint64_t(envelope.message_as_Ping()->client_time_ns());
      break;
    case Message::Pong: {
      const Pong& m = *envelope.message_as_Pong();
      g_sink += m.tick();
      if (const ServerStats* stats = m.stats()) g_sink += stats->ticks() + stats->connections();
      break;
    }
    case Message::PoseFrame: {
      const PoseFrame& m = *envelope.message_as_PoseFrame();
      g_sink += m.subscription_id() + m.sequence();
      touch_structs(m.local());
      touch_structs(m.model());
      touch_floats(m.floats());
      read_compact(m);
      if (const RootMotion* motion = m.root_motion()) {
        g_sink += motion->delta_yaw() > 0 && motion->position_x() > motion->delta_translation().x();
      }
      if (m.events()) {
        for (const FrameEvent* event : *m.events()) {
          touch(event->name());
          g_sink += event->layer() + (event->time() > 0);
        }
      }
      break;
    }
    case Message::Error: {
      const Error& m = *envelope.message_as_Error();
      g_sink += error_code_name(m.code()).size() + m.fatal();
      touch(m.message());
      break;
    }
    default:
      break;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  g_compact = {};
  std::span<const std::uint8_t> stream(data, size);
  while (stream.size() >= kSizePrefixBytes) {
    const std::uint32_t body = read_size_prefix(
        std::span<const std::uint8_t, kSizePrefixBytes>(stream.data(), kSizePrefixBytes));
    // The server closes the connection on these; so does this loop.
    if (body > kMaxBodyBytes || body < kMinMessageBytes) break;
    if (stream.size() - kSizePrefixBytes < body) break;
    // A fresh allocation, as the server's read buffer is: 8-byte aligned, exactly this message.
    const std::vector<std::uint8_t> message(stream.begin(),
                                            stream.begin() + kSizePrefixBytes + body);
    stream = stream.subspan(kSizePrefixBytes + body);
    inbetween::Result<const Envelope*> envelope = verify_envelope(message);
    if (!envelope) break;  // the server closes the connection here too
    read_message(**envelope);
  }
  return 0;
}
