// The WebSocket side of a connection: after the HTTP upgrade (http_session.cpp) the reader takes
// RFC 6455 frames instead of size-prefixed messages; each binary message is one Envelope,
// verified (verify_websocket_message) and handled exactly as a TCP message. The writer's
// side is in Connection::begin_batch(), which frames what the outbox holds.
#include "inbetween/log_escape.h"
#include "inbetween/protocol/websocket_message.h"
#include "server_impl.h"

namespace inbetween::server {

void Connection::push_websocket_control(std::vector<std::uint8_t> frame) {
  if (closed_) return;
  websocket_control_.push_back(message_copy(frame));
  wake_writer();
}

void Connection::on_websocket_message(std::span<std::uint8_t> message) {
  ++messages_received_;
  last_request_ = Clock::now();
  // A plain FlatBuffer, or a size-prefixed one sent without its prefix: both verify, with the
  // one verifier TCP uses (websocket_message.h).
  Result<const protocol::Envelope*> envelope = protocol::verify_websocket_message(message);
  if (!envelope) {
    fail(protocol::ErrorCode::MalformedMessage, envelope.error().message, 0);
    return;
  }
  handle(**envelope);
}

asio::awaitable<void> Connection::read_websocket() {
  websocket::ReaderLimits limits;
  limits.max_message_bytes = host_.server_config().max_message_bytes;
  limits.headroom = protocol::kWebSocketHeadroom;
  websocket::FrameReader reader(limits);
  read_buffer_.resize(16 * 1024);
  std::span<const std::uint8_t> input = already_read_;
  std::error_code ec;
  while (active()) {
    if (input.empty()) {
      const std::size_t n = co_await socket_.async_read_some(
          asio::buffer(read_buffer_), asio::redirect_error(asio::use_awaitable, ec));
      if (ec) co_return on_read_error(ec);
      input = std::span<const std::uint8_t>(read_buffer_.data(), n);
    }
    websocket::Event event;
    input = input.subspan(reader.read(input, event));
    // A message begun and not finished within request_timeout is a trickle (check_timeouts).
    if (!reader.between_messages() && !reading_body_) body_started_ = Clock::now();
    reading_body_ = !reader.between_messages();
    using Kind = websocket::Event::Kind;
    switch (event.kind) {
      case Kind::kNone:
      case Kind::kPong:
        break;
      case Kind::kMessage:
        on_websocket_message(reader.message_with_headroom());
        // Back-pressure on requests, as on TCP: stop reading while replies pile up unread.
        while (active() && outbox_.control_count() >= host_.server_config().max_queued_replies) {
          reader_wake_.expires_at(Clock::time_point::max());
          co_await reader_wake_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
        }
        break;
      case Kind::kPing:
        // A client library's keep-alive: it counts as a request, as a protocol Ping does.
        last_request_ = Clock::now();
        push_websocket_control(websocket::control_frame(websocket::Opcode::kPong, event.payload));
        break;
      case Kind::kClose: {
        // The client closes: answer with its code, and end once the answer is out.
        const bool has_code = event.code != websocket::CloseCode::kNoStatus;
        close_code_ = has_code ? event.code : websocket::CloseCode::kNormal;
        close_code_set_ = true;
        host_.logger().debug("connection {} ({}): the client closed the WebSocket ({})", id_, peer_,
                             has_code ? std::to_string(unsigned(event.code)) : "no code");
        failing_ = true;
        linger_deadline_ = Clock::now() + host_.server_config().linger_timeout;
        clear_subscriptions();
        wake_writer();
        break;
      }
      case Kind::kText:  // not accepted (limits.accept_text is false): an error instead
      case Kind::kError:
        close_code_ = event.code;
        close_code_set_ = true;
        fail(event.code == websocket::CloseCode::kMessageTooBig
                 ? protocol::ErrorCode::MessageTooLarge
                 : protocol::ErrorCode::MalformedMessage,
             "WebSocket: " + event.reason, 0);
        break;
    }
  }
  if (failing_ && !closed_) co_await discard_until_closed();
}

}  // namespace inbetween::server
