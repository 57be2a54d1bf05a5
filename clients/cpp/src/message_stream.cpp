#include "inbetween/client/message_stream.h"

#include <algorithm>
#include <asio.hpp>
#include <charconv>
#include <cstring>
#include <optional>

namespace inbetween::client {

using asio::ip::tcp;
using Clock = std::chrono::steady_clock;

namespace {

bool is_text_byte(std::uint8_t c) {
  return (c >= 0x20 && c < 0x7f) || c == '\r' || c == '\n' || c == '\t';
}

// Whether the bytes a peer sent before its first message look like a line of text rather than
// a size prefix: a prefix of four printable bytes would announce at least 0x20202020 bytes
// (514 MiB), and no message of this protocol comes near that.
bool looks_like_text(std::span<const std::uint8_t> bytes) {
  const std::size_t n = std::min<std::size_t>(bytes.size(), protocol::kSizePrefixBytes);
  return n > 0 && std::all_of(bytes.begin(), bytes.begin() + std::ptrdiff_t(n), is_text_byte);
}

// The error for a peer that answered with text, quoting its first line (at most 60 bytes, and
// "…" when more followed) and naming the kind of server the usual greetings give away.
Error text_reply_error(const std::string& peer, std::span<const std::uint8_t> bytes) {
  std::string quoted;
  std::size_t k = 0;
  for (; k < bytes.size() && quoted.size() < 60; ++k) {
    const auto c = char(bytes[k]);
    if (c == '\r' || c == '\n' || !is_text_byte(bytes[k])) break;
    quoted += c;
  }
  // "…" when more came than the quoted line and its line end.
  std::size_t line_end = k;
  if (line_end < bytes.size() && bytes[line_end] == '\r') ++line_end;
  if (line_end < bytes.size() && bytes[line_end] == '\n') ++line_end;
  const bool cut = line_end < bytes.size();
  const char* hint = "";
  if (quoted.rfind("HTTP/", 0) == 0) hint = " (is this an HTTP server?)";
  if (quoted.rfind("SSH-", 0) == 0) hint = " (is this an SSH server?)";
  if (quoted.rfind("<!DOCTYPE", 0) == 0 || quoted.rfind("<html", 0) == 0 ||
      quoted.rfind("<HTML", 0) == 0) {
    hint = " (is this a web server?)";
  }
  return Error{"the peer at " + peer + " answered with text, not the Inbetween protocol: '" +
               quoted + (cut ? "…" : "") + "'" + hint};
}

}  // namespace

struct MessageStream::Impl {
  asio::io_context io{1};
  tcp::socket socket{io};
  std::string peer;
  std::uint32_t max_message_bytes = 0;
  // Received bytes not yet handed out: [begin, end) of buffer.
  std::vector<std::uint8_t> buffer = std::vector<std::uint8_t>(64 * 1024);
  std::size_t begin = 0;
  std::size_t end = 0;
  std::uint64_t bytes_received = 0;
  std::uint64_t messages_received = 0;

  // Runs one asynchronous operation to completion or until the deadline. Returns its error, or
  // asio::error::timed_out after cancelling it.
  template <class Start>
  std::error_code run(Clock::time_point deadline, std::size_t* transferred, Start&& start) {
    std::optional<std::error_code> result;
    std::size_t n = 0;
    start([&](const std::error_code& ec, std::size_t bytes) {
      result = ec;
      n = bytes;
    });
    io.restart();
    const auto now = Clock::now();
    io.run_for(deadline > now ? deadline - now : Clock::duration::zero());
    if (!result) {
      std::error_code ignored;
      socket.cancel(ignored);
      io.restart();
      io.run();  // lets the cancelled operation complete
      if (!result || *result == asio::error::operation_aborted) {
        if (transferred) *transferred = n;
        return asio::error::timed_out;
      }
    }
    if (transferred) *transferred = n;
    return *result;
  }

  void close() {
    std::error_code ignored;
    socket.shutdown(tcp::socket::shutdown_both, ignored);
    socket.close(ignored);
  }
};

MessageStream::MessageStream(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MessageStream::MessageStream(MessageStream&&) noexcept = default;
MessageStream& MessageStream::operator=(MessageStream&&) noexcept = default;
MessageStream::~MessageStream() = default;

Result<MessageStream> MessageStream::connect(const HostPort& address, Duration timeout,
                                             std::uint32_t max_message_bytes) {
  auto impl = std::make_unique<Impl>();
  impl->max_message_bytes = max_message_bytes;
  const std::string where =
      (address.host.find(':') != std::string::npos ? "[" + address.host + "]" : address.host) +
      ":" + std::to_string(address.port);
  const Clock::time_point deadline = Clock::now() + timeout;
  tcp::resolver resolver(impl->io);
  std::optional<std::error_code> resolve_ec;
  tcp::resolver::results_type endpoints;
  resolver.async_resolve(address.host, std::to_string(address.port),
                         [&](const std::error_code& ec, tcp::resolver::results_type results) {
                           resolve_ec = ec;
                           endpoints = std::move(results);
                         });
  impl->io.run_for(timeout);
  if (!resolve_ec) {
    resolver.cancel();
    impl->io.restart();
    impl->io.run();
    return make_error("cannot resolve ", where, " within ", timeout.count(), " ms");
  }
  if (*resolve_ec) return make_error("cannot resolve ", where, ": ", resolve_ec->message());

  const std::error_code ec = impl->run(deadline, nullptr, [&](auto handler) {
    asio::async_connect(
        impl->socket, endpoints,
        [handler](const std::error_code& e, const tcp::endpoint&) mutable { handler(e, 0); });
  });
  if (ec == asio::error::timed_out) {
    return make_error("cannot connect to ", where, ": no answer within ", timeout.count(), " ms");
  }
  if (ec) return make_error("cannot connect to ", where, ": ", ec.message());
  std::error_code ignored;
  impl->socket.set_option(tcp::no_delay(true), ignored);
  impl->peer = where;
  return MessageStream(std::move(impl));
}

bool MessageStream::is_open() const { return impl_ && impl_->socket.is_open(); }
void MessageStream::close() {
  if (impl_) impl_->close();
}
const std::string& MessageStream::peer() const { return impl_->peer; }
std::uint64_t MessageStream::bytes_received() const { return impl_->bytes_received; }

Status MessageStream::send(std::span<const std::uint8_t> message, Duration timeout) {
  if (!is_open()) return make_error("the connection to the server is closed");
  Impl& m = *impl_;
  const std::error_code ec = m.run(Clock::now() + timeout, nullptr, [&](auto handler) {
    asio::async_write(m.socket, asio::buffer(message.data(), message.size()), handler);
  });
  if (ec) {
    m.close();
    if (ec == asio::error::timed_out) {
      return make_error("sending to ", m.peer, " timed out after ", timeout.count(), " ms");
    }
    return make_error("sending to ", m.peer, " failed: ", ec.message());
  }
  return {};
}

Result<std::optional<ReceivedMessage>> MessageStream::receive(Duration timeout) {
  if (!is_open()) return make_error("the connection to the server is closed");
  Impl& m = *impl_;
  const Clock::time_point deadline = Clock::now() + timeout;
  constexpr std::size_t kPrefix = protocol::kSizePrefixBytes;
  for (;;) {
    const std::size_t available = m.end - m.begin;
    std::size_t needed = kPrefix;
    const std::span<const std::uint8_t> unread(m.buffer.data() + m.begin, available);
    if (m.messages_received == 0 && available >= kPrefix && looks_like_text(unread)) {
      m.close();
      return text_reply_error(m.peer, unread);
    }
    if (available >= kPrefix) {
      const std::uint32_t size = protocol::read_size_prefix(
          std::span<const std::uint8_t, kPrefix>(m.buffer.data() + m.begin, kPrefix));
      if (size > m.max_message_bytes) {
        m.close();
        return make_error("the server sent a message of ", size, " bytes, more than the limit of ",
                          m.max_message_bytes);
      }
      needed = kPrefix + size;
      if (available >= needed) {
        // Copied out, so the message starts on its own (aligned) allocation.
        ReceivedMessage message;
        message.bytes_.assign(m.buffer.begin() + std::ptrdiff_t(m.begin),
                              m.buffer.begin() + std::ptrdiff_t(m.begin + needed));
        m.begin += needed;
        Result<const protocol::Envelope*> envelope = protocol::verify_envelope(message.bytes_);
        if (!envelope) {
          m.close();
          return make_error("malformed message from ", m.peer, ": ", envelope.error().message);
        }
        message.envelope_ = *envelope;
        ++m.messages_received;
        return std::optional<ReceivedMessage>(std::move(message));
      }
    }
    // Make room for the rest of the message at the end of the buffer.
    if (m.begin > 0) {
      std::memmove(m.buffer.data(), m.buffer.data() + m.begin, available);
      m.begin = 0;
      m.end = available;
    }
    if (m.buffer.size() < needed) m.buffer.resize(needed);
    std::size_t n = 0;
    const std::error_code ec = m.run(deadline, &n, [&](auto handler) {
      m.socket.async_read_some(asio::buffer(m.buffer.data() + m.end, m.buffer.size() - m.end),
                               handler);
    });
    m.end += n;
    m.bytes_received += n;
    if (ec == asio::error::timed_out) return std::optional<ReceivedMessage>();
    if (ec) {
      m.close();
      if (ec == asio::error::eof) {
        // A short line of text and a hang-up ("OK\n") is a text answer too.
        const std::span<const std::uint8_t> rest(m.buffer.data() + m.begin, m.end - m.begin);
        if (m.messages_received == 0 && looks_like_text(rest)) {
          return text_reply_error(m.peer, rest);
        }
        return make_error("the server closed the connection");
      }
      return make_error("receiving from ", m.peer, " failed: ", ec.message());
    }
  }
}

}  // namespace inbetween::client
