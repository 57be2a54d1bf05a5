// The C++ client of the Inbetween pose server: connect with a timeout, handshake, list clips,
// subscribe, change playback, unsubscribe, ping, and receive frames together with the skeleton
// they belong to. Built on MessageStream; every call blocks with a deadline. Not thread-safe: one
// thread uses a client at a time.
//
// Replies and unsolicited messages share one stream: while a call waits for its reply, frames
// and notices that arrive first are queued (at most max_buffered_events; beyond that the oldest
// frames are discarded and counted) and handed out later by next_event() / next_frame().
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <glm/glm.hpp>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "inbetween/client/message_stream.h"
#include "inbetween/clip.h"
#include "inbetween/math.h"
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/result.h"
#include "inbetween/skeleton.h"

namespace inbetween::client {

struct ClientOptions {
  // Sent in Hello, for the server's log.
  std::string client_name = "inbetween-client";
  Duration connect_timeout{3000};  // TCP connect plus the Hello/Welcome handshake
  Duration request_timeout{5000};  // each request's wait for its reply
  // The largest message accepted from the server (size prefix excluded).
  std::uint32_t max_message_bytes = 64u << 20;
  std::size_t max_buffered_events = 4096;
  // Acknowledge every decoded Compact frame (an Ack message), so the server may send deltas
  // against it; false gets key frames only.
  bool acknowledge_compact_frames = true;
  // What Hello announces (tests set other values to exercise the version check).
  std::uint16_t protocol_major = protocol::kProtocolMajor;
  std::uint16_t protocol_minor = protocol::kProtocolMinor;
};

// From Welcome.
struct ServerInfo {
  std::string name;
  std::string version;
  std::uint16_t protocol_major = 0;
  std::uint16_t protocol_minor = 0;
  double tick_hz = 0.0;
  std::int64_t clock_ns = 0;        // the server's monotonic clock when it sent Welcome
  std::int64_t start_clock_ns = 0;  // the server's monotonic clock at tick 0
  std::uint32_t max_message_bytes = 0;
  std::uint32_t max_subscriptions = 0;
};

struct ClipInfo {
  std::string name;  // "DemoRig/walk"
  double duration_s = 0.0;
  std::uint32_t joint_count = 0;
  double start_time_s = 0.0;
  std::uint32_t float_count = 0;
};

enum class Space : std::uint8_t { kLocal, kModel };

// How frames carry their joints (protocol 1.3): float32 structs, or the Compact encoding
// (quantised, optionally deltas; Space::kLocal only). Either way a Frame holds float transforms.
enum class Encoding : std::uint8_t { kFloat32, kCompact };

// (1.4) A weight ramp on a composition's time line (protocol LayerFade).
struct LayerFade {
  double start_s = 0.0;
  double duration_s = 0.0;  // ≥ 0; 0 is a cut at start_s
  float from = 0.0f;        // in [0, 1]
  float to = 1.0f;          // in [0, 1]
  bool smoothstep = false;  // else linear
};

// (1.4) One layer of a composition (protocol CompositionLayer; schema/README.md, "Compositions").
struct CompositionLayer {
  std::string clip;  // a ClipList name; every layer's clip of the same file
  float weight = 1.0f;  // in [0, 1]
  bool additive = false;
  // The clip time at composition time t: time_offset_s + rate · t, mapped by loop.
  double time_offset_s = 0.0;
  float rate = 1.0f;
  LoopMode loop = LoopMode::kLoop;
  // At most one mask: a root joint and its descendants, or named joints with weights.
  std::optional<std::string> mask_root;
  std::optional<std::vector<std::pair<std::string, float>>> mask_joints;
  std::optional<double> reference_time_s;  // additive layers
  std::optional<LayerFade> fade;
};

struct SubscribeOptions {
  std::string clip;
  float rate = 1.0f;          // clip seconds per server second
  double start_time_s = 0.0;  // clip time at the first tick
  LoopMode loop = LoopMode::kLoop;
  Space space = Space::kLocal;
  std::vector<std::string> joints;  // empty: every joint, in skeleton order
  double send_hz = 0.0;             // 0: every tick
  bool paused = false;
  // Asked for; a server older than 1.3 ignores it and sends float32 (SubscriptionInfo::encoding
  // says what it chose).
  Encoding encoding = Encoding::kFloat32;
  // (1.4) Non-empty: subscribe to the blend of these layers (clip is then not sent); rate,
  // start_time_s and paused drive the composition's time line, which Frame::clip_time_s reports.
  std::vector<CompositionLayer> composition;
  // (1.5) Set: stream the motion root in place and its ground motion (Frame::root_motion); the
  // string names the root joint, empty for the one the server chooses (the highest translated).
  std::optional<std::string> root_motion;
};

// A subscription as the server described it in Subscribed. Immutable; a reload replaces it with
// a new one (frames point at the one they were sampled with).
struct SubscriptionInfo {
  std::uint32_t id = 0;
  std::string clip;
  bool reloaded = false;  // sent because the clip's file was reloaded
  double duration_s = 0.0;
  double start_time_s = 0.0;
  LoopMode loop = LoopMode::kLoop;
  Space space = Space::kLocal;
  // The full skeleton, validated: names, parents, rest pose.
  Skeleton skeleton;
  // The skeleton index of each joint a frame carries, in frame order.
  std::vector<std::uint32_t> joints;
  std::vector<std::string> float_names;
  double send_hz = 0.0;
  float rate = 1.0f;
  bool paused = false;
  std::uint64_t tick = 0;  // the first tick of this (re)subscription
  // What the frames use; compact is set for Encoding::kCompact (validated against joints).
  Encoding encoding = Encoding::kFloat32;
  std::optional<protocol::CompactScheme> compact;
  // (1.4) A composition subscription's layers as the server resolved them; empty for a clip.
  std::vector<CompositionLayer> composition;
  // (1.5) A root-motion subscription's motion root (skeleton index), else -1.
  std::int32_t root_motion_joint = -1;
};

// (1.5) A root-motion frame's ground motion (protocol RootMotion): since the previous frame, in
// the facing at it (what to apply to the character's capsule), and in all since the first frame.
struct RootMotionDelta {
  glm::vec3 translation{0.0f};  // y is 0
  float yaw_rad = 0.0f;
  double position_x = 0.0, position_z = 0.0, yaw_total_rad = 0.0;
};

// (1.5) An event the frame's interval crossed.
struct FrameEvent {
  std::string name;
  double time_s = 0.0;  // on its clip's time line
  std::uint16_t layer = 0;  // a composition's layer, else 0
};

struct Frame {
  std::shared_ptr<const SubscriptionInfo> subscription;
  std::uint64_t sequence = 0;
  std::uint64_t tick = 0;
  std::int64_t time_ns = 0;  // the server's monotonic clock at the tick's instant
  double clip_time_s = 0.0;  // on the clip's own time line
  // One per subscription->joints entry: local transforms (Space::kLocal) or model matrices
  // (Space::kModel); the other vector is empty.
  std::vector<Transform> local;
  std::vector<glm::mat4> model;
  std::vector<float> floats;
  // (1.5) Set for a root-motion subscription.
  std::optional<RootMotionDelta> root_motion;
  // (1.5) Crossed since the previous frame, in order.
  std::vector<FrameEvent> events;
};

// A subscription as a Subscribed message describes it, validated: the skeleton, the frame joints
// against it, and the Compact layout (which needs space Local) against the frame joints.
Result<std::shared_ptr<const SubscriptionInfo>> read_subscription(const protocol::Subscribed& s);

// Decodes the PoseFrames of one subscription into Frames, whatever their encoding, and keeps
// what Compact deltas refer to: the latest protocol::kCompactBaseWindow decoded frames. The
// Client owns one per subscription; usable on its own (a recording, a test). Not thread-safe.
class FrameDecoder {
 public:
  explicit FrameDecoder(std::shared_ptr<const SubscriptionInfo> subscription);

  // Fills frame (subscription, header fields, local or model, floats) from f. An error, frame
  // then unspecified, when f does not match the subscription: the wrong number of transforms,
  // a Compact stream that does not decode, or a delta whose base this decoder does not have.
  Status decode(const protocol::PoseFrame& f, Frame& frame);

  const std::shared_ptr<const SubscriptionInfo>& subscription() const { return subscription_; }

 private:
  Status decode_compact(const protocol::PoseFrame& f, Frame& frame);

  std::shared_ptr<const SubscriptionInfo> subscription_;
  protocol::CompactHistory history_;
};

struct PlaybackChange {
  std::optional<bool> paused;
  std::optional<double> seek_time_s;
  std::optional<float> rate;
};

// From PlaybackChanged: the playback from `tick` on.
struct PlaybackState {
  std::uint32_t subscription_id = 0;
  std::uint64_t tick = 0;
  double time_s = 0.0;  // before loop mapping
  float rate = 1.0f;
  bool paused = false;
};

// (1.4) One change to a composition subscription (ChangeComposition); build it with the
// functions below.
struct CompositionChange {
  enum class Kind { kSetWeight, kAddLayer, kRemoveLayer, kCrossfade };
  Kind kind = Kind::kSetWeight;
  std::uint32_t layer_index = 0;  // kSetWeight, kRemoveLayer: 0-based
  float weight = 1.0f;            // kSetWeight
  CompositionLayer layer;         // kAddLayer, kCrossfade
  double duration_s = 0.0;        // kCrossfade
  bool smoothstep = false;        // kCrossfade
  bool restart = false;           // kCrossfade: the clip starts at layer.time_offset_s

  static CompositionChange set_weight(std::uint32_t index, float weight);
  static CompositionChange add_layer(CompositionLayer layer);
  static CompositionChange remove_layer(std::uint32_t index);
  static CompositionChange crossfade_to(CompositionLayer layer, double duration_s,
                                        bool smoothstep = false, bool restart = false);
};

// (1.4) From CompositionChanged: the layers from `tick` on.
struct CompositionState {
  std::uint32_t subscription_id = 0;
  std::uint64_t tick = 0;
  double time_s = 0.0;  // the composition time at that tick
  std::vector<CompositionLayer> layers;
};

// From Pong.stats (protocol 1.1; absent from older servers).
struct ServerStats {
  double uptime_s = 0.0;
  std::uint64_t ticks = 0;
  std::uint64_t ticks_skipped = 0;
  double tick_time_p50_us = 0.0;
  double tick_time_p99_us = 0.0;
  double tick_time_max_us = 0.0;
  double tick_lateness_p99_us = 0.0;
  std::uint32_t connections = 0;
  std::uint32_t subscriptions = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t frames_dropped = 0;
  std::uint64_t bytes_sent = 0;
  double bytes_per_second = 0.0;
  double window_s = 0.0;
};

struct PingResult {
  std::chrono::nanoseconds round_trip{0};
  std::int64_t server_clock_ns = 0;
  std::uint64_t tick = 0;
  std::optional<ServerStats> stats;
};

// An Error message from the server.
struct ServerError {
  protocol::ErrorCode code = protocol::ErrorCode::Unspecified;
  std::string message;
  std::uint32_t subscription_id = 0;
  bool fatal = false;
};

// Something the server sent unasked.
struct Event {
  enum class Kind {
    kFrame,              // frame is set
    kResubscribed,       // subscription is the new version after a reload
    kSubscriptionEnded,  // error says why (for example ClipRemoved)
    kServerError,        // error is set; when fatal the connection is closed
  };
  Kind kind = Kind::kFrame;
  Frame frame;
  std::shared_ptr<const SubscriptionInfo> subscription;
  ServerError error;
};

class Client {
 public:
  // Connects, sends Hello and waits for Welcome, all within options.connect_timeout. A refused
  // version, a full server or a silent peer give an error saying so.
  static Result<Client> connect(const HostPort& address, const ClientOptions& options = {});
  static Result<Client> connect(std::string_view host_port, const ClientOptions& options = {});

  Client(Client&&) noexcept;
  Client& operator=(Client&&) noexcept;
  ~Client();

  const ServerInfo& server() const { return server_; }

  Result<std::vector<ClipInfo>> list_clips();
  Result<std::shared_ptr<const SubscriptionInfo>> subscribe(const SubscribeOptions& options);
  Result<PlaybackState> change_playback(std::uint32_t subscription_id,
                                        const PlaybackChange& change);
  // (1.4) The server applies the change from its next tick; the error names a refusal.
  Result<CompositionState> change_composition(std::uint32_t subscription_id,
                                              const CompositionChange& change);
  // After it returns, no frame of the subscription is handed out any more.
  Status unsubscribe(std::uint32_t subscription_id);
  Result<PingResult> ping();

  // The next unsolicited message, waiting at most timeout; std::nullopt on timeout. An error when
  // the connection is lost.
  Result<std::optional<Event>> next_event(Duration timeout);
  // The next frame of any subscription, applying reloads on the way. An error on timeout, on a
  // server error (fatal or not), when a subscription ends, or when the connection is lost.
  Result<Frame> next_frame(Duration timeout);

  // The current version of a subscription, or null.
  std::shared_ptr<const SubscriptionInfo> subscription(std::uint32_t id) const;
  // The Error the server answered the last failed request with, if that is why it failed.
  const std::optional<ServerError>& last_server_error() const { return last_server_error_; }
  // Frames discarded from the client's own queue because more than max_buffered_events piled up.
  std::uint64_t frames_discarded() const { return frames_discarded_; }

  bool is_open() const;
  void close();
  MessageStream& stream() { return stream_; }

 private:
  Client(MessageStream stream, ClientOptions options);
  // Sends a finished request and waits for the reply with its request id; an Error reply becomes
  // an error (recorded in last_server_error_), other messages on the way are queued.
  Result<ReceivedMessage> request(flatbuffers::FlatBufferBuilder& builder, std::uint32_t rid,
                                  protocol::Message expected, const char* what);
  std::uint32_t next_request_id() { return next_request_id_++; }
  // Turns an unsolicited message into an event (queued), or applies it.
  Status on_unsolicited(const ReceivedMessage& message);
  void queue(Event event);
  // Registers a (re)subscription and gives it a fresh FrameDecoder.
  void add_subscription(std::shared_ptr<const SubscriptionInfo> info);
  // Sends Ack for a decoded Compact frame (request id 0; the server does not answer).
  Status acknowledge(std::uint32_t subscription_id, std::uint64_t sequence);

  MessageStream stream_;
  ClientOptions options_;
  ServerInfo server_;
  std::uint32_t next_request_id_ = 1;
  std::map<std::uint32_t, std::shared_ptr<const SubscriptionInfo>> subscriptions_;
  // One per subscription, replaced with it at a reload: Compact frames' delta bases.
  std::map<std::uint32_t, FrameDecoder> decoders_;
  std::deque<Event> events_;
  std::optional<ServerError> last_server_error_;
  std::uint64_t frames_discarded_ = 0;
};

}  // namespace inbetween::client
