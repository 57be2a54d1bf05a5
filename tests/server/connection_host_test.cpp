// The seam between a connection and the server: a Connection driven against a fake
// ConnectionHost over a real loopback socket pair, with no server, library or tick behind it.
// What the client sends must reach the host's verbs with the right owner and peer, and what the
// host encodes (or refuses) must reach the socket as it is; closing must leave every subscription
// the host let the connection join.
#include <gtest/gtest.h>

#include <asio.hpp>
#include <future>
#include <map>
#include <mutex>

#include "inbetween/protocol/pose_codec.h"
#include "server/raw_session.h"
#include "server/server_test_support.h"
#include "server_impl.h"

namespace inbetween::testing {
namespace {

using protocol::ErrorCode;
using server::ConnectionHost;
using server::Message;
using server::Refusal;
using server::Subscription;
using server::SubscriptionOwner;
using server::SubscriptionRef;

// What the fake's replies carry, so that a test can tell them from anything the connection could
// have made up itself.
constexpr double kFakeTickHz = 12.5;
constexpr std::uint64_t kFakeSubscribedTick = 4242;
constexpr std::uint64_t kFakePongTick = 777;
constexpr const char* kRefusedClip = "refuse-me";

Message copy_of(const flatbuffers::FlatBufferBuilder& b) {
  return server::message_copy(b.GetBufferSpan());
}

// Records every call; joins any clip but kRefusedClip, which it refuses as over budget. The
// connection calls it on the I/O thread, the test reads it on its own: hence the lock.
class FakeHost final : public ConnectionHost {
 public:
  struct Join {
    SubscriptionOwner owner;
    std::string clip;
    SubscriptionRef ref;
  };

  FakeHost() : config_(test_config()), log_(capture_.logger()) { config_.tick_hz = kFakeTickHz; }

  const server::ServerConfig& server_config() const override { return config_; }
  spdlog::logger& logger() override { return *log_; }
  flatbuffers::FlatBufferBuilder& reply_scratch() override { return builder_; }

  void connected(const std::string& peer_address) override {
    std::lock_guard lock(mutex_);
    connected_.push_back(peer_address);
  }
  void disconnected(const std::string& peer_address) override {
    std::lock_guard lock(mutex_);
    disconnected_.push_back(peer_address);
  }

  std::optional<Refusal> join(const protocol::Subscribe& request, const SubscriptionOwner& owner,
                              SubscriptionRef& ref) override {
    std::lock_guard lock(mutex_);
    const std::string clip = request.clip() ? request.clip()->str() : std::string();
    if (clip == kRefusedClip) return Refusal{ErrorCode::OverBudget, "the fake's budget is spent"};
    Subscription sub;
    sub.connection = owner.connection;
    sub.id = owner.subscription_id;
    auto library_clip = std::make_shared<server::LibraryClip>();
    library_clip->name = "fake:" + clip;
    sub.clip = std::move(library_clip);
    ref = table_.add(std::move(sub));
    joins_.push_back({owner, clip, ref});
    return std::nullopt;
  }
  Subscription* subscription(SubscriptionRef ref) override {
    std::lock_guard lock(mutex_);
    return table_.find(ref);
  }
  void leave(const std::string& peer_address, SubscriptionRef ref) override {
    std::lock_guard lock(mutex_);
    EXPECT_EQ(peer_address, "127.0.0.1");
    EXPECT_TRUE(table_.remove(ref)) << "left a subscription it does not hold";
    leaves_.push_back(ref);
  }
  std::optional<Refusal> change(Subscription& sub,
                                const protocol::ChangePlayback& change) override {
    std::lock_guard lock(mutex_);
    playback_changes_.push_back(sub.id);
    if (change.rate() && *change.rate() < 0) return Refusal{ErrorCode::BadRate, "fake: no reverse"};
    return std::nullopt;
  }
  std::optional<Refusal> change(const std::string&, Subscription&,
                                const protocol::ChangeComposition&) override {
    return Refusal{ErrorCode::BadComposition, "the fake plays no compositions"};
  }
  Status renew(const std::string&, Subscription&) override { return {}; }

  Message welcome(std::uint32_t rid) override {
    flatbuffers::FlatBufferBuilder& b = builder_;
    b.Clear();
    protocol::finish_envelope(
        b, rid,
        protocol::CreateWelcome(b, protocol::kProtocolMajor, protocol::kProtocolMinor,
                                b.CreateString("fake-host"), b.CreateString("0"), kFakeTickHz));
    return copy_of(b);
  }
  Message subscribed(const Subscription& sub, protocol::SubscribedReason reason,
                     std::uint32_t rid) override {
    protocol::SubscribedContent content;
    content.subscription_id = sub.id;
    content.reason = reason;
    content.clip = sub.clip->name;
    content.tick = kFakeSubscribedTick;
    builder_.Clear();
    protocol::encode_subscribed(builder_, rid, content);
    return copy_of(builder_);
  }
  Message playback_changed(const Subscription& sub, std::uint32_t rid) override {
    builder_.Clear();
    protocol::finish_envelope(builder_, rid,
                              protocol::CreatePlaybackChanged(builder_, sub.id, 99, 1.5, 2.0f));
    return copy_of(builder_);
  }
  Message composition_changed(const Subscription&, std::uint32_t) override {
    ADD_FAILURE() << "the fake refuses every ChangeComposition";
    return Message();
  }
  Message clip_list(std::uint32_t rid) override {
    builder_.Clear();
    protocol::finish_envelope(builder_, rid, protocol::CreateClipList(builder_));
    return copy_of(builder_);
  }
  Message pong(std::uint32_t rid, std::int64_t client_time_ns) override {
    builder_.Clear();
    protocol::finish_envelope(builder_, rid,
                              protocol::CreatePong(builder_, client_time_ns, 0, kFakePongTick));
    return copy_of(builder_);
  }

  void count(Counter counter, std::uint64_t n) override {
    std::lock_guard lock(mutex_);
    counts_[counter] += n;
  }
  void count_error(ErrorCode code) override {
    std::lock_guard lock(mutex_);
    errors_.push_back(code);
  }

  // Copies, read on the test's thread.
  std::vector<Join> joins() const { return locked(joins_); }
  std::vector<SubscriptionRef> leaves() const { return locked(leaves_); }
  std::vector<std::string> connected_peers() const { return locked(connected_); }
  std::vector<std::string> disconnected_peers() const { return locked(disconnected_); }
  std::vector<std::uint32_t> playback_changes() const { return locked(playback_changes_); }
  std::vector<ErrorCode> errors() const { return locked(errors_); }
  std::uint64_t counted(Counter counter) const {
    std::lock_guard lock(mutex_);
    const auto it = counts_.find(counter);
    return it == counts_.end() ? 0 : it->second;
  }
  std::size_t held() const {
    std::lock_guard lock(mutex_);
    return table_.size();
  }

  // Waits (at most 3 s) until pred(*this) holds.
  template <class Pred>
  bool wait_for(Pred pred) const {
    const auto deadline = std::chrono::steady_clock::now() + 3s;
    while (std::chrono::steady_clock::now() < deadline) {
      if (pred(*this)) return true;
      std::this_thread::sleep_for(5ms);
    }
    return pred(*this);
  }

 private:
  template <class T>
  T locked(const T& value) const {
    std::lock_guard lock(mutex_);
    return value;
  }

  LogCapture capture_;
  server::ServerConfig config_;
  std::shared_ptr<spdlog::logger> log_;
  flatbuffers::FlatBufferBuilder builder_;
  mutable std::mutex mutex_;
  server::SubscriptionTable table_;
  std::vector<Join> joins_;
  std::vector<SubscriptionRef> leaves_;
  std::vector<std::string> connected_;
  std::vector<std::string> disconnected_;
  std::vector<std::uint32_t> playback_changes_;
  std::vector<ErrorCode> errors_;
  std::map<Counter, std::uint64_t> counts_;
};

constexpr std::uint64_t kConnectionId = 7;

// One Connection (id kConnectionId) on its own I/O thread, its client a blocking RawSocket.
class ConnectionHostTest : public ::testing::Test {
 protected:
  void SetUp() override {
    asio::ip::tcp::acceptor acceptor(
        io_, asio::ip::tcp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
    client_ = std::make_unique<RawSocket>(acceptor.local_endpoint().port());
    ASSERT_TRUE(client_->connected());
    // The client's connect has completed, so the connection waits in the backlog: no blocking.
    connection_ = std::make_shared<server::Connection>(host_, acceptor.accept(), kConnectionId);
    connection_->start();
    io_thread_ = std::thread([this] {
      io_.run();
      io_done_.set_value();
    });
  }

  void TearDown() override {
    if (!io_thread_.joinable()) return;
    asio::post(io_, [c = connection_] { c->close(spdlog::level::debug, "the test ends"); });
    // A closed connection leaves no work: the I/O thread ends by itself, or is stopped.
    if (io_done_.get_future().wait_for(3s) != std::future_status::ready) {
      ADD_FAILURE() << "the connection's coroutines did not end after close()";
      io_.stop();
    }
    io_thread_.join();
  }

  // Runs fn on the I/O thread and waits for it.
  template <class Fn>
  void on_io_thread(Fn fn) {
    auto done = std::make_shared<std::promise<void>>();
    std::future<void> finished = done->get_future();
    asio::post(io_, [fn, done] {
      fn();
      done->set_value();
    });
    ASSERT_EQ(finished.wait_for(3s), std::future_status::ready);
  }

  void say_hello() {
    ASSERT_TRUE(client_->send(hello_message()));
    const std::vector<std::uint8_t> welcome = client_->receive_message();
    const protocol::Envelope* e = welcome.empty() ? nullptr : envelope_of(welcome);
    ASSERT_TRUE(e && e->message_type() == protocol::Message::Welcome);
  }

  // Sends a Subscribe and returns the reply, which must be the host's Subscribed; or null.
  const protocol::Subscribed* subscribe(std::uint32_t rid, const char* clip,
                                        std::vector<std::uint8_t>& reply) {
    EXPECT_TRUE(client_->send(subscribe_request(rid, clip)));
    reply = client_->receive_message();
    const protocol::Envelope* e = reply.empty() ? nullptr : envelope_of(reply);
    if (!e || e->message_type() != protocol::Message::Subscribed) return nullptr;
    EXPECT_EQ(e->request_id(), rid);
    return e->message_as_Subscribed();
  }

  // After the connection ended: it left each of joins exactly once, held nothing, and its
  // address was disconnected.
  void expect_every_join_left_once(const std::vector<FakeHost::Join>& joins) {
    const std::vector<SubscriptionRef> leaves = host_.leaves();
    ASSERT_EQ(leaves.size(), joins.size());
    for (const FakeHost::Join& join : joins) {
      EXPECT_EQ(std::count(leaves.begin(), leaves.end(), join.ref), 1) << join.clip;
    }
    EXPECT_EQ(host_.held(), 0u);
    EXPECT_EQ(host_.disconnected_peers(), std::vector<std::string>{"127.0.0.1"});
  }

  FakeHost host_;
  asio::io_context io_{1};
  std::shared_ptr<server::Connection> connection_;
  std::unique_ptr<RawSocket> client_;
  std::promise<void> io_done_;
  std::thread io_thread_;
};

TEST_F(ConnectionHostTest, AHelloGetsTheWelcomeTheHostEncodes) {
  EXPECT_TRUE(host_.wait_for([](const FakeHost& h) { return !h.connected_peers().empty(); }));
  EXPECT_EQ(host_.connected_peers(), std::vector<std::string>{"127.0.0.1"});
  // Before the Hello the connection refuses on its own: the host is not asked to join anything.
  std::optional<ErrorReply> early = as_error([&] {
    EXPECT_TRUE(client_->send(subscribe_request(3, "Rig/move")));
    return client_->receive_message();
  }());
  ASSERT_TRUE(early);
  EXPECT_EQ(early->code, ErrorCode::HandshakeRequired);
  EXPECT_EQ(early->request_id, 3u);
  EXPECT_TRUE(host_.joins().empty());

  ASSERT_TRUE(client_->send(hello_message(protocol::kProtocolMajor, protocol::kProtocolMinor, 9)));
  const std::vector<std::uint8_t> reply = client_->receive_message();
  const protocol::Envelope* e = reply.empty() ? nullptr : envelope_of(reply);
  ASSERT_TRUE(e && e->message_type() == protocol::Message::Welcome);
  EXPECT_EQ(e->request_id(), 9u);
  const protocol::Welcome* welcome = e->message_as_Welcome();
  ASSERT_TRUE(welcome->server_name());
  EXPECT_EQ(welcome->server_name()->str(), "fake-host");
  EXPECT_EQ(welcome->tick_hz(), kFakeTickHz);
  // The one error counted is the HandshakeRequired.
  EXPECT_EQ(host_.errors(), std::vector<ErrorCode>{ErrorCode::HandshakeRequired});
}

TEST_F(ConnectionHostTest, ASubscribeGoesToJoinAndTheHostsSubscribedReachesTheSocket) {
  say_hello();
  std::vector<std::uint8_t> first_reply;
  const protocol::Subscribed* first = subscribe(5, "Rig/move", first_reply);
  ASSERT_NE(first, nullptr);
  EXPECT_EQ(first->subscription_id(), 1u);
  ASSERT_TRUE(first->clip());
  EXPECT_EQ(first->clip()->str(), "fake:Rig/move");
  EXPECT_EQ(first->tick(), kFakeSubscribedTick);
  EXPECT_EQ(first->reason(), protocol::SubscribedReason::Subscribed);

  std::vector<std::uint8_t> second_reply;
  const protocol::Subscribed* second = subscribe(6, "Rig/still", second_reply);
  ASSERT_NE(second, nullptr);
  EXPECT_EQ(second->subscription_id(), 2u);

  const std::vector<FakeHost::Join> joins = host_.joins();
  ASSERT_EQ(joins.size(), 2u);
  EXPECT_EQ(joins[0].clip, "Rig/move");
  EXPECT_EQ(joins[0].owner.connection, kConnectionId);
  EXPECT_EQ(joins[0].owner.subscription_id, 1u);
  EXPECT_EQ(joins[0].owner.peer_address, "127.0.0.1");
  EXPECT_EQ(joins[0].owner.held, 0u);
  EXPECT_EQ(joins[1].owner.subscription_id, 2u);
  EXPECT_EQ(joins[1].owner.held, 1u);
  EXPECT_EQ(host_.held(), 2u);

  // A ChangePlayback goes to the host's change(); its PlaybackChanged is the answer.
  flatbuffers::FlatBufferBuilder change;
  protocol::finish_envelope(change, 8, protocol::CreateChangePlayback(change, 2, true));
  ASSERT_TRUE(client_->send(change));
  const std::vector<std::uint8_t> changed = client_->receive_message();
  const protocol::Envelope* e = changed.empty() ? nullptr : envelope_of(changed);
  ASSERT_TRUE(e && e->message_type() == protocol::Message::PlaybackChanged);
  EXPECT_EQ(e->request_id(), 8u);
  EXPECT_EQ(e->message_as_PlaybackChanged()->subscription_id(), 2u);
  EXPECT_EQ(e->message_as_PlaybackChanged()->tick(), 99u);
  EXPECT_EQ(host_.playback_changes(), std::vector<std::uint32_t>{2});
  EXPECT_TRUE(host_.errors().empty());
}

TEST_F(ConnectionHostTest, ARefusalFromTheHostBecomesTheErrorWithItsCodeAndMessage) {
  say_hello();
  ASSERT_TRUE(client_->send(subscribe_request(12, kRefusedClip)));
  const std::optional<ErrorReply> error = as_error(client_->receive_message());
  ASSERT_TRUE(error);
  EXPECT_EQ(error->code, ErrorCode::OverBudget);
  EXPECT_EQ(error->message, "the fake's budget is spent");
  EXPECT_EQ(error->request_id, 12u);
  EXPECT_FALSE(error->fatal);
  EXPECT_EQ(host_.errors(), std::vector<ErrorCode>{ErrorCode::OverBudget});
  EXPECT_EQ(host_.held(), 0u);

  // A refused change, too: the Error names the subscription; nothing else answers it.
  std::vector<std::uint8_t> reply;
  ASSERT_NE(subscribe(13, "Rig/move", reply), nullptr);
  flatbuffers::FlatBufferBuilder change;
  protocol::finish_envelope(
      change, 14,
      protocol::CreateChangePlayback(change, 1, flatbuffers::nullopt, flatbuffers::nullopt, -1.0f));
  ASSERT_TRUE(client_->send(change));
  const std::optional<ErrorReply> refused = as_error(client_->receive_message());
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->code, ErrorCode::BadRate);
  EXPECT_EQ(refused->message, "fake: no reverse");
  EXPECT_EQ(refused->request_id, 14u);

  // A subscription the connection does not hold is refused without asking the host.
  flatbuffers::FlatBufferBuilder unknown;
  protocol::finish_envelope(unknown, 15, protocol::CreateChangePlayback(unknown, 41, true));
  ASSERT_TRUE(client_->send(unknown));
  const std::optional<ErrorReply> not_held = as_error(client_->receive_message());
  ASSERT_TRUE(not_held);
  EXPECT_EQ(not_held->code, ErrorCode::UnknownSubscription);
  EXPECT_EQ(host_.playback_changes(), std::vector<std::uint32_t>{1});

  // The connection stays usable: a Ping gets the host's Pong, with the client's time echoed.
  flatbuffers::FlatBufferBuilder ping;
  protocol::finish_envelope(ping, 16, protocol::CreatePing(ping, 123456789));
  ASSERT_TRUE(client_->send(ping));
  const std::vector<std::uint8_t> pong = client_->receive_message();
  const protocol::Envelope* e = pong.empty() ? nullptr : envelope_of(pong);
  ASSERT_TRUE(e && e->message_type() == protocol::Message::Pong);
  EXPECT_EQ(e->request_id(), 16u);
  EXPECT_EQ(e->message_as_Pong()->client_time_ns(), 123456789);
  EXPECT_EQ(e->message_as_Pong()->tick(), kFakePongTick);
  EXPECT_EQ(host_.errors(), (std::vector<ErrorCode>{ErrorCode::OverBudget, ErrorCode::BadRate,
                                                    ErrorCode::UnknownSubscription}));
}

TEST_F(ConnectionHostTest, EveryByteTheClientReadIsCountedAsSent) {
  std::size_t received = 0;
  ASSERT_TRUE(client_->send(hello_message()));
  received += client_->receive_message().size();
  std::vector<std::uint8_t> reply;
  ASSERT_NE(subscribe(2, "Rig/move", reply), nullptr);
  received += reply.size();
  ASSERT_TRUE(client_->send(subscribe_request(3, kRefusedClip)));
  received += client_->receive_message().size();
  ASSERT_GT(received, 0u);
  // advance() counts after the write returns, which may be just after the client has read.
  EXPECT_TRUE(host_.wait_for([&](const FakeHost& h) {
    return h.counted(ConnectionHost::Counter::kBytesSent) == received;
  })) << host_.counted(ConnectionHost::Counter::kBytesSent)
      << " counted, " << received << " read";
  EXPECT_EQ(host_.counted(ConnectionHost::Counter::kFramesSent), 0u);
}

TEST_F(ConnectionHostTest, AClientThatHangsUpLeavesEveryJoinedSubscription) {
  say_hello();
  std::vector<std::uint8_t> reply;
  ASSERT_NE(subscribe(2, "Rig/move", reply), nullptr);
  ASSERT_NE(subscribe(3, "Rig/still", reply), nullptr);
  ASSERT_EQ(subscribe(4, kRefusedClip, reply), nullptr);
  ASSERT_NE(subscribe(5, "Rig/move", reply), nullptr);
  // An Unsubscribe leaves one at once, answered by the connection itself.
  flatbuffers::FlatBufferBuilder unsubscribe;
  protocol::finish_envelope(unsubscribe, 6, protocol::CreateUnsubscribe(unsubscribe, 2));
  ASSERT_TRUE(client_->send(unsubscribe));
  const std::vector<std::uint8_t> unsubscribed = client_->receive_message();
  const protocol::Envelope* e = unsubscribed.empty() ? nullptr : envelope_of(unsubscribed);
  ASSERT_TRUE(e && e->message_type() == protocol::Message::Unsubscribed);
  EXPECT_EQ(e->message_as_Unsubscribed()->subscription_id(), 2u);
  const std::vector<FakeHost::Join> joins = host_.joins();
  ASSERT_EQ(joins.size(), 3u);
  EXPECT_EQ(host_.leaves(), std::vector<SubscriptionRef>{joins[1].ref});

  client_.reset();  // the client closes its end
  ASSERT_TRUE(host_.wait_for([](const FakeHost& h) { return !h.disconnected_peers().empty(); }));
  expect_every_join_left_once(joins);
}

TEST_F(ConnectionHostTest, CloseLeavesEveryJoinedSubscriptionOnceAndClosesTheSocket) {
  say_hello();
  std::vector<std::uint8_t> reply;
  ASSERT_NE(subscribe(2, "Rig/move", reply), nullptr);
  ASSERT_NE(subscribe(3, "Rig/still", reply), nullptr);
  on_io_thread([this] {
    connection_->close(spdlog::level::info, "closed by the test");
    connection_->close(spdlog::level::info, "closed again: nothing more to leave");
  });
  EXPECT_TRUE(connection_->closed());
  EXPECT_TRUE(client_->closed_by_peer());
  const std::vector<FakeHost::Join> joins = host_.joins();
  ASSERT_EQ(joins.size(), 2u);
  expect_every_join_left_once(joins);
}

}  // namespace
}  // namespace inbetween::testing
