// Test support for the NATS cluster (schema/README.md, "A cluster on NATS"): real nats-server
// processes on free loopback ports, child processes with deadlines (only those a test started are
// ever signalled), and a small cnats client that sends requests and collects what a subject
// receives, with arrival times.
#pragma once

#include <fcntl.h>
#include <gtest/gtest.h>
#include <nats/nats.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "inbetween/protocol/websocket_message.h"
#include "inbetween/protocol/wire.h"

extern char** environ;

namespace inbetween::testing {

using namespace std::chrono_literals;
using SteadyClock = std::chrono::steady_clock;

// nats-server from Debian's package, or on PATH; empty when not installed.
inline std::string nats_server_program() {
  for (const char* candidate : {"/usr/sbin/nats-server", "/usr/bin/nats-server"}) {
    if (access(candidate, X_OK) == 0) return candidate;
  }
  return {};
}

// A port nothing listens on now (bound to 127.0.0.1:0, then released).
inline std::uint16_t free_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  socklen_t length = sizeof address;
  if (bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
    close(fd);
    return 0;
  }
  close(fd);
  return ntohs(address.sin_port);
}

inline bool port_accepts(std::uint16_t port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = htons(port);
  const bool ok = connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  close(fd);
  return ok;
}

// A child process, its stdout and stderr in a file; killed (SIGKILL) and reaped at destruction
// unless it has already exited.
class ChildProcess {
 public:
  ChildProcess(std::vector<std::string> argv, std::filesystem::path output)
      : output_(std::move(output)) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, output_.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    std::vector<char*> args;
    for (std::string& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    if (posix_spawn(&pid_, args[0], &actions, nullptr, args.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&actions);
  }
  ~ChildProcess() {
    if (running()) {
      kill(pid_, SIGKILL);
      wait_exit(5s);
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  bool running() const { return pid_ > 0 && !exit_status_; }
  void signal(int number) {
    if (running()) kill(pid_, number);
  }
  // The exit status (waitpid's), once it exits within timeout.
  std::optional<int> wait_exit(std::chrono::milliseconds timeout) {
    const auto deadline = SteadyClock::now() + timeout;
    while (!exit_status_ && pid_ > 0) {
      int status = 0;
      const pid_t done = waitpid(pid_, &status, WNOHANG);
      if (done == pid_) {
        exit_status_ = status;
        break;
      }
      if (SteadyClock::now() >= deadline) break;
      std::this_thread::sleep_for(5ms);
    }
    return exit_status_;
  }
  std::string output() const {
    std::ifstream in(output_);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
  }
  // Waits until the output holds text.
  bool wait_for_output(const std::string& text, std::chrono::milliseconds timeout) const {
    const auto deadline = SteadyClock::now() + timeout;
    while (SteadyClock::now() < deadline) {
      if (output().find(text) != std::string::npos) return true;
      std::this_thread::sleep_for(10ms);
    }
    return output().find(text) != std::string::npos;
  }

 private:
  std::filesystem::path output_;
  pid_t pid_ = -1;
  std::optional<int> exit_status_;
};

// A nats-server on 127.0.0.1 (and a cluster port when routes are wanted).
struct NatsServerProcess {
  std::uint16_t port = 0;
  std::uint16_t cluster_port = 0;
  std::unique_ptr<ChildProcess> process;
  std::string url() const { return "nats://127.0.0.1:" + std::to_string(port); }
};

inline std::unique_ptr<NatsServerProcess> start_nats_server(
    const std::filesystem::path& dir, const std::string& name, std::uint16_t cluster_port = 0,
    const std::vector<std::uint16_t>& routes = {}) {
  auto server = std::make_unique<NatsServerProcess>();
  server->port = free_port();
  server->cluster_port = cluster_port;
  std::vector<std::string> argv = {nats_server_program(), "-a", "127.0.0.1", "-p",
                                   std::to_string(server->port), "-n", name};
  if (cluster_port != 0) {
    argv.push_back("--cluster_name");
    argv.push_back("inbetween-test");
    argv.push_back("--cluster");
    argv.push_back("nats://127.0.0.1:" + std::to_string(cluster_port));
    std::string list;
    for (std::uint16_t r : routes) {
      list += (list.empty() ? "" : ",") + std::string("nats://127.0.0.1:") + std::to_string(r);
    }
    if (!list.empty()) {
      argv.push_back("--routes");
      argv.push_back(list);
    }
  }
  server->process = std::make_unique<ChildProcess>(argv, dir / (name + ".log"));
  const auto deadline = SteadyClock::now() + 5s;
  while (SteadyClock::now() < deadline && !port_accepts(server->port)) {
    std::this_thread::sleep_for(10ms);
  }
  if (!port_accepts(server->port)) {
    ADD_FAILURE() << "nats-server did not listen on " << server->port << ":\n"
                  << server->process->output();
    return nullptr;
  }
  return server;
}

// One message as received.
struct NatsReceived {
  std::string subject;
  std::vector<std::uint8_t> data;
  SteadyClock::time_point at;
};

// A cnats connection for a test: requests with a timeout and subscriptions that queue what they
// receive.
class NatsTestClient {
 public:
  explicit NatsTestClient(const std::string& url) {
    natsOptions* options = nullptr;
    natsOptions_Create(&options);
    natsOptions_SetURL(options, url.c_str());
    natsOptions_SetMaxReconnect(options, 0);
    const natsStatus status = natsConnection_Connect(&connection_, options);
    natsOptions_Destroy(options);
    if (status != NATS_OK) {
      ADD_FAILURE() << "cannot connect to " << url << ": " << natsStatus_GetText(status);
      connection_ = nullptr;
    }
  }
  ~NatsTestClient() {
    for (auto& sub : subs_) {
      natsSubscription_Unsubscribe(sub->sub);
      natsSubscription_Destroy(sub->sub);
    }
    if (connection_) {
      natsConnection_Close(connection_);
      natsConnection_Destroy(connection_);
    }
  }
  NatsTestClient(const NatsTestClient&) = delete;
  NatsTestClient& operator=(const NatsTestClient&) = delete;

  bool ok() const { return connection_ != nullptr; }

  // The reply's bytes, or nothing after timeout.
  std::optional<std::vector<std::uint8_t>> request(const std::string& subject,
                                                   std::span<const std::uint8_t> data,
                                                   std::chrono::milliseconds timeout = 2s) {
    natsMsg* reply = nullptr;
    const natsStatus status =
        natsConnection_Request(&reply, connection_, subject.c_str(), data.data(),
                               int(data.size()), std::int64_t(timeout.count()));
    if (status != NATS_OK) return std::nullopt;
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(natsMsg_GetData(reply));
    std::vector<std::uint8_t> out(bytes, bytes + natsMsg_GetDataLength(reply));
    natsMsg_Destroy(reply);
    return out;
  }

  bool publish(const std::string& subject, std::span<const std::uint8_t> data) {
    return natsConnection_Publish(connection_, subject.c_str(), data.data(), int(data.size())) ==
           NATS_OK;
  }

  // A subscription whose messages queue up; index for next()/all().
  std::size_t subscribe(const std::string& subject) {
    auto sub = std::make_unique<Sub>();
    natsConnection_Subscribe(&sub->sub, connection_, subject.c_str(), &NatsTestClient::on_msg,
                             sub.get());
    natsConnection_Flush(connection_);
    subs_.push_back(std::move(sub));
    return subs_.size() - 1;
  }
  // The next message of subscription i, or nothing after timeout.
  std::optional<NatsReceived> next(std::size_t i, std::chrono::milliseconds timeout = 2s) {
    Sub& sub = *subs_[i];
    std::unique_lock lock(sub.mutex);
    if (!sub.ready.wait_for(lock, timeout, [&] { return !sub.queue.empty(); })) return std::nullopt;
    NatsReceived out = std::move(sub.queue.front());
    sub.queue.pop_front();
    return out;
  }
  // Everything queued on subscription i now.
  std::vector<NatsReceived> take_all(std::size_t i) {
    Sub& sub = *subs_[i];
    std::lock_guard lock(sub.mutex);
    std::vector<NatsReceived> out(std::make_move_iterator(sub.queue.begin()),
                                  std::make_move_iterator(sub.queue.end()));
    sub.queue.clear();
    return out;
  }

 private:
  struct Sub {
    natsSubscription* sub = nullptr;
    std::mutex mutex;
    std::condition_variable ready;
    std::deque<NatsReceived> queue;
  };
  static void on_msg(natsConnection*, natsSubscription*, natsMsg* msg, void* closure) {
    Sub& sub = *static_cast<Sub*>(closure);
    NatsReceived received;
    received.at = SteadyClock::now();
    received.subject = natsMsg_GetSubject(msg);
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(natsMsg_GetData(msg));
    received.data.assign(bytes, bytes + natsMsg_GetDataLength(msg));
    natsMsg_Destroy(msg);
    {
      std::lock_guard lock(sub.mutex);
      sub.queue.push_back(std::move(received));
    }
    sub.ready.notify_one();
  }
  natsConnection* connection_ = nullptr;
  std::vector<std::unique_ptr<Sub>> subs_;
};

// A received message verified as an Envelope: its buffer (kept alive by the holder) and the root.
struct VerifiedMessage {
  std::vector<std::uint8_t> buffer;
  const protocol::Envelope* envelope = nullptr;
};

inline VerifiedMessage verify_nats_message(const std::vector<std::uint8_t>& data) {
  VerifiedMessage out;
  out.buffer.resize(protocol::kWebSocketHeadroom + data.size());
  std::copy(data.begin(), data.end(), out.buffer.begin() + protocol::kWebSocketHeadroom);
  Result<const protocol::Envelope*> verified = protocol::verify_websocket_message(out.buffer);
  if (!verified) {
    ADD_FAILURE() << "a message that does not verify: " << verified.error().message;
    return out;
  }
  out.envelope = *verified;
  return out;
}

// A request's bytes: the size-prefixed envelope in builder, without its prefix.
inline std::vector<std::uint8_t> without_prefix(const flatbuffers::FlatBufferBuilder& builder) {
  const auto span = builder.GetBufferSpan();
  return std::vector<std::uint8_t>(span.begin() + 4, span.end());
}

}  // namespace inbetween::testing
