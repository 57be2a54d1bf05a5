#include "inbetween/websocket/frame.h"

#include <algorithm>
#include <cstring>
#include <string_view>

namespace inbetween::websocket {

namespace {

constexpr std::uint8_t kFin = 0x80;
constexpr std::uint8_t kReservedBits = 0x70;
constexpr std::uint8_t kMaskBit = 0x80;
constexpr std::size_t kMaxControlPayload = 125;

bool is_control(Opcode opcode) { return (std::uint8_t(opcode) & 0x8) != 0; }

bool is_known(std::uint8_t opcode) {
  switch (Opcode(opcode)) {
    case Opcode::kContinuation:
    case Opcode::kText:
    case Opcode::kBinary:
    case Opcode::kClose:
    case Opcode::kPing:
    case Opcode::kPong:
      return true;
  }
  return false;
}

// The header's size once its first two bytes are known.
std::size_t header_size_of(std::uint8_t second_byte) {
  const std::uint8_t length7 = second_byte & 0x7F;
  const std::size_t extended = length7 == 126 ? 2 : length7 == 127 ? 8 : 0;
  return 2 + extended + ((second_byte & kMaskBit) ? 4 : 0);
}

}  // namespace

std::size_t FrameReader::read(std::span<const std::uint8_t> input, Event& event) {
  event = Event{};
  std::size_t taken = 0;
  while (!finished_ && taken < input.size()) {
    if (!in_payload_) {
      // Gather the header: two bytes say how long it is.
      const std::size_t wanted = header_size_ < 2 ? 2 : header_size_of(header_[1]);
      const std::size_t n = std::min(wanted - header_size_, input.size() - taken);
      std::memcpy(header_.data() + header_size_, input.data() + taken, n);
      header_size_ += n;
      taken += n;
      if (header_size_ < 2 || header_size_ < header_size_of(header_[1])) continue;
      if (!begin_frame(event)) return taken;
      if (payload_size_ > 0) continue;
    } else {
      const std::size_t n =
          std::size_t(std::min<std::uint64_t>(payload_size_ - payload_read_, input.size() - taken));
      std::uint8_t* out = is_control(opcode_) ? control_.data() + payload_read_
                                              : message_.data() + (message_.size() - (payload_size_ - payload_read_));
      std::memcpy(out, input.data() + taken, n);
      if (masked_) apply_mask(std::span(out, n), mask_, payload_read_);
      payload_read_ += n;
      taken += n;
      if (payload_read_ < payload_size_) continue;
    }
    end_frame(event);
    if (event.kind != Event::Kind::kNone) return taken;
  }
  return taken;
}

bool FrameReader::begin_frame(Event& event) {
  const std::uint8_t first = header_[0];
  const std::uint8_t second = header_[1];
  header_size_ = 0;
  if (first & kReservedBits) {
    fail(event, CloseCode::kProtocolError, "reserved bits set, but no extension was negotiated");
    return false;
  }
  if (!is_known(first & 0x0F)) {
    fail(event, CloseCode::kProtocolError,
         "unknown opcode 0x" + std::string(1, "0123456789abcdef"[first & 0x0F]));
    return false;
  }
  fin_ = (first & kFin) != 0;
  opcode_ = Opcode(first & 0x0F);
  masked_ = (second & kMaskBit) != 0;
  if (masked_ != limits_.require_masked) {
    fail(event, CloseCode::kProtocolError,
         masked_ ? "a server's frames must not be masked" : "a client's frames must be masked");
    return false;
  }
  std::size_t at = 2;
  const std::uint8_t length7 = second & 0x7F;
  if (length7 < 126) {
    payload_size_ = length7;
  } else {
    const std::size_t bytes = length7 == 126 ? 2 : 8;
    payload_size_ = 0;
    for (std::size_t i = 0; i < bytes; ++i) payload_size_ = (payload_size_ << 8) | header_[at + i];
    at += bytes;
    if (payload_size_ >> 63) {
      fail(event, CloseCode::kProtocolError, "frame length has its most significant bit set");
      return false;
    }
  }
  if (masked_) std::memcpy(mask_.data(), header_.data() + at, 4);
  payload_read_ = 0;

  if (is_control(opcode_)) {
    if (!fin_) {
      fail(event, CloseCode::kProtocolError, "a control frame must not be fragmented");
      return false;
    }
    if (payload_size_ > kMaxControlPayload) {
      fail(event, CloseCode::kProtocolError,
           "control frame of " + std::to_string(payload_size_) + " bytes (at most 125)");
      return false;
    }
  } else {
    if (opcode_ == Opcode::kContinuation && !in_message_) {
      fail(event, CloseCode::kProtocolError, "continuation frame without a message to continue");
      return false;
    }
    if (opcode_ != Opcode::kContinuation && in_message_) {
      fail(event, CloseCode::kProtocolError, "new message before the previous one's last fragment");
      return false;
    }
    if (opcode_ == Opcode::kText && !limits_.accept_text) {
      fail(event, CloseCode::kUnsupportedData,
           "text messages are not part of the protocol: send each Envelope as a binary message");
      return false;
    }
    if (!in_message_) {
      in_message_ = true;
      message_opcode_ = opcode_;
      fragments_ = 0;
      message_.assign(limits_.headroom, 0);
    }
    const std::size_t so_far = message_.size() - limits_.headroom;
    if (payload_size_ > limits_.max_message_bytes - so_far) {
      fail(event, CloseCode::kMessageTooBig,
           "message of at least " + std::to_string(so_far + payload_size_) +
               " bytes exceeds the limit of " + std::to_string(limits_.max_message_bytes) + " bytes");
      return false;
    }
    if (++fragments_ > limits_.max_fragments) {
      fail(event, CloseCode::kPolicyViolation,
           "message in more than " + std::to_string(limits_.max_fragments) + " fragments");
      return false;
    }
    message_.resize(message_.size() + std::size_t(payload_size_));
  }
  in_payload_ = payload_size_ > 0;
  return true;
}

void FrameReader::end_frame(Event& event) {
  in_payload_ = false;
  const std::span<const std::uint8_t> control(control_.data(), std::size_t(payload_size_));
  switch (opcode_) {
    case Opcode::kPing:
      event.kind = Event::Kind::kPing;
      event.payload = control;
      return;
    case Opcode::kPong:
      event.kind = Event::Kind::kPong;
      event.payload = control;
      return;
    case Opcode::kClose: {
      if (control.size() == 1) {
        return fail(event, CloseCode::kProtocolError, "close frame with a 1-byte payload");
      }
      CloseCode code = CloseCode::kNoStatus;
      if (control.size() >= 2) {
        const auto value = std::uint16_t((control[0] << 8) | control[1]);
        if (!is_valid_close_code(value)) {
          return fail(event, CloseCode::kProtocolError,
                      "close frame with the invalid status code " + std::to_string(value));
        }
        code = CloseCode(value);
      }
      const auto reason = control.size() >= 2 ? control.subspan(2) : control.subspan(0, 0);
      if (!is_valid_utf8(reason)) {
        return fail(event, CloseCode::kInvalidPayload, "close reason is not valid UTF-8");
      }
      finished_ = true;
      event.kind = Event::Kind::kClose;
      event.code = code;
      event.payload = reason;
      return;
    }
    default:
      break;
  }
  if (!fin_) return;  // more fragments to come
  in_message_ = false;
  const std::span<const std::uint8_t> payload =
      std::span<const std::uint8_t>(message_).subspan(limits_.headroom);
  if (message_opcode_ == Opcode::kText) {
    if (!is_valid_utf8(payload)) {
      return fail(event, CloseCode::kInvalidPayload, "text message is not valid UTF-8");
    }
    event.kind = Event::Kind::kText;
  } else {
    event.kind = Event::Kind::kMessage;
  }
  event.payload = payload;
}

void FrameReader::fail(Event& event, CloseCode code, std::string reason) {
  finished_ = true;
  event.kind = Event::Kind::kError;
  event.code = code;
  event.reason = std::move(reason);
  event.payload = {};
}

std::size_t encode_header(Opcode opcode, std::uint64_t payload_size,
                          std::span<std::uint8_t, 14> out, const std::array<std::uint8_t, 4>* mask) {
  out[0] = std::uint8_t(kFin | std::uint8_t(opcode));
  const std::uint8_t mask_bit = mask ? kMaskBit : 0;
  std::size_t at = 2;
  if (payload_size < 126) {
    out[1] = std::uint8_t(mask_bit | payload_size);
  } else if (payload_size <= 0xFFFF) {
    out[1] = std::uint8_t(mask_bit | 126);
    out[2] = std::uint8_t(payload_size >> 8);
    out[3] = std::uint8_t(payload_size);
    at = 4;
  } else {
    out[1] = std::uint8_t(mask_bit | 127);
    for (std::size_t i = 0; i < 8; ++i) out[2 + i] = std::uint8_t(payload_size >> (56 - 8 * i));
    at = 10;
  }
  if (mask) {
    std::memcpy(out.data() + at, mask->data(), 4);
    at += 4;
  }
  return at;
}

std::vector<std::uint8_t> whole_frame(Opcode opcode, std::span<const std::uint8_t> payload,
                                      const std::array<std::uint8_t, 4>* mask) {
  std::array<std::uint8_t, 14> header;
  const std::size_t header_size = encode_header(opcode, payload.size(), header, mask);
  std::vector<std::uint8_t> frame(header.begin(), header.begin() + std::ptrdiff_t(header_size));
  frame.insert(frame.end(), payload.begin(), payload.end());
  if (mask) apply_mask(std::span(frame).subspan(header_size), *mask);
  return frame;
}

std::vector<std::uint8_t> control_frame(Opcode opcode, std::span<const std::uint8_t> payload) {
  return whole_frame(opcode, payload.first(std::min(payload.size(), kMaxControlPayload)));
}

std::vector<std::uint8_t> close_frame(CloseCode code, std::string_view reason) {
  std::vector<std::uint8_t> payload{std::uint8_t(std::uint16_t(code) >> 8),
                                    std::uint8_t(std::uint16_t(code))};
  // Cut the reason to fit, but never inside a UTF-8 sequence.
  std::size_t length = std::min(reason.size(), kMaxControlPayload - 2);
  while (length > 0 && length < reason.size() && (std::uint8_t(reason[length]) & 0xC0) == 0x80) {
    --length;
  }
  payload.insert(payload.end(), reason.begin(), reason.begin() + std::ptrdiff_t(length));
  return control_frame(Opcode::kClose, payload);
}

void apply_mask(std::span<std::uint8_t> bytes, const std::array<std::uint8_t, 4>& mask,
                std::uint64_t offset) {
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] ^= mask[(offset + i) & 3];
}

bool is_valid_utf8(std::span<const std::uint8_t> bytes) {
  std::size_t i = 0;
  while (i < bytes.size()) {
    const std::uint8_t b = bytes[i];
    std::size_t extra = 0;
    std::uint32_t code = 0;
    if (b < 0x80) {
      ++i;
      continue;
    } else if ((b & 0xE0) == 0xC0) {
      extra = 1;
      code = b & 0x1F;
    } else if ((b & 0xF0) == 0xE0) {
      extra = 2;
      code = b & 0x0F;
    } else if ((b & 0xF8) == 0xF0) {
      extra = 3;
      code = b & 0x07;
    } else {
      return false;
    }
    if (i + extra >= bytes.size()) return false;  // truncated sequence
    for (std::size_t k = 1; k <= extra; ++k) {
      if ((bytes[i + k] & 0xC0) != 0x80) return false;
      code = (code << 6) | (bytes[i + k] & 0x3F);
    }
    static constexpr std::uint32_t kSmallest[] = {0, 0x80, 0x800, 0x10000};
    if (code < kSmallest[extra] || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) {
      return false;
    }
    i += extra + 1;
  }
  return true;
}

bool is_valid_close_code(std::uint16_t code) {
  if (code >= 3000 && code <= 4999) return true;  // registered, and private use
  switch (code) {
    case 1000: case 1001: case 1002: case 1003: case 1007: case 1008: case 1009: case 1010:
    case 1011: case 1012: case 1013: case 1014:
      return true;
    default:
      return false;
  }
}

}  // namespace inbetween::websocket
