// `inbetween load`: the load generator (see clients/load). Prints a live progress line on a
// terminal and a final summary (text, or one JSON object with --json). SIGINT (Ctrl-C) or
// SIGTERM ends the measurement early: the summary of the time measured so far is printed all the
// same, marked interrupted, with exit status 0.
// `inbetween load --nats URL[,URL…] [--nats-prefix P] --characters N --watchers-per-character M`
// loads a cluster on NATS instead (clients/nats, nats_load.h): N characters created through the
// servers' queue group, M watchers of each over --connections NATS connections; the summary has
// the same format (connections are the watchers' NATS connections, subscriptions the watchers).
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <string>

#include "command_registry.h"
#include "inbetween/load/load_generator.h"
#include "inbetween/nats/nats_load.h"
#include "inbetween/protocol/host_port.h"

namespace inbetween::tools {
namespace {

struct LoadArgs {
  std::string server = "127.0.0.1:7450";
  load::LoadOptions options;
  std::string clips;
  std::string encoding = "float32";
  bool json = false;
  std::string nats;  // set: load the cluster on NATS at these URLs instead of --server
  std::string nats_prefix = "inbetween";
  int characters = 1;
  int watchers_per_character = 1;
};

// "HOST:PORT" into options (the parser every command shares); false with a message on stderr.
// A ws://HOST:PORT/PATH server is the viewer port's WebSocket (serve --http-listen).
bool parse_server(const std::string& text, load::LoadOptions& options) {
  std::string host_port = text;
  if (text.starts_with("ws://")) {
    const std::size_t slash = text.find('/', 5);
    host_port = text.substr(5, slash == std::string::npos ? std::string::npos : slash - 5);
    options.websocket_path = slash == std::string::npos ? "/ws" : text.substr(slash);
  }
  Result<protocol::HostPort> address = protocol::parse_host_port(host_port);
  if (!address) {
    std::fprintf(stderr, "inbetween load: --server: %s\n", address.error().message.c_str());
    return false;
  }
  options.host = address->host;
  options.port = address->port;
  return true;
}

// Set by the signal handler (a lock-free atomic store is async-signal-safe), read by the
// generator every 50 ms.
std::atomic<bool> interrupted{false};
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void on_stop_signal(int) { interrupted.store(true, std::memory_order_relaxed); }

// Routes SIGINT and SIGTERM to the flag while it lives, and restores what was there before.
class StopOnSignals {
 public:
  StopOnSignals() {
    struct sigaction action = {};
    action.sa_handler = on_stop_signal;
    action.sa_flags = SA_RESETHAND;  // a second Ctrl-C ends the process at once
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, &previous_int_);
    sigaction(SIGTERM, &action, &previous_term_);
  }
  ~StopOnSignals() {
    sigaction(SIGINT, &previous_int_, nullptr);
    sigaction(SIGTERM, &previous_term_, nullptr);
  }
  StopOnSignals(const StopOnSignals&) = delete;
  StopOnSignals& operator=(const StopOnSignals&) = delete;

 private:
  struct sigaction previous_int_ = {};
  struct sigaction previous_term_ = {};
};

// The options of a NATS run, from the same arguments as a TCP one.
nats::NatsLoadOptions nats_options(const LoadArgs& args) {
  nats::NatsLoadOptions o;
  o.servers = args.nats;
  o.prefix = args.nats_prefix;
  o.characters = args.characters;
  o.watchers_per_character = args.watchers_per_character;
  o.connections = args.options.connections;
  o.clips = args.options.clips;
  o.compact = args.options.compact;
  o.seconds = args.options.seconds;
  o.warmup_s = args.options.warmup_s;
  o.connect_timeout_s = args.options.connect_timeout_s;
  o.max_message_bytes = args.options.max_message_bytes;
  o.stop = args.options.stop;
  return o;
}

void run(const LoadArgs& args_in) {
  LoadArgs args = args_in;
  if (args.nats.empty() && !parse_server(args.server, args.options)) throw CLI::RuntimeError(1);
  std::size_t start = 0;
  while (!args.clips.empty() && start <= args.clips.size()) {
    const std::size_t comma = std::min(args.clips.find(',', start), args.clips.size());
    if (comma > start) args.options.clips.push_back(args.clips.substr(start, comma - start));
    start = comma + 1;
  }
  const bool terminal = isatty(STDERR_FILENO) != 0;
  // Only a terminal gets a progress line: without one the generator skips the work of a report
  // (a percentile over the last second's frames) that would compete with what it measures.
  std::function<void(const load::Progress&)> progress;
  if (terminal) progress = [](const load::Progress& p) {
    std::fprintf(stderr, "\r%6.1f s  %9.0f frames/s  dropped %llu  p99 %.2f ms   ", p.elapsed_s,
                 p.frames_per_second, (unsigned long long)p.dropped, p.latency_p99_ms);
    std::fflush(stderr);
  };
  interrupted = false;
  args.options.stop = &interrupted;
  Result<load::LoadReport> report = [&] {
    const StopOnSignals stop_on_signals;
    return args.nats.empty() ? load::run_load(args.options, progress)
                             : nats::run_nats_load(nats_options(args), progress);
  }();
  if (terminal) std::fprintf(stderr, "\n");
  if (!report) {
    std::fprintf(stderr, "inbetween load: %s\n", report.error().message.c_str());
    throw CLI::RuntimeError(1);
  }
  const std::string out = args.json ? load::to_json(*report) + "\n" : load::to_text(*report);
  std::fputs(out.c_str(), stdout);
}

const CommandRegistration kRegistration{[](CLI::App& app) {
  auto args = std::make_shared<LoadArgs>();
  CLI::App* cmd = app.add_subcommand(
      "load", "Load-test a server: many connections and subscriptions, then frame rate, drops, "
              "latency and bandwidth");
  CLI::Option* server =
      cmd->add_option("--server", args->server,
                      "HOST:PORT of the server, or ws://HOST:PORT/ws for its WebSocket")
          ->capture_default_str();
  cmd->add_option("--nats", args->nats,
                  "NATS URL(s) of a cluster (nats://HOST:PORT, comma-separated), instead of "
                  "--server")
      ->excludes(server);
  cmd->add_option("--nats-prefix", args->nats_prefix, "the cluster's subject prefix")
      ->needs("--nats")
      ->capture_default_str();
  cmd->add_option("--characters", args->characters, "with --nats: characters to create")
      ->needs("--nats")
      ->check(in_range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--watchers-per-character", args->watchers_per_character,
                  "with --nats: NATS subscriptions to each character's frames")
      ->needs("--nats")
      ->check(in_range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--connections", args->options.connections,
                  "TCP connections to open (with --nats: NATS connections the watchers share)")
      ->check(in_range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--subscriptions-per-connection", args->options.subscriptions_per_connection,
                  "subscriptions on each connection")
      ->excludes("--nats")
      ->check(in_range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--clips", args->clips,
                  "comma-separated clip names, used round-robin (default: every clip listed)");
  cmd->add_option("--seconds", args->options.seconds, "measured seconds (after the warm-up)")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--warmup", args->options.warmup_s, "seconds not measured after subscribing")
      ->check(non_negative())
      ->capture_default_str();
  cmd->add_option("--encoding", args->encoding,
                  "frame encoding to subscribe with: float32 or compact (protocol 1.3)")
      ->check(CLI::IsMember({"float32", "compact"}))
      ->capture_default_str();
  cmd->add_option("--threads", args->options.threads,
                  "threads receiving frames (connections spread over them)")
      ->excludes("--nats")
      ->check(in_range(1, 64))
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "print the summary as one JSON object");
  cmd->callback([args] {
    args->options.compact = args->encoding == "compact";
    run(*args);
  });
}};

}  // namespace
}  // namespace inbetween::tools
