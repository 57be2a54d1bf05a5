// A client connection: one reader and one writer coroutine on the I/O thread. The reader reads a
// size prefix, refuses it against the maximum before reading the body, verifies the buffer and
// dispatches it; the writer drains the bounded outbox with gathered writes, so a slow client
// never blocks a producer and never makes the server buffer more than one frame per
// subscription. The tick also writes directly (flush()) while the writer is parked, never
// waiting: what the socket does not take at once is the writer's. A connection reaches the
// server only through ConnectionHost; Server::Impl's side of each request (join, change, renew,
// the replies that carry its state) is defined here too, beside the handler that calls it.
#include <algorithm>
#include <cassert>
#include <array>
#include <cmath>
#include <set>
#include <utility>

#include "inbetween/log_escape.h"
#include "inbetween/protocol/pose_codec.h"
#include "server_impl.h"

namespace inbetween::server {

namespace {

using protocol::ErrorCode;

constexpr float kMaxRate = 1000.0f;
// The slowest send rate a subscription may ask for: a frame every 1,000 s.
constexpr double kMinSendHz = 1e-3;
// A client name is for logs only: printable ASCII, at most this long.
constexpr std::size_t kMaxClientName = 64;

std::string printable(std::string_view text, std::size_t limit) {
  std::string out;
  for (char c : text.substr(0, limit)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return out;
}

// The WebSocket Close code that goes with a fatal protocol error.
websocket::CloseCode close_code_for(ErrorCode code) {
  switch (code) {
    case ErrorCode::MessageTooLarge:
      return websocket::CloseCode::kMessageTooBig;
    case ErrorCode::ShuttingDown:
      return websocket::CloseCode::kGoingAway;
    case ErrorCode::MalformedMessage:
      return websocket::CloseCode::kInvalidPayload;
    default:
      return websocket::CloseCode::kPolicyViolation;
  }
}

std::string describe(const std::error_code& ec) {
  if (ec == asio::error::eof) return "client closed the connection";
  if (ec == asio::error::connection_reset) return "connection reset by the client";
  if (ec == asio::error::broken_pipe) return "client went away (broken pipe)";
  return ec.message();
}

// Replies are built in the server's shared reply builder, so each is copied out of it.
Message copy_of(const flatbuffers::FlatBufferBuilder& b) { return message_copy(b.GetBufferSpan()); }

// The quantisation of a Compact subscription's frames: the clip's own for every joint (shared,
// so that such subscribers share frames), else the clip's ranges of the joints it carries.
std::shared_ptr<const protocol::CompactScheme> compact_scheme_for(
    const std::shared_ptr<const LibraryClip>& clip, const std::vector<std::uint32_t>& joints,
    bool all_joints) {
  if (all_joints) return std::shared_ptr<const protocol::CompactScheme>(clip, &clip->compact);
  // select_frame_joints selects every per-joint vector, the fixed rotations too.
  return std::make_shared<const protocol::CompactScheme>(
      protocol::select_frame_joints(clip->compact, joints));
}

// A subscription's scheme: a composition's own (the union of its layers' ranges), else the clip's.
std::shared_ptr<const protocol::CompactScheme> compact_scheme_for(
    const Subscription& sub, const std::shared_ptr<const LibraryClip>& clip) {
  if (sub.composition) {
    return std::make_shared<const protocol::CompactScheme>(
        compact_scheme_of(*sub.composition, sub.joints));
  }
  return compact_scheme_for(clip, sub.joints, sub.requested_joints.empty());
}

}  // namespace

Connection::Connection(ConnectionHost& host, tcp::socket socket, std::uint64_t id,
                       Transport transport, std::vector<std::uint8_t> already_read)
    : host_(host),
      socket_(std::move(socket)),
      id_(id),
      transport_(transport),
      already_read_(std::move(already_read)),
      writer_wake_(socket_.get_executor()),
      reader_wake_(socket_.get_executor()) {
  std::error_code ec;
  const tcp::endpoint remote = socket_.remote_endpoint(ec);
  peer_ = ec ? std::string("unknown peer")
             : remote.address().to_string() + ":" + std::to_string(remote.port());
  peer_address_ = ec ? std::string("unknown") : remote.address().to_string();
}

void Connection::start() {
  connected_at_ = Clock::now();
  last_write_progress_ = connected_at_;
  last_request_ = connected_at_;
  host_.connected(peer_address_);
  host_.logger().debug("connection {} from {}", id_, peer_);
  // flush() writes from the tick and must never block it; asynchronous operations are unaffected.
  std::error_code ec;
  socket_.non_blocking(true, ec);
  auto on_exception = [self = shared_from_this()](std::exception_ptr e) {
    if (!e) return;
    try {
      std::rethrow_exception(e);
    } catch (const std::exception& ex) {
      self->close(spdlog::level::err, std::string("internal error: ") + ex.what());
    }
  };
  asio::co_spawn(socket_.get_executor(), read_loop(shared_from_this()), on_exception);
  asio::co_spawn(socket_.get_executor(), write_loop(shared_from_this()), on_exception);
}

void Connection::close(spdlog::level::level_enum level, const std::string& reason) {
  if (closed_) return;
  closed_ = true;
  clear_subscriptions();
  host_.disconnected(peer_address_);
  host_.logger().log(level, "connection {} ({}{}{}): {}; {} frames sent, {} dropped", id_, peer_,
                     client_name_.empty() ? "" : ", ", client_name_, escape_for_log(reason),
                     frames_sent_, frames_dropped_);
  std::error_code ec;
  socket_.shutdown(tcp::socket::shutdown_both, ec);
  socket_.close(ec);
  writer_wake_.cancel();
  reader_wake_.cancel();
}

void Connection::fail(ErrorCode code, const std::string& message, std::uint32_t request_id) {
  if (closed_ || failing_) return;
  host_.logger().log(code == ErrorCode::ShuttingDown ? spdlog::level::debug : spdlog::level::warn,
                     "connection {} ({}): {} error: {}; closing", id_, peer_,
                     protocol::error_code_name(code), escape_for_log(message));
  flatbuffers::FlatBufferBuilder& b = host_.reply_scratch();
  b.Clear();
  const auto error = protocol::CreateError(b, code, b.CreateString(message), 0, true);
  host_.count_error(code);
  protocol::finish_envelope(b, request_id, error);
  outbox_.push_control(copy_of(b));
  failing_ = true;
  if (!close_code_set_) {
    close_code_ = close_code_for(code);
    close_code_set_ = true;
  }
  linger_deadline_ = Clock::now() + host_.server_config().linger_timeout;
  clear_subscriptions();
  wake_writer();
  reader_wake_.cancel();
}

void Connection::push_control(Message message) {
  if (closed_) return;
  outbox_.push_control(std::move(message));
  // Only unsolicited notices can pass the reader's back-pressure limit; a client that lets this
  // many pile up is not reading at all.
  if (outbox_.control_count() > 4 * host_.server_config().max_queued_replies) {
    close(spdlog::level::warn, "client does not read its replies (" +
                                   std::to_string(outbox_.control_count()) + " queued)");
    return;
  }
  wake_writer();
}

void Connection::put_frame(std::uint32_t subscription_id, Message message, Message tail) {
  if (!active()) return;
  if (outbox_.put_frame(subscription_id, std::move(message), std::move(tail))) {
    ++frames_dropped_;
    host_.count(ConnectionHost::Counter::kFramesDropped);
  }
}

void Connection::wake_writer() { writer_wake_.cancel(); }

void Connection::check_timeouts(Clock::time_point now) {
  if (closed_) return;
  if (failing_) {
    if (now >= linger_deadline_) close(spdlog::level::debug, "closed after a fatal error");
    return;
  }
  const ServerConfig& config = host_.server_config();
  if (!welcomed_ && now - connected_at_ >= config.handshake_timeout) {
    fail(ErrorCode::Timeout,
         "no Hello within " + std::to_string(config.handshake_timeout.count()) + " ms", 0);
    return;
  }
  if (writing_ && now - last_write_progress_ >= config.idle_timeout) {
    host_.count(ConnectionHost::Counter::kIdleDisconnect);
    close(spdlog::level::warn,
          "client took no data for " + std::to_string(config.idle_timeout.count()) + " ms with " +
              std::to_string(backlog_bytes()) + " bytes waiting; disconnected");
    return;
  }
  // A connection that holds a slot while asking for nothing, or trickles a message byte by
  // byte, would lock others out at no cost to itself.
  const auto request_timeout = config.request_timeout;
  const bool idle = subs_.empty() && now - last_request_ >= request_timeout;
  const bool trickling = reading_body_ && now - body_started_ >= request_timeout;
  if (welcomed_ && (idle || trickling)) {
    host_.count(ConnectionHost::Counter::kRequestTimeoutDisconnect);
    fail(ErrorCode::Timeout,
         fmt::format("{} for {} ms; closing (a Ping keeps an idle connection open)",
                     trickling ? "a message is still incomplete" : "no request and no subscription",
                     request_timeout.count()),
         0);
  }
}

asio::awaitable<void> Connection::read_loop(std::shared_ptr<Connection> self) {
  (void)self;  // keeps the connection alive while the coroutine runs
  if (transport_ == Transport::kWebSocket) {
    co_await read_websocket();
    co_return;
  }
  std::error_code ec;
  const std::uint32_t max_bytes = host_.server_config().max_message_bytes;
  while (active()) {
    read_buffer_.resize(protocol::kSizePrefixBytes);
    co_await asio::async_read(socket_, asio::buffer(read_buffer_),
                              asio::redirect_error(asio::use_awaitable, ec));
    if (ec) co_return on_read_error(ec);
    if (messages_received_ == 0 && protocol::looks_like_text(read_buffer_)) {
      refuse_text_peer(read_buffer_);
      break;
    }
    const std::uint32_t size =
        protocol::read_size_prefix(std::span<const std::uint8_t, protocol::kSizePrefixBytes>(
            read_buffer_.data(), protocol::kSizePrefixBytes));
    if (size > max_bytes) {
      fail(ErrorCode::MessageTooLarge,
           "message of " + std::to_string(size) + " bytes exceeds the limit of " +
               std::to_string(max_bytes) + " bytes",
           0);
      break;
    }
    if (size < protocol::kMinMessageBytes) {
      fail(ErrorCode::MalformedMessage,
           "message of " + std::to_string(size) + " bytes cannot hold an envelope", 0);
      break;
    }
    // The prefix stays in front of the body: FlatBuffers aligns relative to the whole buffer.
    read_buffer_.resize(protocol::kSizePrefixBytes + size);
    reading_body_ = true;
    body_started_ = Clock::now();
    co_await asio::async_read(socket_,
                              asio::buffer(read_buffer_.data() + protocol::kSizePrefixBytes, size),
                              asio::redirect_error(asio::use_awaitable, ec));
    reading_body_ = false;
    if (ec) co_return on_read_error(ec);
    ++messages_received_;
    last_request_ = Clock::now();
    Result<const protocol::Envelope*> envelope = protocol::verify_envelope(read_buffer_);
    if (!envelope) {
      fail(ErrorCode::MalformedMessage, envelope.error().message, 0);
      break;
    }
    handle(**envelope);
    // Back-pressure on requests: stop reading while this client's replies pile up unread.
    while (active() && outbox_.control_count() >= host_.server_config().max_queued_replies) {
      reader_wake_.expires_at(Clock::time_point::max());
      co_await reader_wake_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
    }
  }
  if (failing_ && !closed_) co_await discard_until_closed();
}

asio::awaitable<void> Connection::discard_until_closed() {
  // After a fatal error: read and drop whatever the client still sends until it closes (or the
  // linger deadline closes the socket). Closing with unread input would reset the connection,
  // and the client could lose the error message.
  std::array<std::uint8_t, 4096> scratch;
  std::error_code ec;
  while (!closed_) {
    co_await socket_.async_read_some(asio::buffer(scratch),
                                     asio::redirect_error(asio::use_awaitable, ec));
    if (ec) break;
  }
  close(spdlog::level::debug, "closed after a fatal error");
}

void Connection::refuse_text_peer(std::span<const std::uint8_t> first_bytes) {
  // What else the peer sent with its first bytes, without waiting for more: the request line.
  std::string seen(first_bytes.begin(), first_bytes.end());
  std::array<char, 256> more;
  std::error_code ec;
  const std::size_t n = socket_.read_some(asio::buffer(more), ec);  // non-blocking socket
  if (!ec) seen.append(more.data(), n);
  const std::string first_line = seen.substr(0, seen.find_first_of("\r\n"));
  host_.logger().warn(
      "connection {} ({}): the client sent text, not the Inbetween protocol: '{}'; closing", id_,
      peer_, escape_for_log(first_line, 120));
  host_.count(ConnectionHost::Counter::kRefusedConnection);
  failing_ = true;
  linger_deadline_ = Clock::now() + host_.server_config().linger_timeout;
  if (protocol::looks_like_http(seen)) {
    static constexpr std::string_view kBody =
        "This port speaks the Inbetween pose protocol (size-prefixed FlatBuffers over TCP, "
        "schema/README.md), not HTTP.\n";
    const std::string response = fmt::format(
        "HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain\r\nContent-Length: {}\r\n"
        "Connection: close\r\n\r\n{}",
        kBody.size(), kBody);
    outbox_.push_control(message_copy(std::span(
        reinterpret_cast<const std::uint8_t*>(response.data()), response.size())));
  }
  wake_writer();
}

void Connection::on_read_error(const std::error_code& ec) {
  if (closed_) return;
  if (failing_) {
    close(spdlog::level::debug, "closed after a fatal error");
    return;
  }
  close(spdlog::level::info, describe(ec));
}

asio::awaitable<void> Connection::write_loop(std::shared_ptr<Connection> self) {
  (void)self;
  std::error_code ec;
  while (!closed_) {
    if (batch_done()) {
      if (nothing_to_write()) {
        if (failing_ && transport_ == Transport::kWebSocket && !close_frame_queued_) {
          // A WebSocket ends with a Close frame after the last message (the error, if any).
          close_frame_queued_ = true;
          push_websocket_control(websocket::close_frame(close_code_, ""));
          continue;
        }
        if (failing_) {
          // The fatal error is out: half-close, and let the reader wait for the client's close.
          socket_.shutdown(tcp::socket::shutdown_send, ec);
          co_return;
        }
        writer_parked_ = true;
        writer_wake_.expires_at(Clock::time_point::max());
        co_await writer_wake_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
        writer_parked_ = false;
        continue;
      }
      begin_batch();
    }
    // write_some in a loop rather than async_write, so every bit of progress resets the idle
    // clock: a slow reader is not a stuck one.
    writing_ = true;
    const std::size_t written = co_await socket_.async_write_some(
        unwritten(), asio::redirect_error(asio::use_awaitable, ec));
    writing_ = false;
    if (closed_) co_return;
    if (ec) {
      close(spdlog::level::info, describe(ec));
      co_return;
    }
    advance(written);
  }
}

void Connection::flush() {
  // Only while the writer is parked: otherwise it is mid-write, or about to look at the outbox.
  if (closed_ || !writer_parked_) return;
  std::error_code ec;
  for (;;) {
    if (batch_done()) {
      if (nothing_to_write()) return;
      begin_batch();
    }
    // The socket is non-blocking (start()): this takes what fits in the send buffer, at once.
    const std::size_t written = socket_.write_some(unwritten(), ec);
    if (ec == asio::error::would_block || ec == asio::error::try_again) break;
    if (ec) {
      close(spdlog::level::info, describe(ec));
      return;
    }
    advance(written);
  }
  // The send buffer is full: the writer waits for room and writes the rest.
  wake_writer();
}

bool Connection::prepare_write() {
  if (closed_ || !writer_parked_) return false;
  if (batch_done()) {
    if (nothing_to_write()) return false;
    begin_batch();
  }
  return true;
}

void Connection::write_ready() {
  std::error_code ec;
  while (!batch_done()) {
    const std::size_t written = socket_.write_some(unwritten(), ec);
    if (ec) break;  // would_block: the socket is full; anything else, finish_write() closes
    consume(written);
    ready_written_ += written;
  }
  ready_error_ = ec;
}

void Connection::finish_write() {
  const std::size_t written = std::exchange(ready_written_, 0);
  const std::error_code ec = std::exchange(ready_error_, {});
  if (written > 0) book(written);
  if (ec == asio::error::would_block || ec == asio::error::try_again) {
    wake_writer();  // the writer waits for room and writes the rest
  } else if (ec) {
    close(spdlog::level::info, describe(ec));
  } else {
    flush();  // the next batch, if the outbox held more than one
  }
}

void Connection::begin_batch() {
  outbox_.take(in_flight_, host_.server_config().max_write_batch_bytes);
  if (outbox_.control_count() < host_.server_config().max_queued_replies) reader_wake_.cancel();
  in_flight_buffers_.clear();
  if (transport_ == Transport::kTcp) {
    for (const Message& message : in_flight_.messages) {
      in_flight_buffers_.push_back(asio::buffer(message.data(), message.size()));
    }
  } else {
    // Control frames first (they may go between messages, never inside one); then each message
    // with its size prefix replaced by a binary frame's header. A shared frame is two Messages,
    // a head carrying the prefix and a tail: the prefix says how many bytes the frame spans.
    in_flight_control_ = std::move(websocket_control_);
    websocket_control_.clear();
    for (const Message& frame : in_flight_control_) {
      in_flight_buffers_.push_back(asio::buffer(frame.data(), frame.size()));
    }
    websocket_headers_.resize(in_flight_.messages.size());
    std::size_t headers = 0;
    std::size_t rest_of_message = 0;
    for (const Message& message : in_flight_.messages) {
      if (rest_of_message > 0) {
        in_flight_buffers_.push_back(asio::buffer(message.data(), message.size()));
        rest_of_message -= std::min(rest_of_message, message.size());
        continue;
      }
      const std::uint32_t size =
          protocol::read_size_prefix(std::span<const std::uint8_t, protocol::kSizePrefixBytes>(
              message.data(), protocol::kSizePrefixBytes));
      std::array<std::uint8_t, 14>& header = websocket_headers_[headers++];
      const std::size_t header_size = websocket::encode_header(websocket::Opcode::kBinary, size, header);
      in_flight_buffers_.push_back(asio::buffer(header.data(), header_size));
      const std::size_t body = message.size() - protocol::kSizePrefixBytes;
      in_flight_buffers_.push_back(
          asio::buffer(message.data() + protocol::kSizePrefixBytes, body));
      rest_of_message = size - std::min<std::size_t>(size, body);
    }
  }
  in_flight_first_ = 0;
  last_write_progress_ = Clock::now();
}

std::span<const asio::const_buffer> Connection::unwritten() const {
  return std::span<const asio::const_buffer>(in_flight_buffers_).subspan(in_flight_first_);
}

void Connection::advance(std::size_t written) {
  consume(written);
  book(written);
}

void Connection::consume(std::size_t written) {
  while (in_flight_first_ < in_flight_buffers_.size() &&
         written >= in_flight_buffers_[in_flight_first_].size()) {
    written -= in_flight_buffers_[in_flight_first_].size();
    ++in_flight_first_;
  }
  if (written > 0) in_flight_buffers_[in_flight_first_] += written;
}

void Connection::book(std::size_t written) {
  last_write_progress_ = Clock::now();
  host_.count(ConnectionHost::Counter::kBytesSent, written);
  if (!batch_done()) return;
  frames_sent_ += in_flight_.frames;
  host_.count(ConnectionHost::Counter::kFramesSent, in_flight_.frames);
  outbox_.recycle(in_flight_);
  in_flight_control_.clear();
  in_flight_buffers_.clear();
  in_flight_first_ = 0;
}

// ---------------------------------------------------------------------------------------------
// Requests

void Connection::handle(const protocol::Envelope& envelope) {
  using protocol::Message;
  // A read that completed just as the writer closed the connection (a reset) brings a request
  // nobody will get the answer to; a subscription made now would outlive the connection.
  if (!active()) return;
  const std::uint32_t rid = envelope.request_id();
  const Message type = envelope.message_type();
  if (!protocol::is_known_message(type)) {
    send_error(ErrorCode::UnknownMessage,
               "message type " + std::to_string(unsigned(type)) + " is not part of protocol " +
                   std::to_string(protocol::kProtocolMajor) + "." +
                   std::to_string(protocol::kProtocolMinor),
               rid);
    return;
  }
  if (!welcomed_ && type != Message::Hello) {
    send_error(ErrorCode::HandshakeRequired,
               protocol::message_name(type) + " before Hello: send Hello first", rid);
    return;
  }
  switch (type) {
    case Message::Hello:
      return on_hello(rid, *envelope.message_as_Hello());
    case Message::ListClips:
      return on_list_clips(rid);
    case Message::Subscribe:
      return on_subscribe(rid, *envelope.message_as_Subscribe());
    case Message::ChangePlayback:
      return on_change_playback(rid, *envelope.message_as_ChangePlayback());
    case Message::Unsubscribe:
      return on_unsubscribe(rid, *envelope.message_as_Unsubscribe());
    case Message::Ping:
      return on_ping(rid, *envelope.message_as_Ping());
    case Message::ChangeComposition:
      return on_change_composition(rid, *envelope.message_as_ChangeComposition());
    case Message::Ack:
      return on_ack(*envelope.message_as_Ack());
    default:
      send_error(ErrorCode::UnknownMessage,
                 protocol::message_name(type) + " is a server-to-client message", rid);
      return;
  }
}

void Connection::on_ack(const protocol::Ack& ack) {
  // (1.3) Optional and unanswered: an Ack of a subscription this connection no longer has (or
  // never had), of a Float32 one, or of a frame not among the last few sent is ignored.
  const auto it = subs_.find(ack.subscription_id());
  if (it == subs_.end()) return;
  Subscription& sub = subscription(it->second);
  if (!sub.compact) return;
  if (!sub.acks) {
    // The first Ack: from now on the subscription's frames are recorded, so later Acks can make
    // them bases (this one names a frame sent before the record began).
    sub.acks = std::make_unique<CompactAcks>();
    return;
  }
  sub.acks->acknowledge(ack.sequence());
}

void Connection::send_error(ErrorCode code, const std::string& message, std::uint32_t request_id,
                            std::uint32_t subscription_id) {
  host_.logger().debug("connection {} ({}): {} error for request {}: {}", id_, peer_,
                       protocol::error_code_name(code), request_id, escape_for_log(message));
  flatbuffers::FlatBufferBuilder& b = host_.reply_scratch();
  b.Clear();
  const auto error =
      protocol::CreateError(b, code, b.CreateString(message), subscription_id, false);
  host_.count_error(code);
  protocol::finish_envelope(b, request_id, error);
  push_control(copy_of(b));
}

void Connection::on_hello(std::uint32_t rid, const protocol::Hello& hello) {
  if (welcomed_) {
    send_error(ErrorCode::BadRequest, "Hello was already received on this connection", rid);
    return;
  }
  const unsigned major = hello.protocol_major();
  const unsigned minor = hello.protocol_minor();
  if (major != protocol::kProtocolMajor) {
    fail(ErrorCode::VersionMismatch,
         "client speaks protocol " + std::to_string(major) + "." + std::to_string(minor) +
             " but this server speaks " + std::to_string(protocol::kProtocolMajor) + "." +
             std::to_string(protocol::kProtocolMinor) +
             "; the major versions must match (update the older side)",
         rid);
    return;
  }
  welcomed_ = true;
  client_name_ = hello.client_name() ? printable(hello.client_name()->string_view(), kMaxClientName)
                                     : std::string();
  host_.logger().info("connection {} ({}): hello from '{}', protocol {}.{}", id_, peer_,
                      client_name_, major, minor);
  push_control(host_.welcome(rid));
}

Message Server::Impl::welcome(std::uint32_t rid) {
  flatbuffers::FlatBufferBuilder& b = reply_builder;
  b.Clear();
  const auto welcome = protocol::CreateWelcome(
      b, protocol::kProtocolMajor, protocol::kProtocolMinor, b.CreateString("inbetween"),
      b.CreateString(INBETWEEN_SERVER_VERSION), config.tick_hz, clock_ns(Clock::now()),
      clock_ns(start), config.max_message_bytes,
      std::uint32_t(config.max_subscriptions_per_connection));
  protocol::finish_envelope(b, rid, welcome);
  return copy_of(b);
}

void Connection::on_list_clips(std::uint32_t rid) { push_control(host_.clip_list(rid)); }

Message Server::Impl::clip_list(std::uint32_t rid) {
  flatbuffers::FlatBufferBuilder& b = reply_builder;
  b.Clear();
  const auto list = build_clip_list(b);
  protocol::finish_envelope(b, rid, list);
  return copy_of(b);
}

Status Server::Impl::resolve_joints(const LibraryClip& clip,
                                    const std::vector<std::string>& names,
                                    std::vector<std::uint32_t>& joints, bool* repeated) {
  const Skeleton& skeleton = clip.skeleton();
  joints.clear();
  if (names.empty()) {
    for (std::size_t j = 0; j < skeleton.joint_count(); ++j) joints.push_back(std::uint32_t(j));
    return {};
  }
  std::set<std::int32_t> seen;
  for (const std::string& name : names) {
    const std::int32_t j = skeleton.find_joint(name);
    if (j < 0) return make_error("clip '", clip.name, "' has no joint '", name, "'");
    if (!seen.insert(j).second) {
      if (repeated) *repeated = true;
      return make_error("joint '", name, "' is listed twice");
    }
    joints.push_back(std::uint32_t(j));
  }
  return {};
}

void Connection::on_subscribe(std::uint32_t rid, const protocol::Subscribe& request) {
  const SubscriptionOwner owner{id_, next_subscription_id_, peer_address_, subs_.size()};
  SubscriptionRef ref;
  if (std::optional<Refusal> refusal = host_.join(request, owner, ref)) {
    send_error(refusal->code, refusal->message, rid);
    return;
  }
  ++next_subscription_id_;
  // In subs_ before its reply goes out: a push_control() that closes the connection leaves it.
  const Subscription& sub = subscription(subs_.emplace(owner.subscription_id, ref).first->second);
  host_.logger().info(
      "connection {} ({}): subscription {} to {}{} ({} joints, {}, {}, rate {})", id_, peer_,
      sub.id,
      sub.composition
          ? fmt::format("a composition of {} layers, the first ", sub.composition->layers.size())
          : std::string(),
      escape_for_log(sub.clip->name), sub.joints.size(), protocol::space_name(sub.space),
      protocol::loop_mode_name(static_cast<protocol::LoopMode>(sub.loop)), sub.playback.rate());
  send_subscribed(sub, protocol::SubscribedReason::Subscribed, rid);
}

std::optional<Refusal> Server::Impl::join(const protocol::Subscribe& request,
                                          const SubscriptionOwner& owner, SubscriptionRef& ref) {
  Subscription sub;
  if (std::optional<Refusal> refusal = subscription_for(
          request, owner.peer_address, owner.held, config.max_subscriptions_per_connection, sub)) {
    return refusal;
  }
  sub.connection = owner.connection;
  sub.id = owner.subscription_id;
  charge(owner.peer_address, sub.cost, +1);
  ref = scheduler.table().add(std::move(sub));
  return std::nullopt;
}

std::optional<Refusal> Server::Impl::subscription_for(const protocol::Subscribe& request,
                                                      const std::string& peer_address,
                                                      std::size_t owner_subscriptions,
                                                      std::size_t owner_limit,
                                                      Subscription& sub_out) {
  const double tick_hz = config.tick_hz;
  std::shared_ptr<const LibraryClip> clip;
  std::unique_ptr<ServedComposition> composition;
  if (request.composition() != nullptr) {
    composition = std::make_unique<ServedComposition>();
    if (std::optional<Refusal> refusal =
            build_composition(*request.composition(), library, *composition)) {
      return Refusal{refusal->code, "composition: " + refusal->message};
    }
    clip = composition->layers.front().clip;
  } else {
    if (request.clip() == nullptr || request.clip()->size() == 0) {
      return Refusal{ErrorCode::BadRequest, "Subscribe needs a clip name (or a composition)"};
    }
    const std::string name(request.clip()->string_view());
    clip = library.find(name);
    if (!clip) {
      return Refusal{ErrorCode::UnknownClip, "no clip named '" + printable(name, 200) + "' (" +
                                                 std::to_string(library.size()) +
                                                 " clips served; ListClips lists them)"};
    }
  }
  const float rate = request.rate();
  if (!std::isfinite(rate) || std::fabs(rate) > kMaxRate) {
    return Refusal{ErrorCode::BadRate,
                   "playback rate must be finite with |rate| <= 1000, got " + std::to_string(rate)};
  }
  const double send_hz = request.send_hz();
  // 0 means every tick, so a positive rate too small to print (5e-324) must not pass for it.
  if (!std::isfinite(send_hz) || send_hz < 0.0 || send_hz > tick_hz ||
      (send_hz > 0.0 && send_hz < kMinSendHz)) {
    return Refusal{ErrorCode::BadRate,
                   fmt::format("send rate must be 0 (every tick) or from {} Hz to the tick rate "
                               "{} Hz, got {:g}",
                               kMinSendHz, tick_hz, send_hz)};
  }
  if (!std::isfinite(request.start_time())) {
    return Refusal{ErrorCode::BadRequest, "start time must be finite"};
  }
  const auto loop = request.loop_mode();
  if (std::uint8_t(loop) > std::uint8_t(protocol::LoopMode::MAX)) {
    return Refusal{ErrorCode::BadRequest, "unknown loop mode " + std::to_string(unsigned(loop))};
  }
  const auto space = request.space();
  if (std::uint8_t(space) > std::uint8_t(protocol::Space::MAX)) {
    return Refusal{ErrorCode::BadRequest, "unknown space " + std::to_string(unsigned(space))};
  }
  const auto encoding = request.encoding();
  if (std::uint8_t(encoding) > std::uint8_t(protocol::Encoding::MAX)) {
    return Refusal{ErrorCode::BadRequest,
                   "unknown encoding " + std::to_string(unsigned(encoding))};
  }
  if (encoding == protocol::Encoding::Compact && space != protocol::Space::Local) {
    return Refusal{ErrorCode::BadRequest, "the Compact encoding needs space local"};
  }
  Subscription sub_value;
  Subscription* sub = &sub_value;
  if (request.joints()) {
    for (const flatbuffers::String* joint : *request.joints()) {
      sub->requested_joints.push_back(joint ? joint->str() : std::string());
    }
  }
  bool repeated = false;
  if (Status status = resolve_joints(*clip, sub->requested_joints, sub->joints, &repeated);
      !status) {
    return Refusal{repeated ? ErrorCode::BadRequest : ErrorCode::UnknownJoint,
                   status.error().message};
  }
  if (owner_subscriptions >= owner_limit) {
    ++refused_subscriptions;
    return Refusal{ErrorCode::TooManySubscriptions,
                   "this connection already has " + std::to_string(owner_subscriptions) +
                       " subscriptions, the limit"};
  }
  sub->composition = std::move(composition);
  if (const protocol::RootMotionRequest* motion = request.root_motion()) {
    sub->root_motion = std::make_unique<RootMotionStream>();
    if (motion->joint()) sub->root_motion->requested_joint = motion->joint()->str();
    if (std::optional<Refusal> refusal = resolve_root_motion_of(*sub, clip.get())) {
      return refusal;
    }
  }
  sub->cost = cost_for(*sub, *clip, send_hz);
  bool count_limit = false;
  if (const std::string refusal = subscription_refusal(peer_address, sub->cost, &count_limit);
      !refusal.empty()) {
    ++refused_subscriptions;
    return Refusal{count_limit ? ErrorCode::TooManySubscriptions : ErrorCode::OverBudget,
                   refusal};
  }
  const std::uint64_t tick = next_tick;
  sub->clip = clip;
  sub->playback = Playback(tick, request.start_time(), rate, request.paused());
  sub->schedule = SendSchedule(tick, send_hz, tick_hz);
  sub->loop = static_cast<LoopMode>(loop);
  sub->space = space;
  if (encoding == protocol::Encoding::Compact) {
    sub->compact = compact_scheme_for(*sub, clip);
  }
  sub->start_tick = tick;
  if (!sub->composition) sub->state.prepare(*clip->prepared);
  sub_out = std::move(sub_value);
  return std::nullopt;
}

void Connection::send_subscribed(const Subscription& sub, protocol::SubscribedReason reason,
                                 std::uint32_t rid) {
  push_control(host_.subscribed(sub, reason, rid));
}

Message Server::Impl::subscribed(const Subscription& sub, protocol::SubscribedReason reason,
                                 std::uint32_t rid) {
  encode_subscribed(sub, reason, rid);
  return copy_of(reply_builder);
}

void Server::Impl::encode_subscribed(const Subscription& sub, protocol::SubscribedReason reason,
                                     std::uint32_t rid, std::string_view character) {
  const LibraryClip& clip = *sub.clip;
  const Skeleton& skeleton = clip.skeleton();
  protocol::SubscribedContent content;
  content.subscription_id = sub.id;
  content.reason = reason;
  content.clip = clip.name;
  content.duration_s = clip.clip().duration();
  content.start_time_s = clip.clip().start_time();
  content.loop_mode = static_cast<protocol::LoopMode>(sub.loop);
  content.space = sub.space;
  content.joint_names = skeleton.joint_names();
  content.parents = skeleton.parents();
  content.rest_pose = skeleton.rest_pose();
  content.joints = sub.joints;
  // Composition frames carry no floats (composition.h blends them; the server does not yet).
  if (!sub.composition) content.float_names = clip.float_names;
  content.send_hz = sub.schedule.send_hz(config.tick_hz);
  content.rate = float(sub.playback.rate());
  content.paused = sub.playback.paused();
  content.tick = sub.start_tick;
  if (sub.compact) {
    content.encoding = protocol::Encoding::Compact;
    content.compact = sub.compact.get();
  }
  if (sub.root_motion) content.root_motion_joint = sub.root_motion->joint;
  content.character = character;
  flatbuffers::FlatBufferBuilder& b = reply_builder;
  b.Clear();
  if (sub.composition) {
    content.composition =
        protocol::CreateComposition(b, layers_to_wire(b, *sub.composition));
  }
  protocol::encode_subscribed(b, rid, content);
}

std::map<std::uint32_t, SubscriptionRef>::iterator Connection::find_subscription(
    std::uint32_t subscription_id, std::uint32_t rid) {
  auto it = subs_.find(subscription_id);
  if (it == subs_.end()) {
    send_error(ErrorCode::UnknownSubscription,
               "no subscription " + std::to_string(subscription_id) + " on this connection", rid,
               subscription_id);
  }
  return it;
}

void Connection::on_change_playback(std::uint32_t rid, const protocol::ChangePlayback& change) {
  auto it = find_subscription(change.subscription_id(), rid);
  if (it == subs_.end()) return;
  Subscription& sub = subscription(it->second);
  if (std::optional<Refusal> refusal = host_.change(sub, change)) {
    send_error(refusal->code, refusal->message, rid, it->first);
    return;
  }
  push_control(host_.playback_changed(sub, rid));
}

std::optional<Refusal> Server::Impl::change(Subscription& sub,
                                            const protocol::ChangePlayback& change) {
  return change_playback(sub, change);
}

std::optional<Refusal> Server::Impl::change_playback(Subscription& sub,
                                                     const protocol::ChangePlayback& change) {
  if (!change.paused() && !change.seek_time() && !change.rate()) {
    return Refusal{ErrorCode::BadRequest,
                   "ChangePlayback changes nothing: set paused, seek_time or rate"};
  }
  if (change.rate() && (!std::isfinite(*change.rate()) || std::fabs(*change.rate()) > kMaxRate)) {
    return Refusal{ErrorCode::BadRate, "playback rate must be finite with |rate| <= 1000, got " +
                                           std::to_string(*change.rate())};
  }
  if (change.seek_time() && !std::isfinite(*change.seek_time())) {
    return Refusal{ErrorCode::BadRequest, "seek time must be finite"};
  }
  const std::uint64_t tick = next_tick;
  const double hz = config.tick_hz;
  // A seek is not motion, nor does it cross events: the next frame starts a chain.
  if (change.seek_time()) {
    sub.playback.seek(tick, hz, *change.seek_time());
    sub.chain.live = false;
  }
  if (change.rate()) sub.playback.set_rate(tick, hz, *change.rate());
  if (change.paused()) sub.playback.set_paused(tick, hz, *change.paused());
  return std::nullopt;
}

void Server::Impl::encode_playback_changed(const Subscription& sub, std::uint32_t rid) {
  const std::uint64_t tick = next_tick;
  flatbuffers::FlatBufferBuilder& b = reply_builder;
  b.Clear();
  const auto changed = protocol::CreatePlaybackChanged(
      b, sub.id, tick, sub.playback.time_at(tick, config.tick_hz), float(sub.playback.rate()),
      sub.playback.paused());
  protocol::finish_envelope(b, rid, changed);
}

Message Server::Impl::playback_changed(const Subscription& sub, std::uint32_t rid) {
  encode_playback_changed(sub, rid);
  return copy_of(reply_builder);
}

void Connection::on_unsubscribe(std::uint32_t rid, const protocol::Unsubscribe& request) {
  auto it = find_subscription(request.subscription_id(), rid);
  if (it == subs_.end()) return;
  host_.logger().info("connection {} ({}): subscription {} to {} ended", id_, peer_, it->first,
                      escape_for_log(subscription(it->second).clip->name));
  // No frame of it may follow the answer.
  outbox_.discard_frame(it->first);
  erase_subscription(it);
  flatbuffers::FlatBufferBuilder& b = host_.reply_scratch();
  b.Clear();
  protocol::finish_envelope(b, rid, protocol::CreateUnsubscribed(b, request.subscription_id()));
  push_control(copy_of(b));
}

void Connection::on_ping(std::uint32_t rid, const protocol::Ping& ping) {
  push_control(host_.pong(rid, ping.client_time_ns()));
}

Message Server::Impl::pong(std::uint32_t rid, std::int64_t client_time_ns) {
  flatbuffers::FlatBufferBuilder& b = reply_builder;
  b.Clear();
  const auto stats = build_stats(b);
  const auto pong =
      protocol::CreatePong(b, client_time_ns, clock_ns(Clock::now()), last_tick, stats);
  protocol::finish_envelope(b, rid, pong);
  return copy_of(b);
}

void Connection::on_clips_replaced(const std::vector<std::string>& names) {
  const std::set<std::string, std::less<>> changed(names.begin(), names.end());
  for (auto it = subs_.begin(); it != subs_.end();) {
    Subscription& sub = subscription(it->second);
    const bool affected =
        sub.composition ? std::any_of(sub.composition->layers.begin(),
                                      sub.composition->layers.end(),
                                      [&](const ServedLayer& layer) {
                                        return changed.count(layer.clip->name) != 0;
                                      })
                        : changed.count(sub.clip->name) != 0;
    if (!affected) {
      ++it;
      continue;
    }
    const std::uint32_t id = sub.id;
    const Status status = host_.renew(peer_address_, sub);
    // The unsent frame was built from the old version: it must not follow the new skeleton.
    outbox_.discard_frame(id);
    if (!status) {
      host_.logger().info("connection {} ({}): subscription {} ended by a reload: {}", id_, peer_,
                          id, escape_for_log(status.error().message));
      it = erase_subscription(it);
      // May close the connection (and clear subs_) when the client reads nothing.
      send_error(ErrorCode::ClipRemoved, status.error().message + "; the subscription has ended", 0,
                 id);
      if (closed_) return;
      continue;
    }
    send_subscribed(sub, protocol::SubscribedReason::Reloaded, 0);
    if (closed_) return;
    ++it;
  }
}

Status Server::Impl::renew(const std::string& peer_address, Subscription& sub) {
  std::shared_ptr<const LibraryClip> next;
  std::vector<std::uint32_t> joints;
  Status status;
  if (sub.composition) {
    // Every layer again, from its request: on failure the subscription ends as a clip's does.
    if (std::optional<Refusal> refusal = reresolve(*sub.composition, library)) {
      status = make_error("composition: ", refusal->message);
    } else {
      next = sub.composition->layers.front().clip;
    }
  } else {
    next = library.find(sub.clip->name);
    if (!next) {
      status = make_error("clip '", sub.clip->name,
                          "' is no longer served: its file was deleted or no longer has it");
    }
  }
  if (status) status = resolve_joints(*next, sub.requested_joints, joints);
  if (status && sub.root_motion) {
    // The new version's skeleton may number joints differently: choose the root again.
    sub.root_motion->joint = -1;
    if (std::optional<Refusal> refusal = resolve_root_motion_of(sub, next.get())) {
      status = make_error(refusal->message);
    }
  }
  if (!status) return status;
  sub.clip = std::move(next);
  sub.joints = std::move(joints);
  // The new version may cost more; it keeps serving (a reload refuses no one) but is charged.
  rebind(peer_address, sub);
  if (!sub.composition) sub.state.prepare(*sub.clip->prepared);
  sub.start_tick = next_tick;
  return status;
}

void Server::Impl::rebind(const std::string& peer_address, Subscription& sub) {
  if (sub.compact) sub.compact = compact_scheme_for(sub, sub.clip);
  sub.acks.reset();  // its bases were frames of the old layout
  charge(peer_address, sub.cost, -1);
  sub.cost = cost_for(sub, *sub.clip, sub.schedule.send_hz(config.tick_hz));
  charge(peer_address, sub.cost, +1);
}

std::optional<Refusal> Server::Impl::resolve_root_motion_of(Subscription& sub,
                                                            const LibraryClip* clip) {
  if (sub.composition) return resolve_root_motion(clips_of(*sub.composition), *sub.root_motion);
  return resolve_root_motion(std::span<const LibraryClip* const>(&clip, 1), *sub.root_motion);
}

SubscriptionCost Server::Impl::cost_for(const Subscription& sub, const LibraryClip& clip,
                                       double send_hz) const {
  if (!sub.composition) return cost_of(sub.joints.size(), clip.float_names.size(), send_hz);
  // A composition's frame is one pose, but every layer samples the whole skeleton.
  SubscriptionCost cost = cost_of(sub.joints.size(), 0, send_hz);
  cost.joints_per_tick = cost_of(sub.composition->sampled_joints(), 0, send_hz).joints_per_tick;
  return cost;
}

std::optional<Refusal> Server::Impl::apply_change(const std::string& peer_address,
                                                  Subscription& sub,
                                                  const protocol::ChangeComposition& change,
                                                  double now_s) {
  ServedComposition& composition = *sub.composition;
  std::vector<ServedLayer>& layers = composition.layers;
  auto layer_index = [&](std::uint32_t index) -> std::optional<Refusal> {
    if (index < layers.size()) return std::nullopt;
    return Refusal{ErrorCode::BadComposition,
                   fmt::format("there is no layer {}: the composition has {} (0-based indices)",
                               index, layers.size())};
  };
  // The layers a change adds must fit the limit and the budgets before anything changes.
  auto room_for = [&](std::size_t count) -> std::optional<Refusal> {
    if (count > kMaxCompositionLayers) {
      return Refusal{ErrorCode::BadComposition,
                     fmt::format("the composition would have {} layers, more than the limit of {}",
                                 count, kMaxCompositionLayers)};
    }
    const double send_hz = sub.schedule.send_hz(config.tick_hz);
    SubscriptionCost cost = sub.cost;
    cost.joints_per_tick =
        cost_of(count * composition.first_clip().skeleton().joint_count(), 0, send_hz)
            .joints_per_tick;
    charge(peer_address, sub.cost, -1);
    bool count_limit = false;
    const std::string refusal = subscription_refusal(peer_address, cost, &count_limit);
    charge(peer_address, sub.cost, +1);
    if (!refusal.empty()) return Refusal{ErrorCode::OverBudget, refusal};
    return std::nullopt;
  };
  // The envelope's verifier checks the nested union, but lets a tag without its table through.
  if (change.change_type() != protocol::CompositionChange::NONE && change.change() == nullptr) {
    return Refusal{ErrorCode::BadRequest, "the change names a kind but carries no table"};
  }
  switch (change.change_type()) {
    case protocol::CompositionChange::SetLayerWeight: {
      const protocol::SetLayerWeight& set = *change.change_as_SetLayerWeight();
      if (auto refusal = layer_index(set.layer())) return refusal;
      if (!(set.weight() >= 0.0f && set.weight() <= 1.0f)) {
        return Refusal{ErrorCode::BadRequest,
                       fmt::format("weight {} is outside [0, 1]", set.weight())};
      }
      ServedLayer& layer = layers[set.layer()];
      layer.spec.weight = layer.layer.weight = set.weight();
      layer.spec.fade.reset();
      layer.layer.fade.reset();
      return std::nullopt;
    }
    case protocol::CompositionChange::AddLayer: {
      blend::LayerSpec spec;
      if (auto refusal = spec_from_wire(change.change_as_AddLayer()->layer(), spec)) {
        return refusal;
      }
      if (auto refusal = room_for(layers.size() + 1)) return refusal;
      ServedLayer layer;
      if (auto refusal = resolve_layer(spec, library, &composition.first_clip(), layer)) {
        return refusal;
      }
      layers.push_back(std::move(layer));
      return std::nullopt;
    }
    case protocol::CompositionChange::RemoveLayer: {
      const std::uint32_t index = change.change_as_RemoveLayer()->layer();
      if (auto refusal = layer_index(index)) return refusal;
      if (layers.size() == 1) {
        return Refusal{ErrorCode::BadComposition,
                       "the last layer cannot be removed (Unsubscribe ends the subscription)"};
      }
      layers.erase(layers.begin() + std::ptrdiff_t(index));
      return std::nullopt;
    }
    case protocol::CompositionChange::CrossfadeTo: {
      const protocol::CrossfadeTo& to = *change.change_as_CrossfadeTo();
      blend::LayerSpec spec;
      if (auto refusal = spec_from_wire(to.layer(), spec)) return refusal;
      if (spec.fade) {
        return Refusal{ErrorCode::BadRequest,
                       "a crossfade's layer has no fade of its own (the crossfade sets it)"};
      }
      if (!(to.duration() >= 0.0 && std::isfinite(to.duration()))) {
        return Refusal{ErrorCode::BadRequest,
                       fmt::format("crossfade duration {} is not a finite number >= 0",
                                   to.duration())};
      }
      if (std::uint8_t(to.curve()) > std::uint8_t(protocol::FadeCurve::MAX)) {
        return Refusal{ErrorCode::BadRequest,
                       fmt::format("unknown fade curve {}", unsigned(to.curve()))};
      }
      const blend::FadeCurve curve = to.curve() == protocol::FadeCurve::Smoothstep
                                         ? blend::FadeCurve::kSmoothstep
                                         : blend::FadeCurve::kLinear;
      // Layers an earlier crossfade has faded out for good go first.
      auto gone = [&](const ServedLayer& layer) {
        const std::optional<blend::Fade>& fade = layer.layer.fade;
        return layer.layer.mode == blend::BlendMode::kOverride && fade && fade->to == 0.0f &&
               now_s >= fade->start_s + fade->duration_s;
      };
      const std::size_t kept = std::size_t(std::count_if(
          layers.begin(), layers.end(), [&](const ServedLayer& layer) { return !gone(layer); }));
      if (auto refusal = room_for(kept + 1)) return refusal;
      if (to.restart()) spec.time_offset_s -= double(spec.rate) * now_s;
      spec.fade = blend::Fade{now_s, to.duration(), 0.0f, 1.0f, curve};
      ServedLayer incoming;
      if (auto refusal = resolve_layer(spec, library, &composition.first_clip(), incoming)) {
        return refusal;
      }
      std::erase_if(layers, gone);
      for (ServedLayer& layer : layers) {
        if (layer.layer.mode != blend::BlendMode::kOverride) continue;
        // From where its weight is now (its own fade may be under way), down to 0.
        const float from = layer.layer.fade ? layer.layer.fade->weight_at(now_s) : 1.0f;
        layer.layer.fade = layer.spec.fade = blend::Fade{now_s, to.duration(), from, 0.0f, curve};
      }
      layers.push_back(std::move(incoming));
      return std::nullopt;
    }
    default:
      return Refusal{ErrorCode::BadRequest,
                     "ChangeComposition needs a change: SetLayerWeight, AddLayer, RemoveLayer or "
                     "CrossfadeTo"};
  }
}

void Connection::on_change_composition(std::uint32_t rid,
                                       const protocol::ChangeComposition& change) {
  auto it = find_subscription(change.subscription_id(), rid);
  if (it == subs_.end()) return;
  Subscription& sub = subscription(it->second);
  if (!sub.composition) {
    send_error(ErrorCode::BadRequest,
               "subscription " + std::to_string(sub.id) +
                   " plays one clip: ChangeComposition needs a Subscribe with a composition",
               rid, sub.id);
    return;
  }
  if (std::optional<Refusal> refusal = host_.change(peer_address_, sub, change)) {
    send_error(refusal->code, "ChangeComposition: " + refusal->message, rid, sub.id);
    return;
  }
  host_.logger().debug("connection {} ({}): subscription {} now has {} layers", id_, peer_, sub.id,
                       sub.composition->layers.size());
  push_control(host_.composition_changed(sub, rid));
}

std::optional<Refusal> Server::Impl::change(const std::string& peer_address, Subscription& sub,
                                            const protocol::ChangeComposition& change) {
  const double now_s = sub.playback.time_at(next_tick, config.tick_hz);
  if (std::optional<Refusal> refusal = apply_change(peer_address, sub, change, now_s)) {
    return refusal;
  }
  ServedComposition& composition = *sub.composition;
  prepare_scratch(composition);
  sub.clip = composition.layers.front().clip;
  if (sub.root_motion) {
    // Layers of the same skeleton, and the root chosen at subscribe stays: this cannot fail.
    [[maybe_unused]] const std::optional<Refusal> refusal =
        resolve_root_motion_of(sub, sub.clip.get());
    assert(!refusal);
  }
  rebind(peer_address, sub);
  return std::nullopt;
}

Message Server::Impl::composition_changed(const Subscription& sub, std::uint32_t rid) {
  // The tick the change took effect on, and the composition time then (what change() applied
  // it at: nothing runs between the two on the I/O thread).
  const std::uint64_t tick = next_tick;
  const double now_s = sub.playback.time_at(tick, config.tick_hz);
  flatbuffers::FlatBufferBuilder& b = reply_builder;
  b.Clear();
  const auto layers = layers_to_wire(b, *sub.composition);
  protocol::finish_envelope(b, rid,
                            protocol::CreateCompositionChanged(b, sub.id, tick, now_s, layers));
  return copy_of(b);
}

Subscription& Connection::subscription(SubscriptionRef ref) {
  Subscription* sub = host_.subscription(ref);
  assert(sub != nullptr);  // subs_ holds exactly the live subscriptions of this connection
  return *sub;
}

std::map<std::uint32_t, SubscriptionRef>::iterator Connection::erase_subscription(
    std::map<std::uint32_t, SubscriptionRef>::iterator it) {
  host_.leave(peer_address_, it->second);
  return subs_.erase(it);
}

void Server::Impl::leave(const std::string& peer_address, SubscriptionRef ref) {
  if (const Subscription* sub = scheduler.table().find(ref)) {
    charge(peer_address, sub->cost, -1);
    scheduler.table().remove(ref);
  }
}

void Server::Impl::connected(const std::string& peer_address) { ++peers[peer_address].connections; }

void Server::Impl::disconnected(const std::string& peer_address) {
  if (auto peer = peers.find(peer_address); peer != peers.end()) {
    --peer->second.connections;
    if (peer->second.empty()) peers.erase(peer);
  }
}

void Server::Impl::count(Counter counter, std::uint64_t n) {
  switch (counter) {
    case Counter::kBytesSent:
      bytes_sent += n;
      return;
    case Counter::kFramesSent:
      frames_sent += n;
      return;
    case Counter::kFramesDropped:
      frames_dropped += n;
      return;
    case Counter::kIdleDisconnect:
      disconnects_idle += n;
      return;
    case Counter::kRequestTimeoutDisconnect:
      disconnects_request_timeout += n;
      return;
    case Counter::kRefusedConnection:
      refused_connections += n;
      return;
  }
}

void Connection::clear_subscriptions() {
  for (auto it = subs_.begin(); it != subs_.end();) it = erase_subscription(it);
}

}  // namespace inbetween::server
