// nats_failover INBETWEEN [KILLS] [CHARACTERS]: how long a takeover takes. Starts a cluster of
// three routed nats-servers and three `INBETWEEN serve --nats`, each server on its own NATS node,
// all on 127.0.0.1; creates CHARACTERS characters (through the queue group, so they spread) and
// watches each; then KILLS times SIGKILLs a random pose server (not the one killed last, which
// owns nothing yet), restarts it, and records for each
// character that moved the time from the kill to its first frame from the new owner. Prints one
// line per kill and min / median / max over the kills of the slowest character each. Stops by
// itself (every child is killed at the end); bench/nats_failover.sh builds and runs it.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "inbetween/nats/nats_client.h"

extern char** environ;

namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

pid_t spawn(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  pid_t pid = -1;
  if (posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&actions);
  return pid;
}

void kill_and_reap(pid_t pid) {
  if (pid <= 0) return;
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
}

double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: nats_failover INBETWEEN [KILLS] [CHARACTERS]\n");
    return 2;
  }
  const std::string tool = argv[1];
  const int kills = argc > 2 ? std::atoi(argv[2]) : 20;
  const int characters = argc > 3 ? std::atoi(argv[3]) : 30;
  const int base = 20000 + int(::getpid() % 20000);  // client ports base+i, routes base+10+i
  std::vector<std::string> urls;
  std::vector<pid_t> nats_pids;
  for (int i = 0; i < 3; ++i) {
    std::string routes;
    for (int j = 0; j < 3; ++j) {
      if (j == i) continue;
      routes += (routes.empty() ? "" : ",") + std::string("nats://127.0.0.1:") +
                std::to_string(base + 10 + j);
    }
    nats_pids.push_back(spawn(
        {"/usr/sbin/nats-server", "-a", "127.0.0.1", "-p", std::to_string(base + i), "--cluster",
         "nats://127.0.0.1:" + std::to_string(base + 10 + i), "--routes", routes}));
    urls.push_back("nats://127.0.0.1:" + std::to_string(base + i));
  }
  auto serve = [&](int i) {
    return spawn({tool, "serve", "--listen", "127.0.0.1:0", "--http-listen", "off", "--nats",
                  urls[std::size_t(i)], "--nats-prefix", "failover", "--log-level", "error"});
  };
  std::this_thread::sleep_for(1s);  // the routes form
  std::vector<pid_t> servers = {serve(0), serve(1), serve(2)};
  int status = 0;
  {
    inbetween::nats::NatsOptions o;
    o.servers = urls[0] + "," + urls[1] + "," + urls[2];
    o.prefix = "failover";
    o.request_timeout = inbetween::nats::Duration(2000);
    auto connected = inbetween::nats::NatsClient::connect(o);
    if (!connected) {
      std::fprintf(stderr, "nats_failover: %s\n", connected.error().message.c_str());
      status = 1;
    }
    std::vector<inbetween::nats::CharacterWatch> watches;
    const auto ready_by = Clock::now() + 20s;
    while (status == 0 && Clock::now() < ready_by && !connected->list_clips()) {
      std::this_thread::sleep_for(100ms);
    }
    std::this_thread::sleep_for(1s);  // every server's heartbeats seen: creates spread over three
    for (int c = 0; status == 0 && c < characters; ++c) {
      inbetween::client::SubscribeOptions s;
      s.clip = "DemoRig/walk";
      const std::string name = "f" + std::to_string(c);
      auto created = connected->create(s, name);
      auto watch =
          created ? connected->watch(name) : decltype(connected->watch(name))(created.error());
      if (!watch) {
        std::fprintf(stderr, "nats_failover: %s\n", watch.error().message.c_str());
        status = 1;
        break;
      }
      watches.push_back(std::move(*watch));
    }

    // One thread per watch: a frame after a resubscription is the new owner's first.
    std::mutex mutex;
    std::atomic<bool> stop{false};
    Clock::time_point killed_at{};
    std::vector<double> moved_ms;  // this kill's characters that moved
    std::vector<std::thread> threads;
    std::atomic<int> lost{0};
    for (auto& w : watches) {
      threads.emplace_back([&, watch = &w] {
        std::uint64_t seen = 0;
        while (!stop) {
          auto f = watch->next_frame(inbetween::nats::Duration(200));
          if (!f) {
            if (f.error().message.find("no frame") == std::string::npos) ++lost;
            continue;
          }
          if (watch->resubscriptions() != seen) {
            seen = watch->resubscriptions();
            const std::lock_guard lock(mutex);
            moved_ms.push_back(ms(Clock::now() - killed_at));
          }
        }
      });
    }

    std::mt19937 random(12345);
    std::vector<double> slowest;
    int last_victim = int(random() % 3);
    for (int k = 0; status == 0 && k < kills; ++k) {
      std::this_thread::sleep_for(1500ms);
      // Not the server killed last: restarted, it owns nothing until a later takeover gives it
      // characters (ownership never moves back by itself).
      const int victim = (last_victim + 1 + int(random() % 2)) % 3;
      last_victim = victim;
      {
        const std::lock_guard lock(mutex);
        moved_ms.clear();
        killed_at = Clock::now();
      }
      kill_and_reap(servers[std::size_t(victim)]);
      std::this_thread::sleep_for(1500ms);
      servers[std::size_t(victim)] = serve(victim);
      std::vector<double> moved;
      {
        const std::lock_guard lock(mutex);
        moved = moved_ms;
      }
      std::sort(moved.begin(), moved.end());
      if (moved.empty()) {
        std::printf("kill %2d: server %d owned no character\n", k + 1, victim);
        continue;
      }
      std::printf(
          "kill %2d: server %d, %zu characters moved, first frame of the new owner after "
          "%.0f … %.0f ms\n",
          k + 1, victim, moved.size(), moved.front(), moved.back());
      slowest.push_back(moved.back());
    }
    stop = true;
    for (auto& t : threads) t.join();
    if (!slowest.empty()) {
      std::sort(slowest.begin(), slowest.end());
      std::printf(
          "takeover (kill to the slowest moved character's first frame), %zu kills that "
          "moved characters: min %.0f ms, median %.0f ms, max %.0f ms; watch errors %d\n",
          slowest.size(), slowest.front(), slowest[slowest.size() / 2], slowest.back(),
          lost.load());
    }
  }
  for (pid_t p : servers) kill_and_reap(p);
  for (pid_t p : nats_pids) kill_and_reap(p);
  return status;
}
