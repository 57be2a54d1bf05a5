// Clients that misbehave at the socket level: one that never reads (the server must keep its
// tick for everyone else, keep that client's backlog bounded, and drop it after the idle
// timeout), and clients that vanish abruptly in the middle of a message, in both directions.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <string>
#include <vector>

#include "inbetween/demo_rig.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

flatbuffers::FlatBufferBuilder subscribe_walk(std::uint32_t rid) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, rid, protocol::CreateSubscribe(b, b.CreateString("DemoRig/walk")));
  return b;
}

TEST(SlowClient, ANeverReadingClientCostsOthersNothingAndIsDroppedWithAReason) {
  server::ServerConfig config = test_config();
  config.idle_timeout = 2500ms;  // longer than two measuring windows
  config.socket_send_buffer_bytes = 4096;  // small kernel buffers: back-pressure within ticks
  TestServer server(server::ClipLibrary::demo(), config);

  // Eight subscriptions of the 58-joint walk (about 2.4 KB a frame, 190 KB/s) and never a read.
  constexpr int kStuckSubscriptions = 8;
  RawSocket stuck(server.port(), 4096);
  flatbuffers::FlatBufferBuilder hello = hello_message();
  ASSERT_TRUE(stuck.send(hello));
  for (int i = 0; i < kStuckSubscriptions; ++i) {
    flatbuffers::FlatBufferBuilder subscribe = subscribe_walk(std::uint32_t(10 + i));
    ASSERT_TRUE(stuck.send(subscribe));
  }
  ASSERT_TRUE(server.wait_for([](const server::ServerSnapshot& s) {
    return s.subscriptions == kStuckSubscriptions && s.frames_dropped > 0;
  })) << "the stuck client never filled its socket";

  // Meanwhile a good client streams at full rate.
  client::Client good = server.connect("good");
  client::SubscribeOptions options;
  options.clip = "DemoRig/wave";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = good.subscribe(options);
  ASSERT_TRUE(sub.ok());
  std::size_t max_backlog = 0;
  struct Window {
    std::uint64_t ticks = 0, frames = 0, gaps = 0;
  };
  auto measure = [&](std::chrono::milliseconds length) {
    Window w;
    std::uint64_t first_tick = 0, last_tick = 0, last_sequence = 0;
    const auto until = std::chrono::steady_clock::now() + length;
    while (std::chrono::steady_clock::now() < until) {
      std::optional<client::Frame> frame = next_frame(good);
      if (!frame) break;
      if (w.frames == 0) first_tick = frame->tick;
      if (w.frames > 0 && frame->sequence != last_sequence + 1) ++w.gaps;
      last_sequence = frame->sequence;
      last_tick = frame->tick;
      ++w.frames;
      max_backlog = std::max(max_backlog, server.server().snapshot().max_connection_backlog_bytes);
    }
    w.ticks = w.frames == 0 ? 0 : last_tick - first_tick + 1;
    return w;
  };
  Window window = measure(600ms);
  // The claim is about the server: when ctest runs another test beside this one and it takes
  // the CPU from this reader for a moment, the frames it misses are its own. A second window
  // tells the two apart (a server slowed by the stuck socket misses frames in both).
  if (double(window.frames) < 0.9 * double(window.ticks)) window = measure(600ms);
  ASSERT_GT(window.frames, 0u);
  const server::ServerSnapshot during = server.server().snapshot();
  EXPECT_EQ(during.connections, 2u) << "the stuck client must still be connected here";
  // The good client got (nearly) every tick: the stalled socket slowed nobody else.
  EXPECT_GE(double(window.frames), 0.9 * double(window.ticks))
      << window.frames << " frames over " << window.ticks << " ticks";
  EXPECT_LE(window.gaps, window.frames / 20);
  // The stuck client's backlog stays at about one frame per subscription plus one write batch,
  // however long it stalls: 2 × 8 frames of ~2.4 KB, well under 64 KB.
  EXPECT_LT(max_backlog, 64u * 1024u);
  EXPECT_GT(during.frames_dropped, std::uint64_t(kStuckSubscriptions));

  // After the idle timeout it is disconnected, with the reason in the log.
  ASSERT_TRUE(
      server.wait_for([](const server::ServerSnapshot& s) { return s.disconnects_idle == 1; }, 5s));
  EXPECT_TRUE(server.log().contains("took no data for 2500 ms")) << server.log().all();
  EXPECT_TRUE(stuck.closed_by_peer());
  ASSERT_TRUE(server.wait_for([](const server::ServerSnapshot& s) { return s.connections == 1; }));
  EXPECT_TRUE(next_frame(good));
}

TEST(ParallelWrites, EveryConnectionGetsItsWholeStreamWhileOthersStallOrVanish) {
  // On two threads the tick writes its connections' frames on the worker pool (deliver_frames):
  // one thread per connection, socket errors and full sockets settled on the I/O thread after.
  // Good readers must get every frame whole and in order, each the reference pose, while one
  // socket never reads and others reset in the middle of the writes.
  server::ServerConfig config = test_config();
  config.threads = 2;
  config.socket_send_buffer_bytes = 4096;  // full sockets within a tick: the writer takes over
  config.idle_timeout = 20s;                // the stuck socket stays for the whole test
  TestServer server(server::ClipLibrary::demo(), config);
  const Asset demo = demo::make_demo_asset();

  RawSocket stuck(server.port(), 4096);
  flatbuffers::FlatBufferBuilder hello = hello_message();
  ASSERT_TRUE(stuck.send(hello));
  for (int i = 0; i < 8; ++i) {
    flatbuffers::FlatBufferBuilder subscribe = subscribe_walk(std::uint32_t(10 + i));
    ASSERT_TRUE(stuck.send(subscribe));
  }
  constexpr int kGood = 6;
  std::vector<client::Client> good;
  for (int c = 0; c < kGood; ++c) {
    good.push_back(server.connect("good " + std::to_string(c)));
    for (int s = 0; s < 3; ++s) {
      client::SubscribeOptions options;
      options.clip = "DemoRig/walk";
      options.start_time_s = 0.1 * (c * 3 + s);
      ASSERT_TRUE(good.back().subscribe(options).ok());
    }
  }
  std::vector<std::map<std::uint32_t, std::uint64_t>> last_sequence(kGood);
  std::uint64_t frames = 0;
  for (int round = 0; round < 6; ++round) {
    // A connection that resets while the tick may be writing to it.
    RawSocket vanishing(server.port());
    ASSERT_TRUE(vanishing.send(hello));
    for (int i = 0; i < 40; ++i) {
      flatbuffers::FlatBufferBuilder subscribe = subscribe_walk(std::uint32_t(2 + i));
      ASSERT_TRUE(vanishing.send(subscribe));
    }
    ASSERT_GT(vanishing.receive_exactly(30000, 3s).size(), 0u);
    vanishing.reset();
    for (int n = 0; n < 10; ++n) {
      for (int c = 0; c < kGood; ++c) {
        std::optional<client::Frame> frame = next_frame(good[std::size_t(c)]);
        ASSERT_TRUE(frame) << server.log().all();
        expect_frame_matches_reference(*frame, demo.clips[0], demo.skeleton);
        std::uint64_t& last = last_sequence[std::size_t(c)][frame->subscription->id];
        // In order and never twice; a gap is a frame replaced unsent while this reader was
        // slower than a tick (4 KB socket buffers make that easy under a sanitizer).
        if (last != 0) {
          ASSERT_GT(frame->sequence, last);
        }
        last = frame->sequence;
        ++frames;
      }
    }
  }
  EXPECT_EQ(frames, std::uint64_t(6 * 10 * kGood));
  // The vanished connections are gone, with their subscriptions; the stuck one is still there.
  EXPECT_TRUE(server.wait_for([](const server::ServerSnapshot& s) {
    return s.connections == std::size_t(kGood) + 1 && s.subscriptions == std::size_t(kGood) * 3 + 8;
  })) << server.log().all();
}

class AbruptDisconnect : public ::testing::Test {
 protected:
  AbruptDisconnect() : server_(server::ClipLibrary::demo()), good_(server_.connect("good")) {
    client::SubscribeOptions options;
    options.clip = "DemoRig/idle";
    EXPECT_TRUE(good_.subscribe(options).ok());
  }

  // After each abuse: the server is down to the good connection and still streams to it.
  void expect_server_unharmed() {
    EXPECT_TRUE(server_.wait_for([](const server::ServerSnapshot& s) {
      return s.connections == 1 && s.subscriptions == 1;
    })) << server_.log().all();
    for (int n = 0; n < 3; ++n) EXPECT_TRUE(next_frame(good_));
    EXPECT_TRUE(good_.ping().ok());
  }

  TestServer server_;
  client::Client good_;
};

TEST_F(AbruptDisconnect, ResetInTheMiddleOfARequest) {
  RawSocket socket(server_.port());
  flatbuffers::FlatBufferBuilder hello = hello_message();
  ASSERT_TRUE(socket.send(hello));
  ASSERT_FALSE(socket.receive_message().empty());
  flatbuffers::FlatBufferBuilder subscribe = subscribe_walk(2);
  const auto bytes = subscribe.GetBufferSpan();
  ASSERT_TRUE(socket.send(bytes.first(bytes.size() / 2)));
  socket.reset();
  expect_server_unharmed();
}

TEST_F(AbruptDisconnect, CloseInsideTheSizePrefix) {
  {
    RawSocket socket(server_.port());
    const std::uint8_t two_bytes[] = {0x20, 0x00};
    ASSERT_TRUE(socket.send(two_bytes));
  }  // orderly close after half a prefix
  expect_server_unharmed();
}

TEST_F(AbruptDisconnect, ResetWhileFramesAreBeingWritten) {
  for (int round = 0; round < 5; ++round) {
    RawSocket socket(server_.port());
    flatbuffers::FlatBufferBuilder hello = hello_message();
    ASSERT_TRUE(socket.send(hello));
    for (int i = 0; i < 20; ++i) {
      flatbuffers::FlatBufferBuilder subscribe = subscribe_walk(std::uint32_t(2 + i));
      ASSERT_TRUE(socket.send(subscribe)) << server_.log().all();
    }
    // Read into the middle of the frame stream (not on a message boundary), then vanish.
    const std::vector<std::uint8_t> some =
        socket.receive_exactly(20000 + 777 * std::size_t(round), 3s);
    ASSERT_GT(some.size(), 10000u);
    socket.reset();
  }
  expect_server_unharmed();
}

TEST_F(AbruptDisconnect, ResetWhileATickIsStillSendingTheConnectionsFrames) {
  // 600 subscriptions on one connection span several of a tick's chunks, each flushed as soon as
  // it is encoded. The reset comes the moment a tick's first bytes arrive, while the server is
  // still encoding the later chunks: the write that meets it closes the connection, and the
  // server must then skip the ended subscriptions instead of reading them (ASan checks that).
  constexpr int kSubscriptions = 600;
  for (int round = 0; round < 4; ++round) {
    RawSocket socket(server_.port());
    flatbuffers::FlatBufferBuilder hello = hello_message();
    ASSERT_TRUE(socket.send(hello));
    for (int i = 0; i < kSubscriptions; ++i) {
      flatbuffers::FlatBufferBuilder subscribe = subscribe_walk(std::uint32_t(2 + i));
      ASSERT_TRUE(socket.send(subscribe)) << server_.log().all();
    }
    // Read until the stream pauses between two ticks (or give up waiting for a pause).
    const auto deadline = std::chrono::steady_clock::now() + 3s;
    while (std::chrono::steady_clock::now() < deadline &&
           !socket.receive_exactly(std::size_t(1) << 20, 4ms).empty()) {
    }
    ASSERT_EQ(socket.receive_exactly(1, 3s).size(), 1u) << "no frames after the pause";
    socket.reset();
  }
  expect_server_unharmed();
}

TEST_F(AbruptDisconnect, ManyConnectionsThatVanishAtOnce) {
  for (int i = 0; i < 40; ++i) {
    RawSocket socket(server_.port());
    if (i % 2 == 0) {
      flatbuffers::FlatBufferBuilder hello = hello_message();
      socket.send(hello);
    }
    if (i % 4 == 0) socket.reset();
  }
  expect_server_unharmed();
}

}  // namespace
}  // namespace inbetween::testing
