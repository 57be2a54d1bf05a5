// The framing layer of the C++ client: a TCP connection that sends and receives whole protocol
// messages (size-prefixed FlatBuffers), blocking with a deadline on every call. Received bytes are
// buffered, so a receive that times out loses nothing: the next call picks up where it stopped.
// Every received message is checked with protocol::verify_envelope before it is handed out.
//
// It is the base of Client, and of tools that want the raw messages (load generators, recorders).
// Not thread-safe: one thread uses a stream at a time.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "inbetween/protocol/host_port.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/result.h"

namespace inbetween::client {

using Duration = std::chrono::milliseconds;

// "HOST:PORT" with a numeric IPv4 address, a host name, or a bracketed IPv6 address ("[::1]:7450"):
// the protocol module's one parser, which `serve --listen` uses too.
using protocol::HostPort;
using protocol::parse_host_port;

// One received message. Owns its bytes (the whole size-prefixed buffer, aligned), so the
// envelope stays valid as long as this object lives.
class ReceivedMessage {
 public:
  const protocol::Envelope& envelope() const { return *envelope_; }
  protocol::Message type() const { return envelope_->message_type(); }
  std::uint32_t request_id() const { return envelope_->request_id(); }
  std::span<const std::uint8_t> bytes() const { return bytes_; }

 private:
  friend class MessageStream;
  std::vector<std::uint8_t> bytes_;
  const protocol::Envelope* envelope_ = nullptr;
};

class MessageStream {
 public:
  // Resolves host, connects within timeout and sets TCP_NODELAY. Messages larger than
  // max_message_bytes (size prefix excluded) are refused on receive.
  static Result<MessageStream> connect(const HostPort& address, Duration timeout,
                                       std::uint32_t max_message_bytes = 64u << 20);
  MessageStream(MessageStream&&) noexcept;
  MessageStream& operator=(MessageStream&&) noexcept;
  ~MessageStream();

  // Writes one whole message (a finished size-prefixed buffer) within timeout. A failed or timed
  // out send leaves the stream closed (part of the message may be out).
  Status send(std::span<const std::uint8_t> message, Duration timeout);

  // The next message, waiting at most timeout; std::nullopt when none arrived in time (the stream
  // stays usable). An error when the server closed the connection, the stream broke, or the
  // message was too large or failed verification (the stream is then closed).
  Result<std::optional<ReceivedMessage>> receive(Duration timeout);

  bool is_open() const;
  void close();
  // "127.0.0.1:7450", as connected.
  const std::string& peer() const;
  // Bytes received so far, size prefixes included.
  std::uint64_t bytes_received() const;

  struct Impl;

 private:
  explicit MessageStream(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace inbetween::client
