#include "inbetween/record/recording.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace inbetween::record {

namespace proto = inbetween::protocol;

Result<RecordingWriter> RecordingWriter::create(const std::filesystem::path& path) {
  RecordingWriter writer;
  writer.path_ = path;
  // Beside the target, so the final rename stays on one file system (and is atomic).
  std::filesystem::path temporary = path;
  temporary += ".partial-" + std::to_string(::getpid());
  writer.out_.open(temporary, std::ios::binary | std::ios::trunc);
  if (!writer.out_) {
    return make_error(path.string(), ": cannot create the recording (", std::strerror(errno), ")");
  }
  writer.temporary_ = std::move(temporary);
  writer.out_.write(kMagic, sizeof kMagic);
  if (!writer.out_) return make_error(path.string(), ": cannot write the recording");
  return writer;
}

RecordingWriter::RecordingWriter(RecordingWriter&& other) noexcept
    : out_(std::move(other.out_)),
      path_(std::move(other.path_)),
      temporary_(std::exchange(other.temporary_, {})) {}

RecordingWriter& RecordingWriter::operator=(RecordingWriter&& other) noexcept {
  if (this != &other) {
    discard();
    out_ = std::move(other.out_);
    path_ = std::move(other.path_);
    temporary_ = std::exchange(other.temporary_, {});
  }
  return *this;
}

RecordingWriter::~RecordingWriter() { discard(); }

void RecordingWriter::discard() {
  if (temporary_.empty()) return;
  out_.close();
  std::error_code ignored;
  std::filesystem::remove(temporary_, ignored);
  temporary_.clear();
}

Status RecordingWriter::append(std::int64_t time_ns, std::span<const std::uint8_t> message) {
  std::uint8_t time_bytes[8];
  for (int i = 0; i < 8; ++i) time_bytes[i] = std::uint8_t(std::uint64_t(time_ns) >> (8 * i));
  out_.write(reinterpret_cast<const char*>(time_bytes), sizeof time_bytes);
  out_.write(reinterpret_cast<const char*>(message.data()), std::streamsize(message.size()));
  if (!out_) return make_error(path_.string(), ": write failed (disk full?)");
  return {};
}

Status RecordingWriter::close() {
  if (temporary_.empty()) return make_error(path_.string(), ": the recording is closed already");
  out_.close();
  if (!out_) {
    discard();
    return make_error(path_.string(), ": closing the recording failed (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(temporary_, path_, ec);
  if (ec) {
    discard();
    return make_error(path_.string(),
                      ": cannot move the finished recording into place: ", ec.message());
  }
  temporary_.clear();
  return {};
}

Result<RecordingReader> RecordingReader::open(const std::filesystem::path& path) {
  RecordingReader reader;
  reader.path_ = path;
  reader.in_.open(path, std::ios::binary);
  if (!reader.in_) return make_error(path.string(), ": cannot open the recording");
  char magic[sizeof kMagic] = {};
  reader.in_.read(magic, sizeof magic);
  if (reader.in_.gcount() != std::streamsize(sizeof magic) ||
      std::memcmp(magic, kMagic, sizeof magic) != 0) {
    return make_error(path.string(), ": not an Inbetween recording (no INBTREC1 header)");
  }
  reader.offset_ = sizeof kMagic;
  return reader;
}

Result<std::optional<RecordedMessage>> RecordingReader::next() {
  std::uint8_t head[8 + proto::kSizePrefixBytes];
  in_.read(reinterpret_cast<char*>(head), sizeof head);
  const std::streamsize got = in_.gcount();
  if (got == 0) return std::optional<RecordedMessage>();
  auto where = [&] { return path_.string() + ": record at byte " + std::to_string(offset_); };
  if (got != std::streamsize(sizeof head)) {
    return make_error(where(), " is truncated (", got, " of ", sizeof head, " header bytes)");
  }
  RecordedMessage message;
  std::uint64_t t = 0;
  for (int i = 0; i < 8; ++i) t |= std::uint64_t(head[i]) << (8 * i);
  message.time_ns = std::int64_t(t);
  const std::uint32_t size = proto::read_size_prefix(
      std::span<const std::uint8_t, proto::kSizePrefixBytes>(head + 8, proto::kSizePrefixBytes));
  if (size > kMaxRecordedMessageBytes) {
    return make_error(where(), " announces a message of ", size, " bytes: the file is corrupt");
  }
  message.bytes.resize(proto::kSizePrefixBytes + size);
  std::memcpy(message.bytes.data(), head + 8, proto::kSizePrefixBytes);
  in_.read(reinterpret_cast<char*>(message.bytes.data() + proto::kSizePrefixBytes), size);
  if (in_.gcount() != std::streamsize(size)) {
    return make_error(where(), " is truncated (", in_.gcount(), " of ", size, " message bytes)");
  }
  Result<const proto::Envelope*> envelope = proto::verify_envelope(message.bytes);
  if (!envelope) return make_error(where(), ": ", envelope.error().message);
  message.envelope = *envelope;
  offset_ += sizeof head + size;
  return std::optional<RecordedMessage>(std::move(message));
}

Result<FrameReader> FrameReader::open(const std::filesystem::path& path) {
  Result<RecordingReader> reader = RecordingReader::open(path);
  if (!reader) return reader.error();
  return FrameReader(std::move(*reader), path);
}

Result<std::optional<ReplayedFrame>> FrameReader::next() {
  for (;;) {
    Result<std::optional<RecordedMessage>> next = reader_.next();
    if (!next) return next.error();
    if (!*next) {
      if (messages_ == 0) {
        return make_error(path_.string(),
                          ": the recording holds no messages (was `client record` interrupted?)");
      }
      if (frames_ == 0) return make_error(path_.string(), ": the recording holds no frames");
      return std::optional<ReplayedFrame>();
    }
    ++messages_;
    const proto::Envelope& envelope = *(*next)->envelope;
    if (envelope.message_type() == proto::Message::Subscribed) {
      const proto::Subscribed& s = *envelope.message_as_Subscribed();
      if (!s.joint_names() || !s.joints()) {
        return make_error(path_.string(), ": a Subscribed message has no skeleton");
      }
      clip_ = s.clip() ? s.clip()->str() : std::string();
      joint_names_.clear();
      for (const std::uint32_t j : *s.joints()) {
        if (j >= s.joint_names()->size()) {
          return make_error(path_.string(), ": Subscribed names joint ", j, " of ",
                            s.joint_names()->size());
        }
        joint_names_.push_back(s.joint_names()->Get(j)->str());
      }
      skeleton_joint_count_ = s.joint_names()->size();
      compact_.reset();
      history_.clear();
      if (s.encoding() == proto::Encoding::Compact) {
        Result<proto::CompactScheme> scheme =
            proto::read_compact_scheme(s.compact(), joint_names_.size());
        if (!scheme) return make_error(path_.string(), ": ", scheme.error().message);
        compact_ = std::move(*scheme);
      }
      float_names_.clear();
      if (s.float_names()) {
        for (const auto* name : *s.float_names()) float_names_.push_back(name->str());
      }
      subscribed_ = true;
      continue;
    }
    if (envelope.message_type() != proto::Message::PoseFrame) continue;  // errors, pongs
    const proto::PoseFrame& f = *envelope.message_as_PoseFrame();
    if (!subscribed_) return make_error(path_.string(), ": a frame before any Subscribed");
    const std::size_t count = compact_ ? joint_names_.size() : f.local() ? f.local()->size() : 0;
    if (count != joint_names_.size()) {
      return make_error(path_.string(), ": frame ", f.sequence(), " carries ", count,
                        " local transforms for ", joint_names_.size(), " joints");
    }
    const std::size_t float_count = f.floats() ? f.floats()->size() : 0;
    if (float_count != float_names_.size()) {
      return make_error(path_.string(), ": frame ", f.sequence(), " carries ", float_count,
                        " floats for ", float_names_.size(), " float names");
    }
    ReplayedFrame frame{clip_,        f.sequence(),          f.tick(), f.time_ns(),  f.clip_time(),
                        joint_names_, skeleton_joint_count_, {},       float_names_, {}};
    if (compact_) {
      frame.local.resize(count);
      if (Status decoded = history_.decode(*compact_, f, frame.local); !decoded) {
        return make_error(path_.string(), ": ", decoded.error().message);
      }
    } else {
      frame.local.reserve(count);
      for (const proto::Transform* t : *f.local()) frame.local.push_back(proto::from_wire(*t));
    }
    if (f.floats()) frame.floats.assign(f.floats()->begin(), f.floats()->end());
    ++frames_;
    return std::optional<ReplayedFrame>(std::move(frame));
  }
}

Result<std::vector<ReplayedFrame>> read_frames(const std::filesystem::path& path) {
  Result<FrameReader> reader = FrameReader::open(path);
  if (!reader) return reader.error();
  std::vector<ReplayedFrame> frames;
  for (;;) {
    Result<std::optional<ReplayedFrame>> frame = reader->next();
    if (!frame) return frame.error();
    if (!*frame) return frames;
    frames.push_back(std::move(**frame));
  }
}

}  // namespace inbetween::record
