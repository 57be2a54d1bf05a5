// Recordings of a pose stream: `inbetween client record` captures the protocol messages of one
// subscription exactly as they arrived, and `inbetween client replay` plays them back, so a
// stream can be captured once and replayed and diffed later.
//
// File format (little-endian):
//   8 bytes  magic "INBTREC1"
//   then per message:
//     int64   receive time in nanoseconds since the recording started
//     uint32  size prefix of the message (as on the wire)
//     bytes   the message body (an Envelope with identifier "INBT", see schema/inbetween.fbs)
// The first message is the Subscribed answer (the skeleton), then the PoseFrames (and any
// reloads or errors) in arrival order. Each message is checked with the FlatBuffers Verifier when
// read back, like any message from a socket.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "inbetween/math.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/result.h"

namespace inbetween::record {

inline constexpr char kMagic[8] = {'I', 'N', 'B', 'T', 'R', 'E', 'C', '1'};
// A recorded message larger than this is refused as corrupt.
inline constexpr std::uint32_t kMaxRecordedMessageBytes = 64u << 20;

class RecordingWriter {
 public:
  // Creates (or truncates) path and writes the magic.
  static Result<RecordingWriter> create(const std::filesystem::path& path);
  // message: a whole size-prefixed protocol message.
  Status append(std::int64_t time_ns, std::span<const std::uint8_t> message);
  Status close();

 private:
  std::ofstream out_;
  std::filesystem::path path_;
};

struct RecordedMessage {
  std::int64_t time_ns = 0;
  std::vector<std::uint8_t> bytes;  // the size-prefixed message, verified
  const protocol::Envelope* envelope = nullptr;  // points into bytes
};

class RecordingReader {
 public:
  static Result<RecordingReader> open(const std::filesystem::path& path);
  // The next message, std::nullopt at the end of the file, or an error naming the byte offset of
  // a truncated or corrupt record.
  Result<std::optional<RecordedMessage>> next();

 private:
  std::ifstream in_;
  std::filesystem::path path_;
  std::uint64_t offset_ = 0;
};

// A recorded frame made readable with the skeleton of the Subscribed before it.
struct ReplayedFrame {
  std::string clip;
  std::uint64_t sequence = 0;
  std::uint64_t tick = 0;
  std::int64_t time_ns = 0;
  double clip_time_s = 0.0;
  std::vector<std::string> joint_names;  // in frame order
  std::vector<Transform> local;
};

// Reads a recording frame by frame (local space only), so a broken tail still yields every
// frame before it. An error when the file is broken, when a frame comes before any Subscribed,
// or when a frame's joint count disagrees with it.
class FrameReader {
 public:
  static Result<FrameReader> open(const std::filesystem::path& path);
  // The next frame, or std::nullopt at the end of the recording.
  Result<std::optional<ReplayedFrame>> next();

 private:
  explicit FrameReader(RecordingReader reader, std::filesystem::path path)
      : reader_(std::move(reader)), path_(std::move(path)) {}
  RecordingReader reader_;
  std::filesystem::path path_;
  std::string clip_;
  std::vector<std::string> joint_names_;  // in frame order
  bool subscribed_ = false;
};

// Every frame of a recording (an error if any part of it is broken).
Result<std::vector<ReplayedFrame>> read_frames(const std::filesystem::path& path);

}  // namespace inbetween::record
