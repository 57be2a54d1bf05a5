// RFC 6455 framing, with no I/O: an incremental reader that turns a byte stream from a peer into
// messages and control frames, checked against limits before anything is buffered, and the
// header of a frame to send. The server reads with it after its HTTP upgrade (http_session.cpp);
// a fuzzer feeds it arbitrary bytes (fuzz/fuzz_websocket.cpp).
//
// No extension is ever negotiated (the server offers none), so the reserved bits must be 0.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace inbetween::websocket {

enum class Opcode : std::uint8_t {
  kContinuation = 0x0,
  kText = 0x1,
  kBinary = 0x2,
  kClose = 0x8,
  kPing = 0x9,
  kPong = 0xA,
};

// The status codes of a Close frame this side sends or reads (RFC 6455 §7.4.1).
enum class CloseCode : std::uint16_t {
  kNormal = 1000,
  kGoingAway = 1001,
  kProtocolError = 1002,
  kUnsupportedData = 1003,
  kNoStatus = 1005,  // never sent: what a Close frame without a code reads as
  kInvalidPayload = 1007,
  kPolicyViolation = 1008,
  kMessageTooBig = 1009,
  kInternalError = 1011,
};

struct ReaderLimits {
  // The largest message (all its fragments together), in bytes.
  std::size_t max_message_bytes = 64 * 1024;
  // The most fragments one message may come in: a flood of empty fragments costs the reader work
  // for no data.
  std::size_t max_fragments = 1024;
  // A server requires masked frames (a client must mask), a client unmasked ones.
  bool require_masked = true;
  // Text messages are read (UTF-8 checked) when true; otherwise a text frame is an error
  // (kUnsupportedData) as soon as its header arrives.
  bool accept_text = false;
  // Bytes kept free in front of each message's payload, for the caller to fill in place (the
  // server writes the TCP protocol's size prefix there, so that one verifier serves both).
  std::size_t headroom = 0;
};

struct Event {
  enum class Kind {
    kNone,     // more bytes are needed
    kMessage,  // a complete binary message: payload (FrameReader::message_with_headroom())
    kText,     // a complete text message, UTF-8 checked (only with accept_text)
    kPing,     // payload: the ping's application data, to echo in a Pong
    kPong,
    kClose,    // the peer closes: code (kNoStatus when it sent none), payload: its reason
    kError,    // the stream is broken: close with code; reason says what was wrong
  };
  Kind kind = Kind::kNone;
  std::span<const std::uint8_t> payload;
  CloseCode code = CloseCode::kNormal;
  std::string reason;
};

class FrameReader {
 public:
  explicit FrameReader(ReaderLimits limits) : limits_(limits) {}

  // Consumes bytes of the stream up to the end of at most one event and returns how many it
  // took; event says which (kNone: all of input was taken and more is needed). The payload it
  // points to stays valid until the next call. After kClose or kError it takes nothing more.
  std::size_t read(std::span<const std::uint8_t> input, Event& event);

  // The last kMessage's bytes with limits.headroom free bytes in front, writable in place.
  std::span<std::uint8_t> message_with_headroom() { return message_; }

  bool finished() const { return finished_; }
  // No frame or fragmented message is partly read.
  bool between_messages() const { return header_size_ == 0 && !in_payload_ && !in_message_; }

 private:
  // Parses header_ once it holds a whole header; false (with event set) on a protocol error.
  bool begin_frame(Event& event);
  // The frame's payload is complete: finishes a control frame or the message.
  void end_frame(Event& event);
  void fail(Event& event, CloseCode code, std::string reason);

  ReaderLimits limits_;
  bool finished_ = false;
  // The frame being read.
  std::array<std::uint8_t, 14> header_{};
  std::size_t header_size_ = 0;
  bool in_payload_ = false;
  bool fin_ = false;
  Opcode opcode_ = Opcode::kContinuation;
  bool masked_ = false;
  std::array<std::uint8_t, 4> mask_{};
  std::uint64_t payload_size_ = 0;
  std::uint64_t payload_read_ = 0;
  // A control frame's payload (at most 125 bytes), and the message being assembled.
  std::array<std::uint8_t, 125> control_{};
  std::vector<std::uint8_t> message_;
  bool in_message_ = false;
  Opcode message_opcode_ = Opcode::kBinary;
  std::size_t fragments_ = 0;
};

// The header of one unfragmented frame (FIN set) of payload_size bytes, masked with mask when
// given (a client's frames), into out; returns its size (2 to 14 bytes). The length uses the
// fewest bytes, as RFC 6455 §5.2 requires.
std::size_t encode_header(Opcode opcode, std::uint64_t payload_size,
                          std::span<std::uint8_t, 14> out,
                          const std::array<std::uint8_t, 4>* mask = nullptr);

// A whole unfragmented frame carrying payload, masked with mask when given (a client's frames).
std::vector<std::uint8_t> whole_frame(Opcode opcode, std::span<const std::uint8_t> payload,
                                      const std::array<std::uint8_t, 4>* mask = nullptr);

// A whole unmasked Close frame: code, then reason (cut to fit the 125-byte control payload).
std::vector<std::uint8_t> close_frame(CloseCode code, std::string_view reason);
// A whole unmasked control frame (Pong, Ping) carrying payload (at most 125 bytes).
std::vector<std::uint8_t> control_frame(Opcode opcode, std::span<const std::uint8_t> payload);

// XORs bytes with the mask, the mask's byte (offset + i) % 4 on byte i.
void apply_mask(std::span<std::uint8_t> bytes, const std::array<std::uint8_t, 4>& mask,
                std::uint64_t offset = 0);

// Whether bytes are well-formed UTF-8 (no overlong forms, no surrogates, at most U+10FFFF).
bool is_valid_utf8(std::span<const std::uint8_t> bytes);

// A status code a peer may send in a Close frame (RFC 6455 §7.4).
bool is_valid_close_code(std::uint16_t code);

}  // namespace inbetween::websocket
