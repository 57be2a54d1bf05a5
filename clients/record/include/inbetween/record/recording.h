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
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/result.h"

namespace inbetween::record {

inline constexpr char kMagic[8] = {'I', 'N', 'B', 'T', 'R', 'E', 'C', '1'};
// A recorded message larger than this is refused as corrupt.
inline constexpr std::uint32_t kMaxRecordedMessageBytes = 64u << 20;

// Writes a recording to a temporary file beside path ("PATH.partial-PID") and renames it to
// path only when close() succeeds, so a recording that fails half-way (the server went away, the
// disk filled up, the clip does not exist) never leaves a file behind, nor replaces an older
// recording at path. Destroying a writer that was not closed removes the temporary file.
class RecordingWriter {
 public:
  // Creates the temporary file and writes the magic; path itself is not touched yet.
  [[nodiscard]] static Result<RecordingWriter> create(const std::filesystem::path& path);
  RecordingWriter(RecordingWriter&& other) noexcept;
  RecordingWriter& operator=(RecordingWriter&& other) noexcept;
  ~RecordingWriter();

  // message: a whole size-prefixed protocol message.
  [[nodiscard]] Status append(std::int64_t time_ns, std::span<const std::uint8_t> message);
  // Flushes, closes and renames the temporary file to path. After an error nothing is left.
  [[nodiscard]] Status close();
  // The temporary file being written (empty once closed).
  const std::filesystem::path& temporary_path() const { return temporary_; }

 private:
  RecordingWriter() = default;
  void discard();

  std::ofstream out_;
  std::filesystem::path path_;
  std::filesystem::path temporary_;  // empty when there is nothing to clean up
};

struct RecordedMessage {
  std::int64_t time_ns = 0;
  std::vector<std::uint8_t> bytes;               // the size-prefixed message, verified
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
  std::size_t skeleton_joint_count = 0;  // the whole skeleton's (a frame may carry fewer)
  std::vector<Transform> local;
  std::vector<std::string> float_names;  // one per floats entry (Subscribed.float_names)
  std::vector<float> floats;             // morph weights and float properties
};

// Reads a recording frame by frame (local space only, float32 or Compact frames), so a broken tail
// still yields every frame before it. An error when the file is broken, when a frame comes before
// any Subscribed, when a frame's joint or float count disagrees with it, and at the end of a
// recording that holds no message or no frame (the error names the file), so that replaying an
// empty capture is never mistaken for replaying a quiet one.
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
  std::size_t skeleton_joint_count_ = 0;
  std::vector<std::string> float_names_;
  // Set when the latest Subscribed is Compact (protocol 1.3): its layout and delta bases.
  std::optional<protocol::CompactScheme> compact_;
  protocol::CompactHistory history_;
  bool subscribed_ = false;
  std::uint64_t messages_ = 0;
  std::uint64_t frames_ = 0;
};

// Every frame of a recording (an error if any part of it is broken).
Result<std::vector<ReplayedFrame>> read_frames(const std::filesystem::path& path);

}  // namespace inbetween::record
