// A TCP relay for tests that puts a bad network between a client and a server on loopback: every
// chunk the server sends is held back by a base delay plus random jitter (order is kept, as TCP
// keeps it), and every so often the downstream direction stalls completely for a while. The
// upstream direction (client → server) is forwarded as it comes.
//
// It runs its own thread; the destructor stops it and closes every socket.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <random>
#include <thread>
#include <vector>

#include <asio.hpp>
#include <asio/experimental/as_tuple.hpp>

namespace inbetween::testing {

struct Impairment {
  std::chrono::milliseconds delay{20};
  std::chrono::milliseconds jitter{15};           // uniform in [0, jitter] on top of delay
  std::chrono::milliseconds stall_every{1000};    // 0: never stall
  std::chrono::milliseconds stall_for{150};
  std::uint32_t seed = 1;
};

class ImpairedRelay {
 public:
  ImpairedRelay(std::uint16_t server_port, Impairment impairment)
      : impairment_(impairment),
        acceptor_(io_, asio::ip::tcp::endpoint(asio::ip::make_address("127.0.0.1"), 0)),
        server_(asio::ip::make_address("127.0.0.1"), server_port),
        rng_(impairment.seed),
        start_(Clock::now()) {
    asio::co_spawn(io_, accept_loop(), asio::detached);
    thread_ = std::thread([this] { io_.run(); });
  }

  ~ImpairedRelay() {
    asio::post(io_, [this] {
      asio::error_code ignored;
      acceptor_.close(ignored);
      for (auto& s : sockets_) s->close(ignored);
    });
    io_.stop();
    thread_.join();
  }

  ImpairedRelay(const ImpairedRelay&) = delete;
  ImpairedRelay& operator=(const ImpairedRelay&) = delete;

  std::uint16_t port() const { return acceptor_.local_endpoint().port(); }

 private:
  using Clock = std::chrono::steady_clock;
  using tcp = asio::ip::tcp;
  static constexpr auto use_tuple = asio::experimental::as_tuple(asio::use_awaitable);

  struct Chunk {
    Clock::time_point due;
    std::vector<std::uint8_t> bytes;
  };

  asio::awaitable<void> accept_loop() {
    for (;;) {
      auto [ec, client] = co_await acceptor_.async_accept(use_tuple);
      if (ec) co_return;
      auto client_socket = std::make_shared<tcp::socket>(std::move(client));
      auto server_socket = std::make_shared<tcp::socket>(io_);
      auto [cec] = co_await server_socket->async_connect(server_, use_tuple);
      if (cec) continue;
      client_socket->set_option(tcp::no_delay(true));
      server_socket->set_option(tcp::no_delay(true));
      sockets_.push_back(client_socket);
      sockets_.push_back(server_socket);
      asio::co_spawn(io_, forward(client_socket, server_socket), asio::detached);
      auto queue = std::make_shared<std::deque<Chunk>>();
      auto timer = std::make_shared<asio::steady_timer>(io_);
      asio::co_spawn(io_, read_delayed(server_socket, queue, timer), asio::detached);
      asio::co_spawn(io_, write_delayed(client_socket, queue, timer), asio::detached);
    }
  }

  // Client → server, unimpaired.
  asio::awaitable<void> forward(std::shared_ptr<tcp::socket> from,
                                std::shared_ptr<tcp::socket> to) {
    std::vector<std::uint8_t> buffer(64 * 1024);
    for (;;) {
      auto [ec, n] = co_await from->async_read_some(asio::buffer(buffer), use_tuple);
      if (ec) break;
      auto [wec, w] = co_await asio::async_write(*to, asio::buffer(buffer.data(), n), use_tuple);
      if (wec) break;
    }
    asio::error_code ignored;
    to->shutdown(tcp::socket::shutdown_send, ignored);
  }

  // The time a chunk read now may leave: now + delay + jitter, pushed past any stall window,
  // and never before the chunk ahead of it.
  Clock::time_point due_time(const std::deque<Chunk>& queue) {
    const auto now = Clock::now();
    std::uniform_int_distribution<int> jitter(0, int(impairment_.jitter.count()));
    auto due = now + impairment_.delay + std::chrono::milliseconds(jitter(rng_));
    if (impairment_.stall_every.count() > 0) {
      const auto period = impairment_.stall_every + impairment_.stall_for;
      const auto phase = (due - start_) % period;
      if (phase >= impairment_.stall_every) due += period - phase;  // inside a stall: wait it out
    }
    if (!queue.empty()) due = std::max(due, queue.back().due);
    return due;
  }

  asio::awaitable<void> read_delayed(std::shared_ptr<tcp::socket> from,
                                     std::shared_ptr<std::deque<Chunk>> queue,
                                     std::shared_ptr<asio::steady_timer> timer) {
    std::vector<std::uint8_t> buffer(64 * 1024);
    for (;;) {
      auto [ec, n] = co_await from->async_read_some(asio::buffer(buffer), use_tuple);
      if (ec) break;
      queue->push_back({due_time(*queue), {buffer.begin(), buffer.begin() + std::ptrdiff_t(n)}});
      timer->cancel();  // wake the writer
    }
    queue->push_back({Clock::time_point::max(), {}});  // end of stream
    timer->cancel();
  }

  asio::awaitable<void> write_delayed(std::shared_ptr<tcp::socket> to,
                                      std::shared_ptr<std::deque<Chunk>> queue,
                                      std::shared_ptr<asio::steady_timer> timer) {
    for (;;) {
      if (queue->empty()) {
        timer->expires_after(std::chrono::hours(1));
        co_await timer->async_wait(use_tuple);
        continue;
      }
      Chunk& chunk = queue->front();
      if (chunk.due == Clock::time_point::max()) break;
      if (chunk.due > Clock::now()) {
        timer->expires_at(chunk.due);
        co_await timer->async_wait(use_tuple);
        continue;
      }
      std::vector<std::uint8_t> bytes = std::move(chunk.bytes);
      queue->pop_front();
      auto [ec, n] = co_await asio::async_write(*to, asio::buffer(bytes), use_tuple);
      if (ec) break;
    }
    asio::error_code ignored;
    to->shutdown(tcp::socket::shutdown_send, ignored);
  }

  Impairment impairment_;
  asio::io_context io_;
  tcp::acceptor acceptor_;
  tcp::endpoint server_;
  std::mt19937 rng_;
  Clock::time_point start_;
  std::vector<std::shared_ptr<tcp::socket>> sockets_;
  std::thread thread_;
};

}  // namespace inbetween::testing
