// A real server with the demo library on a loopback port, running on its own thread from
// construction until destruction. For the client-side tests (load, characters, record, reconnect)
// that need nothing but a live server; tests/server/server_test_support.h has the richer
// TestServer (log capture, snapshots, raw sockets) that the server's own tests use.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "inbetween/server/server.h"

namespace inbetween::testing {

class RunningServer {
 public:
  // The default: an ephemeral port chosen by the kernel.
  static server::ServerConfig on_port(std::uint16_t port = 0) {
    server::ServerConfig config;
    config.port = port;
    return config;
  }

  // A failure to start (a port still taken) is a test failure; port() is then 0.
  explicit RunningServer(server::ServerConfig config = on_port()) {
    auto created = server::Server::create(std::move(config), server::ClipLibrary::demo());
    if (!created) {
      ADD_FAILURE() << created.error().message;
      return;
    }
    server_ = std::move(*created);
    thread_ = std::thread([this] { server_->run(); });
  }
  ~RunningServer() {
    if (!server_) return;
    server_->stop();
    thread_.join();
  }
  RunningServer(const RunningServer&) = delete;
  RunningServer& operator=(const RunningServer&) = delete;

  std::uint16_t port() const { return server_ ? server_->port() : 0; }
  // The viewer's HTTP/WebSocket port (0 unless the config turned http on).
  std::uint16_t http_port() const { return server_ ? server_->http_port() : 0; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port()); }

 private:
  std::unique_ptr<server::Server> server_;
  std::thread thread_;
};

}  // namespace inbetween::testing
