// The WebSocket transport under the TCP transport's policies: a WebSocket client that never reads
// is bounded and dropped exactly as a TCP one is, a WebSocket counts against the connection
// limits, and shutdown reaches it as an Error and a Close 1001. (Framing conformance against an
// independent client is tests/websocket.)
#include <gtest/gtest.h>

#include <string>

#include "inbetween/websocket/frame.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

flatbuffers::FlatBufferBuilder subscribe_walk(std::uint32_t rid) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, rid, protocol::CreateSubscribe(b, b.CreateString("DemoRig/walk")));
  return b;
}

server::ServerConfig with_http(server::ServerConfig config = test_config()) {
  config.http = true;
  config.http_port = 0;
  return config;
}

// A raw socket that has completed the WebSocket handshake on the server's HTTP port.
class RawWebSocket {
 public:
  explicit RawWebSocket(std::uint16_t http_port, int receive_buffer_bytes = 0)
      : socket_(http_port, receive_buffer_bytes) {
    const std::string request =
        "GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
    socket_.send(std::span(reinterpret_cast<const std::uint8_t*>(request.data()), request.size()));
    while (head_.find("\r\n\r\n") == std::string::npos) {
      const std::vector<std::uint8_t> byte = socket_.receive_exactly(1, 3s);
      if (byte.empty()) break;
      head_ += char(byte[0]);
    }
  }
  bool upgraded() const { return head_.starts_with("HTTP/1.1 101 "); }

  // Sends a size-prefixed message as one masked binary frame, without its prefix.
  bool send(const flatbuffers::FlatBufferBuilder& builder) {
    const std::span<const std::uint8_t> body = builder.GetBufferSpan().subspan(4);
    const std::array<std::uint8_t, 4> mask{0x11, 0x22, 0x33, 0x44};
    return socket_.send(websocket::whole_frame(websocket::Opcode::kBinary, body, &mask));
  }

  // Reads frames until a Close: the binary messages before it, and its code (0: none came).
  struct Ending {
    std::vector<std::vector<std::uint8_t>> messages;
    unsigned close_code = 0;
  };
  Ending read_until_close() {
    websocket::ReaderLimits limits;
    limits.require_masked = false;
    limits.max_message_bytes = 1 << 20;
    websocket::FrameReader reader(limits);
    Ending ending;
    for (int reads = 0; reads < 1000; ++reads) {
      const std::vector<std::uint8_t> bytes = socket_.receive_exactly(1, 3s);
      if (bytes.empty()) return ending;
      websocket::Event event;
      reader.read(bytes, event);
      if (event.kind == websocket::Event::Kind::kMessage) {
        ending.messages.emplace_back(event.payload.begin(), event.payload.end());
      }
      if (event.kind == websocket::Event::Kind::kClose) {
        ending.close_code = unsigned(event.code);
        return ending;
      }
    }
    return ending;
  }

  RawSocket& raw() { return socket_; }

 private:
  RawSocket socket_;
  std::string head_;
};

protocol::ErrorCode error_code_of(const std::vector<std::uint8_t>& message) {
  std::vector<std::uint8_t> prefixed(4);
  flatbuffers::WriteScalar<flatbuffers::uoffset_t>(prefixed.data(),
                                                    flatbuffers::uoffset_t(message.size()));
  prefixed.insert(prefixed.end(), message.begin(), message.end());
  Result<const protocol::Envelope*> envelope = protocol::verify_envelope(prefixed);
  if (!envelope || (*envelope)->message_type() != protocol::Message::Error) {
    return protocol::ErrorCode::Unspecified;
  }
  return (*envelope)->message_as_Error()->code();
}

TEST(WebSocketTransport, ANeverReadingClientIsBoundedAndDroppedAsOnTcp) {
  server::ServerConfig config = with_http();
  config.idle_timeout = 1500ms;
  config.socket_send_buffer_bytes = 4096;
  TestServer server(server::ClipLibrary::demo(), config);
  ASSERT_NE(server.server().http_port(), 0);

  constexpr int kStuckSubscriptions = 8;
  RawWebSocket stuck(server.server().http_port(), 4096);
  ASSERT_TRUE(stuck.upgraded());
  ASSERT_TRUE(stuck.send(hello_message()));
  for (int i = 0; i < kStuckSubscriptions; ++i) ASSERT_TRUE(stuck.send(subscribe_walk(10 + i)));
  ASSERT_TRUE(server.wait_for([](const server::ServerSnapshot& s) {
    return s.subscriptions == kStuckSubscriptions && s.frames_dropped > 0;
  })) << "the stuck WebSocket never filled its socket";

  // A TCP client beside it streams on; the stuck one's backlog stays at about a frame per
  // subscription plus a write batch, as a TCP client's does.
  client::Client good = server.connect("good");
  client::SubscribeOptions options;
  options.clip = "DemoRig/wave";
  ASSERT_TRUE(good.subscribe(options).ok());
  std::size_t max_backlog = 0;
  for (int n = 0; n < 30; ++n) {
    ASSERT_TRUE(next_frame(good));
    max_backlog = std::max(max_backlog, server.server().snapshot().max_connection_backlog_bytes);
  }
  EXPECT_LT(max_backlog, 64u * 1024u);

  ASSERT_TRUE(
      server.wait_for([](const server::ServerSnapshot& s) { return s.disconnects_idle == 1; }, 5s));
  EXPECT_TRUE(server.log().contains("took no data for 1500 ms")) << server.log().all();
  EXPECT_TRUE(stuck.raw().closed_by_peer());
  EXPECT_TRUE(next_frame(good));
}

TEST(WebSocketTransport, AWebSocketCountsAgainstTheConnectionLimits) {
  server::ServerConfig config = with_http();
  config.max_connections_per_peer = 1;
  config.reserved_connections = 0;
  TestServer server(server::ClipLibrary::demo(), config);
  client::Client first = server.connect("first");
  RawWebSocket second(server.server().http_port());
  ASSERT_TRUE(second.upgraded());
  const RawWebSocket::Ending ending = second.read_until_close();
  ASSERT_EQ(ending.messages.size(), 1u);
  EXPECT_EQ(error_code_of(ending.messages[0]), protocol::ErrorCode::TooManyConnections);
  EXPECT_EQ(ending.close_code, unsigned(websocket::CloseCode::kPolicyViolation));
  EXPECT_TRUE(first.ping().ok());
}

TEST(WebSocketTransport, ShutdownSendsShuttingDownAndClose1001) {
  TestServer server(server::ClipLibrary::demo(), with_http());
  RawWebSocket socket(server.server().http_port());
  ASSERT_TRUE(socket.upgraded());
  ASSERT_TRUE(socket.send(hello_message()));
  ASSERT_TRUE(server.wait_for([](const server::ServerSnapshot& s) { return s.connections == 1; }));
  std::thread stopper([&] { server.stop(); });
  const RawWebSocket::Ending ending = socket.read_until_close();
  stopper.join();
  ASSERT_GE(ending.messages.size(), 2u);  // the Welcome, then the Error
  EXPECT_EQ(error_code_of(ending.messages.back()), protocol::ErrorCode::ShuttingDown);
  EXPECT_EQ(ending.close_code, unsigned(websocket::CloseCode::kGoingAway));
}

}  // namespace
}  // namespace inbetween::testing
