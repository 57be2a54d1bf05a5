// Peers that try to lock others out or starve them within the protocol's rules (issue 10's
// review): connections that ask for nothing, messages trickled byte by byte, one address taking
// every slot, one peer subscribing to everything, a peer speaking HTTP, and names that try to
// forge log lines. Each is played against the real server over loopback; a second peer is a
// second loopback address (127.0.0.2), which Linux routes like 127.0.0.1.
#include <gtest/gtest.h>

#include "server/raw_session.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

flatbuffers::FlatBufferBuilder ping_request(std::uint32_t rid) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, rid, protocol::CreatePing(b, 1));
  return b;
}

TEST(RequestTimeout, AConnectionThatAsksForNothingIsClosedAndAPingKeepsItOpen) {
  server::ServerConfig config = test_config();
  config.request_timeout = 300ms;
  TestServer server(library_of({make_test_asset("Rig")}), config);
  RawSession silent(server.port());
  RawSession pinging(server.port());
  // The pinging one asks every 100 ms for 900 ms: three timeouts' worth.
  std::optional<ErrorReply> silent_error;
  for (int i = 0; i < 9; ++i) {
    const std::vector<std::uint8_t> pong = pinging.exchange(ping_request(100 + i));
    const protocol::Envelope* e = pong.empty() ? nullptr : envelope_of(pong);
    ASSERT_NE(e, nullptr) << "the pinging connection was closed after " << i * 100 << " ms";
    EXPECT_EQ(e->message_type(), protocol::Message::Pong);
    std::this_thread::sleep_for(100ms);
  }
  silent_error = as_error(silent.socket().receive_message(1s));
  ASSERT_TRUE(silent_error) << "the silent connection got no Timeout error";
  EXPECT_EQ(silent_error->code, ErrorCode::Timeout);
  EXPECT_TRUE(silent_error->fatal);
  EXPECT_NE(silent_error->message.find("a Ping keeps"), std::string::npos)
      << silent_error->message;
  EXPECT_TRUE(silent.socket().closed_by_peer());
  EXPECT_EQ(server.server().snapshot().disconnects_request_timeout, 1u);
}

TEST(RequestTimeout, ASubscriberThatOnlyReadsFramesStays) {
  server::ServerConfig config = test_config();
  config.request_timeout = 200ms;
  TestServer server(library_of({make_test_asset("Rig")}), config);
  client::Client c = server.connect();
  client::SubscribeOptions options;
  options.clip = "Rig/move";
  ASSERT_TRUE(c.subscribe(options).ok());
  // 600 ms of frames, three timeouts, without a single request.
  const auto until = std::chrono::steady_clock::now() + 600ms;
  std::size_t frames = 0;
  while (std::chrono::steady_clock::now() < until) {
    ASSERT_TRUE(next_frame(c)) << "closed after " << frames << " frames";
    ++frames;
  }
  EXPECT_GT(frames, 30u);
}

TEST(RequestTimeout, AMessageTrickledByteByByteIsCutOff) {
  server::ServerConfig config = test_config();
  config.request_timeout = 300ms;
  TestServer server(library_of({make_test_asset("Rig")}), config);
  RawSession s(server.port());
  // A real subscription, so only the trickle can be the reason.
  ASSERT_TRUE(s.exchange(subscribe_request(1, "Rig/move")).size() > 0);
  const flatbuffers::FlatBufferBuilder ping = ping_request(2);
  const std::span<const std::uint8_t> bytes = ping.GetBufferSpan();
  bool cut_off = false;
  for (std::size_t i = 0; i < bytes.size() && !cut_off; ++i) {
    if (!s.socket().send(bytes.subspan(i, 1))) cut_off = true;
    std::this_thread::sleep_for(60ms);
    cut_off = cut_off || server.server().snapshot().disconnects_request_timeout == 1;
  }
  ASSERT_TRUE(server.wait_for(
      [](const server::ServerSnapshot& snap) { return snap.disconnects_request_timeout == 1; }))
      << "a " << bytes.size() << "-byte message sent over " << bytes.size() * 60
      << " ms was not cut off";
  EXPECT_TRUE(server.log().contains("a message is still incomplete"));
}

TEST(PeerLimits, OneAddressCannotTakeEverySlot) {
  server::ServerConfig config = test_config();
  config.max_connections = 8;
  config.max_connections_per_peer = 3;
  config.reserved_connections = 2;
  TestServer server(library_of({make_test_asset("Rig")}), config);
  // 127.0.0.1 gets its three; the fourth is refused by the per-address limit.
  std::vector<std::unique_ptr<RawSession>> mine;
  for (int i = 0; i < 3; ++i) mine.push_back(std::make_unique<RawSession>(server.port()));
  RawSocket fourth(server.port());
  std::optional<ErrorReply> refused = as_error(fourth.receive_message());
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->code, ErrorCode::TooManyConnections);
  EXPECT_NE(refused->message.find("max_connections_per_peer"), std::string::npos)
      << refused->message;
  // Other addresses fill the server up to its reserved slots: 127.0.0.2 and .3 take three each
  // is six of eight; .2's next one would take a reserved slot while it already holds some.
  std::vector<std::unique_ptr<RawSession>> others;
  for (int i = 0; i < 3; ++i) {
    others.push_back(std::make_unique<RawSession>(server.port(), "127.0.0.2"));
  }
  ASSERT_TRUE(server.wait_for([](const server::ServerSnapshot& s) { return s.connections == 6; }));
  // 127.0.0.3 holds none: it may take a reserved slot, but only one.
  RawSession greedy(server.port(), "127.0.0.3");
  expect_usable(greedy);
  RawSocket greedy_again(server.port(), 0, "127.0.0.3");
  refused = as_error(greedy_again.receive_message());
  ASSERT_TRUE(refused) << "a peer that already has a connection took a reserved slot";
  EXPECT_EQ(refused->code, ErrorCode::TooManyConnections);
  EXPECT_NE(refused->message.find("kept for addresses that have none"), std::string::npos)
      << refused->message;
  // A newcomer still gets in.
  RawSession newcomer(server.port(), "127.0.0.4");
  expect_usable(newcomer);
}

TEST(PeerBudgets, AGreedyPeerIsRefusedBeforeItHurtsTheOthers) {
  server::ServerConfig config = test_config();
  config.max_subscriptions_per_connection = 100000;
  // The test rig has 4 joints: 40 subscriptions per address, 60 for the server.
  config.max_joints_per_tick_per_peer = 160;
  config.max_joints_per_tick = 240;
  TestServer server(library_of({make_test_asset("Rig")}), config);

  RawSession good(server.port(), "127.0.0.2");
  ASSERT_FALSE(good.exchange(subscribe_request(1, "Rig/move")).empty());

  RawSession greedy(server.port());
  std::size_t granted = 0;
  std::optional<ErrorReply> refusal;
  for (std::uint32_t rid = 10; rid < 1000 && !refusal; ++rid) {
    const std::vector<std::uint8_t> reply = greedy.exchange(subscribe_request(rid, "Rig/move"));
    refusal = as_error(reply);
    if (!refusal) ++granted;
  }
  ASSERT_TRUE(refusal) << "the greedy peer was never refused";
  EXPECT_EQ(granted, 40u);
  EXPECT_EQ(refusal->code, ErrorCode::OverBudget);
  EXPECT_FALSE(refusal->fatal);
  EXPECT_NE(refusal->message.find("max_joints_per_tick_per_peer"), std::string::npos)
      << refusal->message;
  // The other peer may still subscribe, and its stream keeps every tick: no sequence gap.
  ASSERT_FALSE(as_error(good.exchange(subscribe_request(2, "Rig/still"))));
  std::uint64_t last_sequence = 0;
  std::size_t frames = 0;
  for (int i = 0; i < 60; ++i) {
    const std::vector<std::uint8_t> message = good.socket().receive_message();
    const protocol::Envelope* e = message.empty() ? nullptr : envelope_of(message);
    ASSERT_NE(e, nullptr);
    if (e->message_type() != protocol::Message::PoseFrame) continue;
    const protocol::PoseFrame* frame = e->message_as_PoseFrame();
    if (frame->subscription_id() != 1) continue;
    if (frames++ > 0) {
      EXPECT_EQ(frame->sequence(), last_sequence + 1);
    }
    last_sequence = frame->sequence();
  }
  EXPECT_GT(frames, 20u);
  // And the server-wide budget holds against many addresses: 60 in all, whoever asks.
  RawSession third(server.port(), "127.0.0.3");
  std::size_t third_granted = 0;
  for (std::uint32_t rid = 10; rid < 100; ++rid) {
    const std::optional<ErrorReply> e = as_error(third.exchange(subscribe_request(rid, "Rig/move")));
    if (e) {
      EXPECT_NE(e->message.find("max_joints_per_tick)"), std::string::npos) << e->message;
      break;
    }
    ++third_granted;
  }
  EXPECT_EQ(third_granted, 60u - 40u - 2u);
  // The server's whole budget is in use, and no more.
  EXPECT_TRUE(server.wait_for(
      [](const server::ServerSnapshot& snap) { return snap.joints_per_tick == 240.0; }))
      << server.server().snapshot().joints_per_tick;
}

TEST(TextPeers, AnHttpRequestGetsAnHttpAnswerAndALogLineSayingWhatItWas) {
  TestServer server(library_of({make_test_asset("Rig")}));
  RawSocket browser(server.port());
  const std::string request = "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  browser.send(std::span(reinterpret_cast<const std::uint8_t*>(request.data()), request.size()));
  const std::vector<std::uint8_t> answer = browser.receive_exactly(1 << 12, 1s);
  const std::string text(answer.begin(), answer.end());
  EXPECT_EQ(text.rfind("HTTP/1.1 400 Bad Request\r\n", 0), 0u) << text;
  EXPECT_NE(text.find("Inbetween pose protocol"), std::string::npos) << text;
  EXPECT_TRUE(browser.closed_by_peer());
  EXPECT_TRUE(server.log().contains("sent text, not the Inbetween protocol: 'GET / HTTP/1.1'"))
      << server.log().all();
  EXPECT_FALSE(server.log().contains("MessageTooLarge")) << server.log().all();
}

TEST(LogInjection, NamesFromFilesAndClientsCannotForgeLinesOrReachTheTerminal) {
  Asset asset = make_test_asset("Rig");
  // A clip whose name ends one log line and forges another, with a terminal escape in it.
  Result<Clip> evil = Clip::make(
      "x\n[2026-01-01 00:00:00.000] [critical] forged\x1b[2J",
      std::vector<Channel>(asset.clips[0].channels().begin(), asset.clips[0].channels().end()),
      asset.skeleton.joint_count());
  ASSERT_TRUE(evil.ok());
  const std::string evil_name = "Rig/" + evil->name();
  asset.clips.push_back(std::move(*evil));
  TestServer server(library_of({std::move(asset)}));
  RawSession s(server.port());
  ASSERT_FALSE(as_error(s.exchange(subscribe_request(1, evil_name.c_str()))));
  // A client's joint names reach the log at debug level.
  (void)s.exchange(subscribe_request(2, "Rig/move", 1, 0, protocol::LoopMode::Loop,
                                     protocol::Space::Local, {"root\n[critical] forged too"}));
  ASSERT_TRUE(server.wait_for([&](const server::ServerSnapshot&) {
    return server.log().contains("has no joint");
  }));
  const std::string log = server.log().all();
  EXPECT_EQ(log.find('\x1b'), std::string::npos);
  EXPECT_EQ(log.find("\n[2026-01-01"), std::string::npos) << log;
  EXPECT_EQ(log.find("\n[critical]"), std::string::npos) << log;
  EXPECT_NE(log.find("x\\x0a[2026-01-01 00:00:00.000] [critical] forged\\x1b[2J"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("root\\x0a[critical] forged too"), std::string::npos) << log;
}

}  // namespace
}  // namespace inbetween::testing
