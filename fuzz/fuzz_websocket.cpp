// libFuzzer target: what a peer of the viewer's port sends. The first byte picks the input's
// use; the rest is
// - (even) a byte stream after the WebSocket upgrade, read with the server's FrameReader (masked
//   frames required, 64 KiB messages, a 4-byte headroom, as Connection::read_websocket reads it)
//   in pieces whose sizes come from the first byte, so frame boundaries fall anywhere; each
//   message is verified as the server does (verify_websocket_message: plain, then prefixed);
// - (odd) a request head, parsed, checked as a WebSocket upgrade and its path decoded.
// The reader must never read or write out of bounds, never buffer more than its limit, and
// finish (take nothing more) once it reports an error or a close.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string_view>

#include "inbetween/protocol/websocket_message.h"
#include "inbetween/websocket/frame.h"
#include "inbetween/websocket/http.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace inbetween;
  if (size == 0) return 0;
  const std::uint8_t mode = data[0];
  std::span<const std::uint8_t> input(data + 1, size - 1);
  if (mode & 1) {
    const std::string_view head(reinterpret_cast<const char*>(input.data()), input.size());
    Result<websocket::HttpRequest> request = websocket::parse_request(head);
    if (request) {
      (void)websocket::check_websocket_request(*request);
      (void)request->path();
      (void)request->keep_alive();
      if (auto key = request->header("sec-websocket-key")) (void)websocket::accept_key(*key);
    }
    return 0;
  }
  websocket::ReaderLimits limits;
  limits.headroom = protocol::kWebSocketHeadroom;
  websocket::FrameReader reader(limits);
  const std::size_t piece = std::size_t(mode >> 1) + 1;
  while (!input.empty()) {
    std::span<const std::uint8_t> chunk = input.first(std::min(piece, input.size()));
    input = input.subspan(chunk.size());
    while (!chunk.empty()) {
      websocket::Event event;
      const std::size_t taken = reader.read(chunk, event);
      if (taken > chunk.size()) std::abort();
      chunk = chunk.subspan(taken);
      using Kind = websocket::Event::Kind;
      if (event.kind == Kind::kMessage) {
        std::span<std::uint8_t> message = reader.message_with_headroom();
        if (message.size() > limits.headroom + limits.max_message_bytes) std::abort();
        Result<const protocol::Envelope*> envelope = protocol::verify_websocket_message(message);
        if (envelope) (void)protocol::is_known_message((*envelope)->message_type());
      }
      if (event.kind == Kind::kPing || event.kind == Kind::kPong) {
        if (event.payload.size() > 125) std::abort();
        (void)websocket::control_frame(websocket::Opcode::kPong, event.payload);
      }
      if (event.kind == Kind::kError || event.kind == Kind::kClose) {
        websocket::Event after;
        if (!reader.finished() || reader.read(chunk, after) != 0) std::abort();
        return 0;
      }
      if (taken == 0) break;
    }
  }
  return 0;
}
