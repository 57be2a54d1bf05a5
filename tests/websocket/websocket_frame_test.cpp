// The frame reader and writer against RFC 6455's own examples (§5.7) and its rules, fed whole
// and byte by byte; the handshake's accept key against the RFC's example (§1.3).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "inbetween/websocket/frame.h"
#include "inbetween/websocket/http.h"

namespace inbetween::websocket {
namespace {

using Bytes = std::vector<std::uint8_t>;
using Kind = Event::Kind;

struct Read {
  Kind kind;
  Bytes payload;
  CloseCode code;
};

ReaderLimits limits(bool masked, bool text = false) {
  ReaderLimits l;
  l.require_masked = masked;
  l.accept_text = text;
  return l;
}

// Every event the stream gives, feeding it `step` bytes at a time.
std::vector<Read> read_all(FrameReader& reader, const Bytes& stream, std::size_t step) {
  std::vector<Read> events;
  for (std::size_t at = 0; at < stream.size();) {
    const std::size_t n = std::min(step, stream.size() - at);
    std::span<const std::uint8_t> input(stream.data() + at, n);
    while (!input.empty()) {
      Event event;
      const std::size_t taken = reader.read(input, event);
      input = input.subspan(taken);
      at += taken;
      if (event.kind != Kind::kNone) {
        events.push_back({event.kind, Bytes(event.payload.begin(), event.payload.end()), event.code});
      }
      if (reader.finished()) return events;
      if (taken == 0) break;
    }
  }
  return events;
}

Bytes text(std::string_view s) { return Bytes(s.begin(), s.end()); }

TEST(WebSocketFrame, TheRfcExamplesReadWholeAndByteByByte) {
  // §5.7: a masked "Hello", "Hello" in two unmasked fragments, and an unmasked Ping "Hello".
  const Bytes masked_hello{0x81, 0x85, 0x37, 0xfa, 0x21, 0x3d, 0x7f, 0x9f, 0x4d, 0x51, 0x58};
  const Bytes fragmented{0x01, 0x03, 0x48, 0x65, 0x6c, 0x80, 0x02, 0x6c, 0x6f};
  const Bytes ping{0x89, 0x05, 0x48, 0x65, 0x6c, 0x6c, 0x6f};
  for (std::size_t step : {std::size_t(1), std::size_t(3), std::size_t(64)}) {
    FrameReader server(limits(true, true));
    auto events = read_all(server, masked_hello, step);
    ASSERT_EQ(events.size(), 1u);
    EXPECT_EQ(events[0].kind, Kind::kText);
    EXPECT_EQ(events[0].payload, text("Hello"));

    Bytes stream = fragmented;
    stream.insert(stream.end(), ping.begin(), ping.end());
    FrameReader client(limits(false, true));
    events = read_all(client, stream, step);
    ASSERT_EQ(events.size(), 2u) << "step " << step;
    EXPECT_EQ(events[0].kind, Kind::kText);
    EXPECT_EQ(events[0].payload, text("Hello"));
    EXPECT_EQ(events[1].kind, Kind::kPing);
    EXPECT_EQ(events[1].payload, text("Hello"));
  }
}

TEST(WebSocketFrame, LengthsUseTheFewestBytesAndReadBack) {
  // §5.7: 256 bytes take the 16-bit length (7E 0100), 65536 the 64-bit one.
  std::array<std::uint8_t, 14> header{};
  EXPECT_EQ(encode_header(Opcode::kBinary, 125, header), 2u);
  EXPECT_EQ(encode_header(Opcode::kBinary, 126, header), 4u);
  EXPECT_EQ(encode_header(Opcode::kBinary, 256, header), 4u);
  EXPECT_EQ(Bytes(header.begin(), header.begin() + 4), (Bytes{0x82, 0x7E, 0x01, 0x00}));
  EXPECT_EQ(encode_header(Opcode::kBinary, 65535, header), 4u);
  EXPECT_EQ(encode_header(Opcode::kBinary, 65536, header), 10u);
  EXPECT_EQ(Bytes(header.begin(), header.begin() + 10),
            (Bytes{0x82, 0x7F, 0, 0, 0, 0, 0, 0x01, 0x00, 0x00}));
  for (std::size_t size : {0u, 1u, 125u, 126u, 65535u, 65536u, 70000u}) {
    Bytes payload(size);
    for (std::size_t i = 0; i < size; ++i) payload[i] = std::uint8_t(i * 31 + 7);
    const std::array<std::uint8_t, 4> mask{0x12, 0x34, 0x56, 0x78};
    const std::size_t n = encode_header(Opcode::kBinary, size, header, &mask);
    Bytes frame(header.begin(), header.begin() + std::ptrdiff_t(n));
    Bytes masked = payload;
    apply_mask(masked, mask);
    frame.insert(frame.end(), masked.begin(), masked.end());
    ReaderLimits l = limits(true);
    l.max_message_bytes = 1 << 20;
    FrameReader reader(l);
    const auto events = read_all(reader, frame, 1000);
    ASSERT_EQ(events.size(), 1u) << size;
    EXPECT_EQ(events[0].kind, Kind::kMessage);
    EXPECT_EQ(events[0].payload, payload) << size;
  }
}

TEST(WebSocketFrame, AControlFrameMayComeBetweenFragments) {
  const Bytes stream{0x02, 0x02, 'a', 'b', 0x89, 0x00, 0x80, 0x01, 'c'};
  FrameReader reader(limits(false));
  const auto events = read_all(reader, stream, 2);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].kind, Kind::kPing);
  EXPECT_EQ(events[1].kind, Kind::kMessage);
  EXPECT_EQ(events[1].payload, text("abc"));
}

TEST(WebSocketFrame, HeadroomIsKeptInFrontOfTheMessage) {
  ReaderLimits l = limits(false);
  l.headroom = 4;
  FrameReader reader(l);
  const Bytes stream{0x82, 0x03, 'x', 'y', 'z'};
  Event event;
  EXPECT_EQ(reader.read(stream, event), stream.size());
  ASSERT_EQ(event.kind, Kind::kMessage);
  const auto whole = reader.message_with_headroom();
  ASSERT_EQ(whole.size(), 7u);
  EXPECT_EQ(Bytes(whole.begin() + 4, whole.end()), text("xyz"));
  EXPECT_EQ(event.payload.data(), whole.data() + 4);
}

Read first_error(const Bytes& stream, ReaderLimits l) {
  FrameReader reader(l);
  const auto events = read_all(reader, stream, stream.size());
  for (const Read& r : events) {
    if (r.kind == Kind::kError || r.kind == Kind::kClose) return r;
  }
  return {Kind::kNone, {}, CloseCode::kNormal};
}

TEST(WebSocketFrame, ProtocolViolationsCloseWithTheRightCode) {
  const ReaderLimits server = limits(true);
  const Bytes mask{1, 2, 3, 4};
  auto masked = [&](Bytes header, Bytes payload = {}) {
    header[1] |= 0x80;
    header.insert(header.end(), mask.begin(), mask.end());
    for (std::size_t i = 0; i < payload.size(); ++i) payload[i] ^= mask[i % 4];
    header.insert(header.end(), payload.begin(), payload.end());
    return header;
  };
  EXPECT_EQ(first_error({0x82, 0x00}, server).code, CloseCode::kProtocolError);  // unmasked
  EXPECT_EQ(first_error(masked({0xC2, 0x00}), server).code, CloseCode::kProtocolError);  // RSV1
  EXPECT_EQ(first_error(masked({0x83, 0x00}), server).code, CloseCode::kProtocolError);  // opcode 3
  EXPECT_EQ(first_error(masked({0x80, 0x00}), server).code, CloseCode::kProtocolError);  // lone continuation
  EXPECT_EQ(first_error(masked({0x09, 0x00}), server).code, CloseCode::kProtocolError);  // fragmented ping
  EXPECT_EQ(first_error(masked({0x89, 0x7E, 0x00, 0x7E}), server).code,
            CloseCode::kProtocolError);  // 126-byte ping
  Bytes two_starts = masked({0x02, 0x00});
  const Bytes second = masked({0x82, 0x00});
  two_starts.insert(two_starts.end(), second.begin(), second.end());
  EXPECT_EQ(first_error(two_starts, server).code, CloseCode::kProtocolError);
  EXPECT_EQ(first_error(masked({0x81, 0x00}), server).code, CloseCode::kUnsupportedData);  // text
  // A 64-bit length with its top bit set.
  EXPECT_EQ(first_error(masked({0x82, 0x7F, 0x80, 0, 0, 0, 0, 0, 0, 0}), server).code,
            CloseCode::kProtocolError);
  // Close frames: 1 byte, a reserved code, a reason that is not UTF-8; and a good one.
  EXPECT_EQ(first_error(masked({0x88, 0x01}, {0x03}), server).code, CloseCode::kProtocolError);
  EXPECT_EQ(first_error(masked({0x88, 0x02}, {0x03, 0xED}), server).code,
            CloseCode::kProtocolError);  // 1005
  EXPECT_EQ(first_error(masked({0x88, 0x03}, {0x03, 0xE8, 0xFF}), server).code,
            CloseCode::kInvalidPayload);
  const Read closed = first_error(masked({0x88, 0x04}, {0x0F, 0xA0, 'o', 'k'}), server);
  EXPECT_EQ(closed.kind, Kind::kClose);
  EXPECT_EQ(unsigned(closed.code), 4000u);
  EXPECT_EQ(closed.payload, text("ok"));
  EXPECT_EQ(first_error(masked({0x88, 0x00}), server).code, CloseCode::kNoStatus);
}

TEST(WebSocketFrame, LimitsAreCheckedBeforeThePayloadIsRead) {
  ReaderLimits l = limits(false);
  l.max_message_bytes = 10;
  l.max_fragments = 3;
  {
    FrameReader reader(l);
    // Announces 2^40 bytes: refused on the header, nothing allocated for it.
    const Bytes header{0x82, 0x7F, 0, 0, 0x01, 0, 0, 0, 0, 0};
    Event event;
    EXPECT_EQ(reader.read(header, event), header.size());
    EXPECT_EQ(event.kind, Kind::kError);
    EXPECT_EQ(event.code, CloseCode::kMessageTooBig);
    EXPECT_TRUE(reader.finished());
    EXPECT_EQ(reader.read(header, event), 0u) << "a finished reader takes nothing more";
  }
  // 6 + 6 bytes in two fragments pass the 10-byte limit together.
  EXPECT_EQ(first_error({0x02, 0x06, 1, 2, 3, 4, 5, 6, 0x80, 0x06, 1, 2, 3, 4, 5, 6}, l).code,
            CloseCode::kMessageTooBig);
  EXPECT_EQ(first_error({0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x00}, l).code,
            CloseCode::kPolicyViolation);  // 4 fragments
}

TEST(WebSocketFrame, Utf8IsCheckedStrictly) {
  EXPECT_TRUE(is_valid_utf8(text("plain ascii")));
  EXPECT_TRUE(is_valid_utf8(Bytes{0xC3, 0xA9, 0xE2, 0x82, 0xAC, 0xF0, 0x9F, 0x98, 0x80}));
  EXPECT_FALSE(is_valid_utf8(Bytes{0xC0, 0x80}));              // overlong NUL
  EXPECT_FALSE(is_valid_utf8(Bytes{0xED, 0xA0, 0x80}));        // a surrogate
  EXPECT_FALSE(is_valid_utf8(Bytes{0xF4, 0x90, 0x80, 0x80}));  // past U+10FFFF
  EXPECT_FALSE(is_valid_utf8(Bytes{0xE2, 0x82}));              // truncated
  EXPECT_FALSE(is_valid_utf8(Bytes{0x80}));                    // a lone continuation byte
}

TEST(WebSocketFrame, CloseFramesCarryTheCodeAndACutReason) {
  const Bytes frame = close_frame(CloseCode::kMessageTooBig, "too big");
  EXPECT_EQ(frame, (Bytes{0x88, 0x09, 0x03, 0xF1, 't', 'o', 'o', ' ', 'b', 'i', 'g'}));
  // 200 two-byte characters: cut to at most 123 bytes, at a character boundary.
  std::string long_reason;
  for (int i = 0; i < 200; ++i) long_reason += "\xC3\xA9";
  const Bytes cut = close_frame(CloseCode::kNormal, long_reason);
  ASSERT_LE(cut.size(), 2u + 125u);
  EXPECT_EQ(cut[1], 2 + 122);
  EXPECT_TRUE(is_valid_utf8(std::span(cut).subspan(4)));
}

TEST(WebSocketHandshake, TheAcceptKeyOfTheRfcExample) {
  EXPECT_EQ(accept_key("dGhlIHNhbXBsZSBub25jZQ=="), "s3pPLMBiTxaQ9kYGzzhZRbK+xOo=");
}

TEST(WebSocketHandshake, RequestsAreParsedAndChecked) {
  Result<HttpRequest> request = parse_request(
      "GET /ws?x=1 HTTP/1.1\r\nHost: 127.0.0.1:7451\r\nUpgrade: WebSocket\r\n"
      "Connection: keep-alive, Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
      "Sec-WebSocket-Version: 13\r\n\r\n");
  ASSERT_TRUE(request) << request.error().message;
  EXPECT_EQ(request->method, "GET");
  EXPECT_EQ(*request->path(), "/ws");
  EXPECT_EQ(*request->header("host"), "127.0.0.1:7451");
  EXPECT_FALSE(check_websocket_request(*request).has_value());

  request->headers.erase(request->headers.begin() + 4);  // the version
  ASSERT_TRUE(check_websocket_request(*request).has_value());
  EXPECT_EQ(check_websocket_request(*request)->status, 426);

  EXPECT_FALSE(parse_request("GET / HTTP/2\r\n\r\n"));
  EXPECT_FALSE(parse_request("GET  / HTTP/1.1\r\n\r\n"));
  EXPECT_FALSE(parse_request("GET / HTTP/1.1\r\nno colon\r\n\r\n"));
  EXPECT_FALSE(parse_request("GET example.com HTTP/1.1\r\n\r\n"));

  Result<HttpRequest> encoded = parse_request("GET /library/a%2Fb HTTP/1.1\r\n\r\n");
  ASSERT_TRUE(encoded);
  EXPECT_FALSE(encoded->path()) << "an encoded slash would name another path";
  encoded = parse_request("GET /library/Fox%20Run HTTP/1.1\r\n\r\n");
  EXPECT_EQ(*encoded->path(), "/library/Fox Run");
}

}  // namespace
}  // namespace inbetween::websocket
