#include "inbetween/protocol/wire.h"

#include <cstring>
#include <string>

namespace inbetween::protocol {

std::uint32_t read_size_prefix(std::span<const std::uint8_t, kSizePrefixBytes> prefix) {
  return std::uint32_t(prefix[0]) | std::uint32_t(prefix[1]) << 8 | std::uint32_t(prefix[2]) << 16 |
         std::uint32_t(prefix[3]) << 24;
}

Result<const Envelope*> verify_envelope(std::span<const std::uint8_t> message,
                                        const VerifyLimits& limits) {
  if (message.size() < kSizePrefixBytes + kMinMessageBytes) {
    return make_error("message of ", message.size(), " bytes is shorter than the ",
                      kSizePrefixBytes + kMinMessageBytes,
                      " bytes of a size prefix and an envelope header");
  }
  if (message.size() >= FLATBUFFERS_MAX_BUFFER_SIZE) {
    return make_error("message of ", message.size(), " bytes exceeds the FlatBuffers limit");
  }
  const std::uint32_t announced = read_size_prefix(
      std::span<const std::uint8_t, kSizePrefixBytes>(message.data(), kSizePrefixBytes));
  if (announced != message.size() - kSizePrefixBytes) {
    return make_error("size prefix announces ", announced, " bytes but the body has ",
                      message.size() - kSizePrefixBytes);
  }
  if (!SizePrefixedEnvelopeBufferHasIdentifier(message.data())) {
    return make_error("message lacks the \"", EnvelopeIdentifier(), "\" file identifier");
  }
  flatbuffers::Verifier::Options options;
  options.max_depth = limits.max_depth;
  options.max_tables = limits.max_tables;
  options.check_alignment = true;
  flatbuffers::Verifier verifier(message.data(), message.size(), options);
  if (!VerifySizePrefixedEnvelopeBuffer(verifier)) {
    return make_error("message of ", message.size(),
                      " bytes failed FlatBuffers verification (an offset, vector or string is out "
                      "of bounds or misaligned)");
  }
  const Envelope* envelope = GetSizePrefixedEnvelope(message.data());
  // The verifier accepts a union whose table offset is absent (it verifies a null table as
  // fine), which would leave every message_as_X() null for a known tag.
  if (envelope->message_type() != Message::NONE && envelope->message() == nullptr) {
    return make_error("message of type ", message_name(envelope->message_type()), " has no table");
  }
  return envelope;
}

bool is_known_message(Message type) {
  return type != Message::NONE && std::uint8_t(type) <= std::uint8_t(Message::MAX);
}

std::string message_name(Message type) {
  if (type != Message::NONE && is_known_message(type)) return EnumNameMessage(type);
  return "unknown (" + std::to_string(unsigned(type)) + ")";
}

std::string error_code_name(ErrorCode code) {
  if (std::uint16_t(code) <= std::uint16_t(ErrorCode::MAX)) return EnumNameErrorCode(code);
  return "code " + std::to_string(unsigned(code));
}

const char* loop_mode_name(LoopMode mode) {
  switch (mode) {
    case LoopMode::Clamp:
      return "clamp";
    case LoopMode::Loop:
      return "loop";
    case LoopMode::PingPong:
      return "pingpong";
  }
  return "unknown";
}

const char* space_name(Space space) {
  switch (space) {
    case Space::Local:
      return "local";
    case Space::Model:
      return "model";
  }
  return "unknown";
}

bool looks_like_text(std::span<const std::uint8_t> first_bytes) {
  if (first_bytes.size() < kSizePrefixBytes) return false;
  for (const std::uint8_t c : first_bytes.first(kSizePrefixBytes)) {
    const bool printable = (c >= 0x20 && c < 0x7F) || c == '\t' || c == '\r' || c == '\n';
    if (!printable) return false;
  }
  return true;
}

bool looks_like_http(std::string_view text) {
  for (const std::string_view start :
       {"GET ", "HEAD ", "POST ", "PUT ", "DELETE ", "OPTIONS ", "PATCH ", "CONNECT ", "HTTP/"}) {
    if (text.substr(0, start.size()) == start) return true;
  }
  return false;
}

}  // namespace inbetween::protocol
