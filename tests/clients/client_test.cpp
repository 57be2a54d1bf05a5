// The C++ client library: addresses, timeouts and refusals, a stream that survives timeouts, and
// how it treats what a server sends (unknown messages, fatal errors, floods of frames). Fake
// servers scripted here play the misbehaving peers; the real server plays itself.
#include "inbetween/client/client.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <functional>
#include <thread>

#include "server/server_test_support.h"
#include "support/loopback_listener.h"

namespace inbetween::testing {
namespace {

// A listening socket on an ephemeral loopback port; script(fd) runs on its own thread with the
// first accepted connection (never accepting when script is empty).
class FakeServer {
 public:
  explicit FakeServer(std::function<void(int fd)> script = {}) {
    const LoopbackListener listener = listen_on_loopback();
    listen_fd_ = listener.fd;
    port_ = listener.port;
    if (script) {
      thread_ = std::thread([this, script] {
        pollfd p{listen_fd_, POLLIN, 0};
        if (::poll(&p, 1, 5000) <= 0) return;
        const int fd = ::accept(listen_fd_, nullptr, nullptr);
        if (fd < 0) return;
        script(fd);
        ::close(fd);
      });
    }
  }
  ~FakeServer() {
    if (thread_.joinable()) thread_.join();
    ::close(listen_fd_);
  }
  std::uint16_t port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

 private:
  int listen_fd_ = -1;
  std::uint16_t port_ = 0;
  std::thread thread_;
};

void write_all(int fd, std::span<const std::uint8_t> bytes) {
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return;
    sent += std::size_t(n);
  }
}

// Reads one size-prefixed message from fd (blocking, bounded by a poll deadline).
std::vector<std::uint8_t> read_message(int fd) {
  auto read_exactly = [fd](std::size_t n) {
    std::vector<std::uint8_t> out(n);
    std::size_t got = 0;
    while (got < n) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 3000) <= 0) return std::vector<std::uint8_t>();
      const ssize_t r = ::recv(fd, out.data() + got, n - got, 0);
      if (r <= 0) return std::vector<std::uint8_t>();
      got += std::size_t(r);
    }
    return out;
  };
  std::vector<std::uint8_t> message = read_exactly(4);
  if (message.size() < 4) return {};
  std::uint32_t size = 0;
  std::memcpy(&size, message.data(), 4);
  const std::vector<std::uint8_t> body = read_exactly(size);
  message.insert(message.end(), body.begin(), body.end());
  return message;
}

void send_welcome(int fd, std::uint32_t rid) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(
      b, rid, protocol::CreateWelcome(b, 1, 1, b.CreateString("fake"), b.CreateString("0"), 60.0));
  write_all(fd, b.GetBufferSpan());
}

client::ClientOptions quick(std::chrono::milliseconds timeout = 1000ms) {
  client::ClientOptions options;
  options.connect_timeout = timeout;
  options.request_timeout = timeout;
  return options;
}

TEST(HostPort, ParsesAddressesAndRefusesNonsense) {
  Result<client::HostPort> v4 = client::parse_host_port("127.0.0.1:7450");
  ASSERT_TRUE(v4.ok());
  EXPECT_EQ(v4->host, "127.0.0.1");
  EXPECT_EQ(v4->port, 7450);
  Result<client::HostPort> v6 = client::parse_host_port("[::1]:80");
  ASSERT_TRUE(v6.ok());
  EXPECT_EQ(v6->host, "::1");
  EXPECT_EQ(v6->port, 80);
  Result<client::HostPort> name = client::parse_host_port("localhost:1");
  ASSERT_TRUE(name.ok());
  EXPECT_EQ(name->host, "localhost");
  for (const char* bad :
       {"", "7450", "host:", ":7450", "host:0", "host:65536", "host:12ab", "::1:7450"}) {
    EXPECT_FALSE(client::parse_host_port(bad).ok()) << bad;
  }
}

TEST(Connect, ARefusedPortSaysSo) {
  std::uint16_t port = 0;
  {
    FakeServer closed;
    port = closed.port();
  }  // bound, then closed: nothing listens there
  Result<client::Client> c = client::Client::connect("127.0.0.1:" + std::to_string(port), quick());
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("cannot connect to 127.0.0.1:" + std::to_string(port)),
            std::string::npos)
      << c.error().message;
}

TEST(Connect, ASilentPeerTimesOutInTheHandshake) {
  FakeServer silent;  // listens (the kernel completes the TCP handshake) but never answers
  const auto started = std::chrono::steady_clock::now();
  Result<client::Client> c = client::Client::connect(silent.address(), quick(200ms));
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("no Welcome within 200 ms"), std::string::npos)
      << c.error().message;
  EXPECT_LT(std::chrono::steady_clock::now() - started, 3s);
}

TEST(Connect, APeerThatIsNotAnInbetweenServerIsRefused) {
  FakeServer http([](int fd) {
    (void)read_message(fd);
    const std::string reply = "HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n";
    write_all(fd, std::span(reinterpret_cast<const std::uint8_t*>(reply.data()), reply.size()));
    std::this_thread::sleep_for(300ms);
  });
  client::ClientOptions options = quick();
  options.max_message_bytes = 1 << 20;
  Result<client::Client> c = client::Client::connect(http.address(), options);
  ASSERT_FALSE(c.ok());
  // Not "a message of 1347703880 bytes": "HTTP" is text, and the error says what came.
  EXPECT_NE(c.error().message.find("the peer at " + http.address() +
                                   " answered with text, not the Inbetween protocol: "
                                   "'HTTP/1.1 400 Bad Request…' (is this an HTTP server?)"),
            std::string::npos)
      << c.error().message;
  EXPECT_EQ(c.error().message.find("more than the limit"), std::string::npos) << c.error().message;
}

TEST(Connect, APeerThatGreetsWithTextIsNamedEvenWithAHugeLimit) {
  // An SSH server speaks first; with a limit above what four printable bytes announce, the size
  // check alone would wait for half a gigabyte.
  FakeServer ssh([](int fd) {
    const std::string greeting = "SSH-2.0-OpenSSH_9.2p1 Debian-2\r\n";
    write_all(fd,
              std::span(reinterpret_cast<const std::uint8_t*>(greeting.data()), greeting.size()));
    std::this_thread::sleep_for(300ms);
  });
  client::ClientOptions options = quick();
  options.max_message_bytes = 0xffffffffu;
  Result<client::Client> c = client::Client::connect(ssh.address(), options);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("answered with text, not the Inbetween protocol: "
                                   "'SSH-2.0-OpenSSH_9.2p1 Debian-2' (is this an SSH server?)"),
            std::string::npos)
      << c.error().message;

  // A web server that answers a binary request with a page (Python's http.server does).
  FakeServer web([](int fd) {
    (void)read_message(fd);
    const std::string page = "<!DOCTYPE HTML>\n<html lang=\"en\">\n";
    write_all(fd, std::span(reinterpret_cast<const std::uint8_t*>(page.data()), page.size()));
  });
  Result<client::Client> w = client::Client::connect(web.address(), quick());
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.error().message.find("answered with text, not the Inbetween protocol: "
                                   "'<!DOCTYPE HTML>…' (is this a web server?)"),
            std::string::npos)
      << w.error().message;

  // Three bytes and a hang-up: too short for a size prefix, and still text.
  FakeServer terse([](int fd) {
    (void)read_message(fd);
    write_all(fd, std::span(reinterpret_cast<const std::uint8_t*>("OK\n"), 3));
  });
  Result<client::Client> t = client::Client::connect(terse.address(), quick());
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.error().message.find("answered with text, not the Inbetween protocol: 'OK'"),
            std::string::npos)
      << t.error().message;
}

TEST(MessageStream, AReceiveThatTimesOutLosesNothing) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, 77, protocol::CreatePing(b, 123456));
  const std::vector<std::uint8_t> message(b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize());
  std::atomic<bool> first_half_sent = false, go_on = false;
  FakeServer halves([&](int fd) {
    write_all(fd, std::span(message).first(6));
    first_half_sent = true;
    while (!go_on) std::this_thread::sleep_for(1ms);
    write_all(fd, std::span(message).subspan(6));
    std::this_thread::sleep_for(300ms);
  });
  Result<client::MessageStream> stream =
      client::MessageStream::connect({"127.0.0.1", halves.port()}, 1s);
  ASSERT_TRUE(stream.ok());
  while (!first_half_sent) std::this_thread::sleep_for(1ms);
  Result<std::optional<client::ReceivedMessage>> nothing = stream->receive(50ms);
  ASSERT_TRUE(nothing.ok());
  EXPECT_FALSE(nothing->has_value());  // half a message: nothing yet, and no error
  go_on = true;
  Result<std::optional<client::ReceivedMessage>> whole = stream->receive(2s);
  ASSERT_TRUE(whole.ok()) << whole.error().message;
  ASSERT_TRUE(whole->has_value());
  EXPECT_EQ((*whole)->request_id(), 77u);
  EXPECT_EQ((*whole)->envelope().message_as_Ping()->client_time_ns(), 123456);
  EXPECT_EQ(std::vector<std::uint8_t>((*whole)->bytes().begin(), (*whole)->bytes().end()), message);
}

TEST(Client, IgnoresMessageTypesFromANewerServer) {
  FakeServer newer([](int fd) {
    const std::vector<std::uint8_t> hello = read_message(fd);
    send_welcome(fd, protocol::GetSizePrefixedEnvelope(hello.data())->request_id());
    const std::vector<std::uint8_t> list = read_message(fd);
    // A message type this client does not know, then the answer.
    flatbuffers::FlatBufferBuilder future;
    const auto table = protocol::CreatePing(future, 1);
    protocol::FinishSizePrefixedEnvelopeBuffer(
        future,
        protocol::CreateEnvelope(future, 0, static_cast<protocol::Message>(99), table.Union()));
    write_all(fd, future.GetBufferSpan());
    flatbuffers::FlatBufferBuilder reply;
    std::vector<flatbuffers::Offset<protocol::ClipInfo>> clips = {
        protocol::CreateClipInfo(reply, reply.CreateString("X/y"), 1.5f, 3)};
    protocol::finish_envelope(reply, protocol::GetSizePrefixedEnvelope(list.data())->request_id(),
                              protocol::CreateClipList(reply, reply.CreateVector(clips)));
    write_all(fd, reply.GetBufferSpan());
    std::this_thread::sleep_for(200ms);
  });
  Result<client::Client> c = client::Client::connect(newer.address(), quick());
  ASSERT_TRUE(c.ok()) << c.error().message;
  EXPECT_EQ(c->server().name, "fake");
  Result<std::vector<client::ClipInfo>> clips = c->list_clips();
  ASSERT_TRUE(clips.ok()) << clips.error().message;
  ASSERT_EQ(clips->size(), 1u);
  EXPECT_EQ((*clips)[0].name, "X/y");
  EXPECT_EQ((*clips)[0].duration_s, 1.5);
  EXPECT_EQ((*clips)[0].joint_count, 3u);
}

TEST(Client, AFatalErrorDuringARequestFailsItWithTheReason) {
  FakeServer closing([](int fd) {
    const std::vector<std::uint8_t> hello = read_message(fd);
    send_welcome(fd, protocol::GetSizePrefixedEnvelope(hello.data())->request_id());
    (void)read_message(fd);
    flatbuffers::FlatBufferBuilder b;
    protocol::finish_envelope(
        b, 0,
        protocol::CreateError(b, protocol::ErrorCode::ShuttingDown,
                              b.CreateString("the server is shutting down"), 0, true));
    write_all(fd, b.GetBufferSpan());
    std::this_thread::sleep_for(200ms);
  });
  Result<client::Client> c = client::Client::connect(closing.address(), quick());
  ASSERT_TRUE(c.ok());
  Result<std::vector<client::ClipInfo>> clips = c->list_clips();
  ASSERT_FALSE(clips.ok());
  EXPECT_NE(clips.error().message.find("ShuttingDown: the server is shutting down"),
            std::string::npos)
      << clips.error().message;
  EXPECT_FALSE(c->is_open());
}

TEST(Client, AWelcomeOfAnotherMajorVersionIsRefused) {
  FakeServer future([](int fd) {
    const std::vector<std::uint8_t> hello = read_message(fd);
    flatbuffers::FlatBufferBuilder b;
    protocol::finish_envelope(b, protocol::GetSizePrefixedEnvelope(hello.data())->request_id(),
                              protocol::CreateWelcome(b, 2, 0));
    write_all(fd, b.GetBufferSpan());
    std::this_thread::sleep_for(200ms);
  });
  Result<client::Client> c = client::Client::connect(future.address(), quick());
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("speaks protocol 2.0"), std::string::npos) << c.error().message;
}

TEST(Client, FramesQueuedDuringARequestAreBoundedAndNoneFollowUnsubscribe) {
  TestServer server(library_of({make_test_asset("Rig")}));
  client::ClientOptions options = quick(3s);
  options.max_buffered_events = 5;
  Result<client::Client> c = client::Client::connect(server.address(), options);
  ASSERT_TRUE(c.ok());
  client::SubscribeOptions subscribe;
  subscribe.clip = "Rig/move";
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = c->subscribe(subscribe);
  ASSERT_TRUE(sub.ok());
  // 30 ticks' worth of frames pile up in the socket; the ping's wait reads them all.
  std::this_thread::sleep_for(300ms);
  ASSERT_TRUE(c->ping().ok());
  EXPECT_GT(c->frames_discarded(), 10u);
  ASSERT_TRUE(c->unsubscribe((*sub)->id).ok());
  Result<std::optional<client::Event>> event = c->next_event(200ms);
  ASSERT_TRUE(event.ok());
  EXPECT_FALSE(event->has_value()) << "an event after unsubscribe";
}

}  // namespace
}  // namespace inbetween::testing
