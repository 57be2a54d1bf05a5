// Every bad request gets an Error naming its request, with the right code, and the connection
// stays usable; malformed buffers, oversized prefixes and limits get a fatal error and a close;
// no byte sequence brings the server down.
#include <gtest/gtest.h>

#include <random>

#include "server/raw_session.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

using protocol::ErrorCode;

class ErrorsTest : public ::testing::Test {
 protected:
  ErrorsTest() : server_(library_of({make_test_asset("Rig")})) {}
  TestServer server_;
};

TEST_F(ErrorsTest, EveryBadSubscribeIsRefusedWithItsCodeAndTheConnectionStaysUsable) {
  RawSession s(server_.port());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    const char* what;
    flatbuffers::FlatBufferBuilder request;
    ErrorCode code;
    const char* says;
  };
  std::vector<Case> cases;
  cases.push_back({"unknown clip", subscribe_request(21, "Rig/nope"), ErrorCode::UnknownClip,
                   "no clip named 'Rig/nope'"});
  cases.push_back(
      {"no clip name", subscribe_request(22, nullptr), ErrorCode::BadRequest, "needs a clip name"});
  cases.push_back({"unknown joint",
                   subscribe_request(23, "Rig/move", 1, 0, protocol::LoopMode::Loop,
                                     protocol::Space::Local, {"root", "wing"}),
                   ErrorCode::UnknownJoint, "has no joint 'wing'"});
  cases.push_back({"repeated joint",
                   subscribe_request(24, "Rig/move", 1, 0, protocol::LoopMode::Loop,
                                     protocol::Space::Local, {"arm", "arm"}),
                   ErrorCode::BadRequest, "listed twice"});
  cases.push_back({"NaN rate", subscribe_request(25, "Rig/move", nan), ErrorCode::BadRate, "rate"});
  cases.push_back(
      {"huge rate", subscribe_request(26, "Rig/move", 1e6f), ErrorCode::BadRate, "|rate| <= 1000"});
  cases.push_back({"send rate above the tick rate",
                   subscribe_request(27, "Rig/move", 1, 0, protocol::LoopMode::Loop,
                                     protocol::Space::Local, {}, 500.0),
                   ErrorCode::BadRate, "send rate"});
  cases.push_back({"negative send rate",
                   subscribe_request(28, "Rig/move", 1, 0, protocol::LoopMode::Loop,
                                     protocol::Space::Local, {}, -1.0),
                   ErrorCode::BadRate, "send rate"});
  cases.push_back({"send rate too small to be told from 0 (every tick)",
                   subscribe_request(32, "Rig/move", 1, 0, protocol::LoopMode::Loop,
                                     protocol::Space::Local, {}, 5e-324),
                   ErrorCode::BadRate, "or from 0.001 Hz"});
  cases.push_back({"infinite start time", subscribe_request(29, "Rig/move", 1, inf),
                   ErrorCode::BadRequest, "start time"});
  cases.push_back({"unknown loop mode",
                   subscribe_request(30, "Rig/move", 1, 0, static_cast<protocol::LoopMode>(9)),
                   ErrorCode::BadRequest, "loop mode 9"});
  cases.push_back({"unknown space",
                   subscribe_request(31, "Rig/move", 1, 0, protocol::LoopMode::Loop,
                                     static_cast<protocol::Space>(4)),
                   ErrorCode::BadRequest, "space 4"});
  for (Case& c : cases) {
    SCOPED_TRACE(c.what);
    const std::optional<ErrorReply> error = as_error(s.exchange(c.request));
    ASSERT_TRUE(error);
    EXPECT_EQ(error->code, c.code) << error->message;
    EXPECT_NE(error->message.find(c.says), std::string::npos) << error->message;
    EXPECT_FALSE(error->fatal);
    const protocol::Envelope* sent =
        protocol::GetSizePrefixedEnvelope(c.request.GetBufferPointer());
    EXPECT_EQ(error->request_id, sent->request_id());
  }
  expect_usable(s);
}

TEST_F(ErrorsTest, BadPlaybackRequestsAreRefusedAndTheConnectionStaysUsable) {
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c.subscribe(options);
  ASSERT_TRUE(sub.ok());
  const std::uint32_t id = (*sub)->id;
  struct Case {
    const char* what;
    std::uint32_t id;
    client::PlaybackChange change;
    ErrorCode code;
  };
  client::PlaybackChange pause;
  pause.paused = true;
  client::PlaybackChange nothing;
  client::PlaybackChange nan_rate;
  nan_rate.rate = std::numeric_limits<float>::quiet_NaN();
  client::PlaybackChange fast;
  fast.rate = -2000.0f;
  client::PlaybackChange nan_seek;
  nan_seek.seek_time_s = std::numeric_limits<double>::quiet_NaN();
  const Case cases[] = {{"unknown subscription", id + 100, pause, ErrorCode::UnknownSubscription},
                        {"nothing to change", id, nothing, ErrorCode::BadRequest},
                        {"NaN rate", id, nan_rate, ErrorCode::BadRate},
                        {"rate too large", id, fast, ErrorCode::BadRate},
                        {"NaN seek", id, nan_seek, ErrorCode::BadRequest}};
  for (const Case& k : cases) {
    SCOPED_TRACE(k.what);
    Result<client::PlaybackState> result = c.change_playback(k.id, k.change);
    ASSERT_FALSE(result.ok());
    ASSERT_TRUE(c.last_server_error().has_value()) << result.error().message;
    EXPECT_EQ(c.last_server_error()->code, k.code) << result.error().message;
    EXPECT_NE(result.error().message.find(protocol::error_code_name(k.code)), std::string::npos);
    EXPECT_TRUE(c.is_open());
  }
  const Status unsubscribed = c.unsubscribe(id + 100);
  ASSERT_FALSE(unsubscribed.ok());
  EXPECT_EQ(c.last_server_error()->code, ErrorCode::UnknownSubscription);
  // The subscription itself was never disturbed.
  ASSERT_TRUE(next_frame(c));
  EXPECT_TRUE(c.unsubscribe(id).ok());
  EXPECT_TRUE(c.ping().ok());
}

TEST_F(ErrorsTest, RequestsBeforeHelloAndASecondHelloAreRefused) {
  RawSocket socket(server_.port());
  flatbuffers::FlatBufferBuilder list;
  protocol::finish_envelope(list, 5, protocol::CreateListClips(list));
  socket.send(list);
  std::optional<ErrorReply> error = as_error(socket.receive_message());
  ASSERT_TRUE(error);
  EXPECT_EQ(error->code, ErrorCode::HandshakeRequired);
  EXPECT_EQ(error->request_id, 5u);
  EXPECT_FALSE(error->fatal);
  // Still usable: the handshake goes through now.
  flatbuffers::FlatBufferBuilder hello = hello_message(1, 1, 6);
  socket.send(hello);
  const std::vector<std::uint8_t> welcome = socket.receive_message();
  ASSERT_FALSE(welcome.empty());
  EXPECT_EQ(envelope_of(welcome)->message_type(), protocol::Message::Welcome);
  EXPECT_EQ(envelope_of(welcome)->request_id(), 6u);
  flatbuffers::FlatBufferBuilder again = hello_message(1, 1, 7);
  socket.send(again);
  error = as_error(socket.receive_message());
  ASSERT_TRUE(error);
  EXPECT_EQ(error->code, ErrorCode::BadRequest);
  EXPECT_EQ(error->request_id, 7u);
}

TEST_F(ErrorsTest, UnknownAndServerSideMessageTypesAreRefused) {
  RawSession s(server_.port());
  // A tag from a newer protocol: a well-formed table under a tag this server does not know.
  flatbuffers::FlatBufferBuilder future;
  const auto table = protocol::CreatePing(future, 1);
  protocol::FinishSizePrefixedEnvelopeBuffer(
      future,
      protocol::CreateEnvelope(future, 40, static_cast<protocol::Message>(77), table.Union()));
  std::optional<ErrorReply> error = as_error(s.exchange(future));
  ASSERT_TRUE(error);
  EXPECT_EQ(error->code, ErrorCode::UnknownMessage);
  EXPECT_EQ(error->request_id, 40u);
  // NONE: an envelope without a message.
  flatbuffers::FlatBufferBuilder none;
  protocol::FinishSizePrefixedEnvelopeBuffer(none, protocol::CreateEnvelope(none, 41));
  error = as_error(s.exchange(none));
  ASSERT_TRUE(error);
  EXPECT_EQ(error->code, ErrorCode::UnknownMessage);
  // A server-to-client message sent by a client.
  flatbuffers::FlatBufferBuilder welcome;
  protocol::finish_envelope(welcome, 42, protocol::CreateWelcome(welcome));
  error = as_error(s.exchange(welcome));
  ASSERT_TRUE(error);
  EXPECT_EQ(error->code, ErrorCode::UnknownMessage);
  EXPECT_NE(error->message.find("server-to-client"), std::string::npos);
  expect_usable(s);
}

TEST_F(ErrorsTest, AMajorVersionMismatchIsRefusedAndClosed) {
  for (const std::uint16_t major : {std::uint16_t{0}, std::uint16_t{2}, std::uint16_t{65535}}) {
    SCOPED_TRACE(major);
    RawSocket socket(server_.port());
    flatbuffers::FlatBufferBuilder hello = hello_message(major, 3, 9);
    socket.send(hello);
    const std::optional<ErrorReply> error = as_error(socket.receive_message());
    ASSERT_TRUE(error);
    EXPECT_EQ(error->code, ErrorCode::VersionMismatch);
    EXPECT_EQ(error->request_id, 9u);
    EXPECT_TRUE(error->fatal);
    EXPECT_NE(error->message.find("this server speaks 1." +
                                  std::to_string(protocol::kProtocolMinor)),
              std::string::npos)
        << error->message;
    EXPECT_TRUE(socket.closed_by_peer());
  }
  // Any minor version of major 1 is welcome (fields are only added).
  RawSocket socket(server_.port());
  flatbuffers::FlatBufferBuilder hello = hello_message(1, 200, 1);
  socket.send(hello);
  const std::vector<std::uint8_t> welcome = socket.receive_message();
  ASSERT_FALSE(welcome.empty());
  EXPECT_EQ(envelope_of(welcome)->message_type(), protocol::Message::Welcome);
}

TEST_F(ErrorsTest, TheClientLibrarySaysClearlyThatItsVersionWasRefused) {
  client::ClientOptions options;
  options.protocol_major = 2;
  options.protocol_minor = 0;
  Result<client::Client> c = client::Client::connect(server_.address(), options);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("refused protocol version 2.0"), std::string::npos)
      << c.error().message;
  EXPECT_NE(c.error().message.find("speaks 1." + std::to_string(protocol::kProtocolMinor)),
            std::string::npos)
      << c.error().message;
}

TEST_F(ErrorsTest, AMalformedBufferGetsAnErrorAndTheConnectionIsClosed) {
  std::mt19937 rng(7);
  for (int variant = 0; variant < 3; ++variant) {
    SCOPED_TRACE(variant);
    RawSession s(server_.port());
    std::vector<std::uint8_t> bad;
    if (variant == 0) {
      bad.assign(64, 0);  // a prefix and 60 bytes of zeros: no identifier
      for (std::size_t i = 4; i < bad.size(); ++i) bad[i] = std::uint8_t(rng());
    } else if (variant == 1) {
      // The identifier and a root offset pointing far outside the buffer.
      bad = {0, 0, 0, 0, 0xff, 0xff, 0x00, 0x00, 'I', 'N', 'B', 'T', 0, 0, 0, 0};
    } else {
      // A known tag whose table offset is missing (passes the generated verifier).
      flatbuffers::FlatBufferBuilder b;
      protocol::EnvelopeBuilder e(b);
      e.add_request_id(3);
      e.add_message_type(protocol::Message::Subscribe);
      protocol::FinishSizePrefixedEnvelopeBuffer(b, e.Finish());
      bad.assign(b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize());
    }
    const std::uint32_t body = std::uint32_t(bad.size() - 4);
    std::memcpy(bad.data(), &body, 4);
    ASSERT_TRUE(s.socket().send(bad));
    const std::optional<ErrorReply> error = as_error(s.socket().receive_message());
    ASSERT_TRUE(error);
    EXPECT_EQ(error->code, ErrorCode::MalformedMessage) << error->message;
    EXPECT_TRUE(error->fatal);
    EXPECT_TRUE(s.socket().closed_by_peer());
  }
  // The server is unharmed.
  RawSession after(server_.port());
  expect_usable(after);
}

TEST_F(ErrorsTest, AnOversizedPrefixIsRefusedBeforeTheBodyIsRead) {
  RawSession s(server_.port());
  // Only the prefix: 16 MiB announced, nothing follows. The answer cannot depend on the body.
  const std::uint32_t huge = 16u << 20;
  std::uint8_t prefix[4];
  std::memcpy(prefix, &huge, 4);
  ASSERT_TRUE(s.socket().send(prefix));
  const std::optional<ErrorReply> error = as_error(s.socket().receive_message());
  ASSERT_TRUE(error);
  EXPECT_EQ(error->code, ErrorCode::MessageTooLarge);
  EXPECT_NE(error->message.find("16777216 bytes exceeds the limit of 65536"), std::string::npos)
      << error->message;
  EXPECT_TRUE(error->fatal);
  EXPECT_TRUE(s.socket().closed_by_peer());
  // A prefix too small for an envelope is malformed.
  RawSession t(server_.port());
  const std::uint8_t tiny[] = {3, 0, 0, 0, 1, 2, 3};
  ASSERT_TRUE(t.socket().send(tiny));
  const std::optional<ErrorReply> small = as_error(t.socket().receive_message());
  ASSERT_TRUE(small);
  EXPECT_EQ(small->code, ErrorCode::MalformedMessage);
  EXPECT_TRUE(server_.log().contains("MessageTooLarge"));
}

TEST(ErrorLimits, ConnectionsBeyondTheLimitAreRefused) {
  server::ServerConfig config = test_config();
  config.max_connections = 2;
  TestServer server(library_of({make_test_asset("Rig")}), config);
  client::Client a = server.connect("a");
  client::Client b = server.connect("b");
  client::ClientOptions options;
  options.connect_timeout = 3s;
  Result<client::Client> third = client::Client::connect(server.address(), options);
  ASSERT_FALSE(third.ok());
  EXPECT_NE(third.error().message.find("TooManyConnections"), std::string::npos)
      << third.error().message;
  // Once one leaves, there is room again.
  a.close();
  ASSERT_TRUE(server.wait_for([](const server::ServerSnapshot& s) { return s.connections == 1; }));
  Result<client::Client> fourth = client::Client::connect(server.address(), options);
  EXPECT_TRUE(fourth.ok()) << fourth.error().message;
}

TEST(ErrorLimits, SubscriptionsBeyondTheLimitAreRefused) {
  server::ServerConfig config = test_config();
  config.max_subscriptions_per_connection = 2;
  TestServer server(library_of({make_test_asset("Rig")}), config);
  client::Client c = server.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/still";
  ASSERT_TRUE(c.subscribe(options).ok());
  Result<std::shared_ptr<const client::SubscriptionInfo>> second = c.subscribe(options);
  ASSERT_TRUE(second.ok());
  Result<std::shared_ptr<const client::SubscriptionInfo>> third = c.subscribe(options);
  ASSERT_FALSE(third.ok());
  EXPECT_EQ(c.last_server_error()->code, ErrorCode::TooManySubscriptions);
  ASSERT_TRUE(c.unsubscribe((*second)->id).ok());
  EXPECT_TRUE(c.subscribe(options).ok());
}

TEST(ErrorLimits, AClientThatNeverSaysHelloIsDisconnected) {
  server::ServerConfig config = test_config();
  config.handshake_timeout = 150ms;
  TestServer server(library_of({make_test_asset("Rig")}), config);
  RawSocket socket(server.port());
  const std::optional<ErrorReply> error = as_error(socket.receive_message(3s));
  ASSERT_TRUE(error);
  EXPECT_EQ(error->code, ErrorCode::Timeout);
  EXPECT_TRUE(error->fatal);
  EXPECT_TRUE(socket.closed_by_peer());
}

TEST_F(ErrorsTest, NoByteSequenceBringsTheServerDown) {
  // Seeded garbage of every shape: random prefixes (small, large, exact), random bodies with and
  // without the identifier, and mutations of real requests after a valid Hello. Each connection
  // either gets answers or is closed; the server must keep serving.
  std::mt19937 rng(2024);
  flatbuffers::FlatBufferBuilder real =
      subscribe_request(1, "Rig/move", 2.0f, 0.5, protocol::LoopMode::PingPong,
                        protocol::Space::Model, {"arm", "root"}, 50.0);
  const std::vector<std::uint8_t> real_bytes(real.GetBufferPointer(),
                                             real.GetBufferPointer() + real.GetSize());
  int answered = 0;
  int closed_or_silent = 0;
  for (int trial = 0; trial < 60; ++trial) {
    RawSocket socket(server_.port());
    ASSERT_TRUE(socket.connected());
    // A third of the trials send a few lightly mutated requests (most pass the verifier and
    // reach the handlers); the rest send heavier garbage, welcomed or not.
    const bool light = trial % 3 == 0;
    if (trial % 3 != 2) {
      flatbuffers::FlatBufferBuilder hello = hello_message();
      socket.send(hello);
    }
    for (int m = 0; m < (light ? 3 : 10); ++m) {
      std::vector<std::uint8_t> bytes;
      if (light) {
        bytes = real_bytes;
        bytes[4 + rng() % (bytes.size() - 4)] = std::uint8_t(rng());
        if (!socket.send(bytes)) break;
        continue;
      }
      switch (rng() % 3) {
        case 0: {  // a mutated real request with a matching prefix
          bytes = real_bytes;
          for (int f = 0; f < 1 + int(rng() % 6); ++f) {
            bytes[4 + rng() % (bytes.size() - 4)] = std::uint8_t(rng());
          }
          break;
        }
        case 1: {  // random body with the identifier
          bytes.resize(12 + rng() % 200);
          for (auto& byte : bytes) byte = std::uint8_t(rng());
          const std::uint32_t body = std::uint32_t(bytes.size() - 4);
          std::memcpy(bytes.data(), &body, 4);
          std::memcpy(bytes.data() + 8, "INBT", 4);
          break;
        }
        default: {  // pure noise, prefix included
          bytes.resize(1 + rng() % 64);
          for (auto& byte : bytes) byte = std::uint8_t(rng());
          break;
        }
      }
      if (!socket.send(bytes)) break;  // closed on us: fine
    }
    // A final Ping whose answer proves the server got through every byte before it (a random
    // prefix may announce a body that swallows the Ping: then the close comes at the deadline).
    flatbuffers::FlatBufferBuilder ping;
    protocol::finish_envelope(ping, 0xfeed, protocol::CreatePing(ping, 1));
    socket.send(ping);
    for (;;) {
      const std::vector<std::uint8_t> reply = socket.receive_message(300ms);
      if (reply.empty()) {
        ++closed_or_silent;
        break;
      }
      Result<const protocol::Envelope*> e = protocol::verify_envelope(reply);
      ASSERT_TRUE(e.ok()) << "the server sent a malformed message: " << e.error().message;
      if ((*e)->request_id() == 0xfeed) {
        ++answered;
        break;
      }
    }
  }
  // Both outcomes happened: the garbage reached the request handlers, not only the framing.
  EXPECT_GT(answered, 0);
  EXPECT_GT(closed_or_silent, 0);
  client::Client c = server_.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  ASSERT_TRUE(c.subscribe(options).ok());
  EXPECT_TRUE(next_frame(c));
  EXPECT_TRUE(c.ping().ok());
}

}  // namespace
}  // namespace inbetween::testing
