// `inbetween serve [--library DIR|FILE…] [--listen HOST:PORT|off] [--tick-hz N] [--threads N]
//                  [--log-level L] [--watch] [--bvh-scale S] [--nats URL[,URL…]]
//                  [--nats-prefix P]`: the pose server (and, with --nats, a node of a cluster).
//
// Its first line on stdout is always
//   inbetween serve: listening on HOST:PORT (N clips, HZ Hz)
// with the port actually bound (useful with port 0), followed by how to connect; with
// `--listen off` (a NATS-only node) it is
//   inbetween serve: no TCP port (--listen off), clients through NATS only (N clips, HZ Hz) Logs go to
// stderr. SIGINT/SIGTERM shut down gracefully (exit 0); SIGHUP reloads changed library files.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <filesystem>
#include <cstdio>
#include <string>
#include <vector>

#include "command_registry.h"
#include "inbetween/loader/load_animation_file.h"
#include "inbetween/log_escape.h"
#include "inbetween/protocol/host_port.h"
#include "inbetween/server/server.h"

namespace inbetween::tools {
namespace {

struct ServeOptions {
  std::vector<std::string> library;
  std::string listen = "127.0.0.1:7450";
  // Empty: the default, 127.0.0.1:7451 (port 0 when --listen asks for port 0), and a port in use
  // is a warning rather than an error.
  std::string http_listen;
  std::string web_root;
  double tick_hz = 60.0;
  std::size_t threads = 1;
  std::string log_level = "info";
  bool watch = false;
  float bvh_scale = 1.0f;  // BVH files' offsets and positions are multiplied by it
  bool allow_external_resources = false;  // glTF buffers may name files outside their folder
  std::size_t max_connections = 256;
  std::size_t max_subscriptions = 1024;
  double idle_timeout_s = 10.0;
  server::ServerConfig limits;  // the per-peer limits and budgets, at their defaults
  double request_timeout_s = 30.0;
  double stats_interval_s = 10.0;
  // (1.5) The NATS cluster to join: its URLs, comma-separated; empty: none.
  std::string nats;
  std::string nats_prefix = "inbetween";
};

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "inbetween serve: %s\n", message.c_str());
  throw CLI::RuntimeError(1);
}

// How to run this very binary again, for the hints printed at start-up: its absolute path, so a
// hint pasted into a shell works whether or not `inbetween` is on PATH.
std::string self_command() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("inbetween") : self.string();
}

// The built viewer beside this binary: build/X/tools/inbetween serves build/X/clients/web/dist.
std::filesystem::path default_web_root() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  return self.parent_path().parent_path() / "clients" / "web" / "dist";
}

void run_serve(const ServeOptions& options) {
  auto logger = spdlog::stderr_color_mt("inbetween-serve");
  const spdlog::level::level_enum level = spdlog::level::from_str(options.log_level);
  if (level == spdlog::level::off && options.log_level != "off") {
    fail("--log-level must be trace, debug, info, warn, error, critical or off; got '" +
         options.log_level + "'");
  }
  logger->set_level(level);

  // `off`: no TCP port (a NATS-only node); the viewer's default port is then the usual one.
  const bool tcp = options.listen != "off";
  Result<protocol::HostPort> listen = protocol::parse_host_port(
      tcp ? options.listen : std::string("127.0.0.1:7450"), protocol::PortZero::kAllow);
  if (!listen) fail("--listen wants HOST:PORT or off: " + listen.error().message);

  server::ClipLibrary library;
  if (options.library.empty()) {
    library = server::ClipLibrary::demo();
  } else {
    std::vector<std::filesystem::path> sources(options.library.begin(), options.library.end());
    std::vector<std::string> problems;
    loader::LoadOptions load_options;
    load_options.bvh.scale = options.bvh_scale;
    load_options.gltf.allow_external_resources = options.allow_external_resources;
    library = server::ClipLibrary::load(std::move(sources), problems, load_options);
    for (const std::string& problem : problems) {
      logger->warn("{} (skipped)", escape_for_log(problem));
    }
    if (library.size() == 0 && !options.watch) {
      // One problem is the whole story ("no .gltf/.glb file under DIR"); more are listed above.
      fail(problems.size() == 1 ? "no clip to serve: " + escape_for_log(problems.front())
           : problems.empty()   ? "no clip to serve: the library files hold no animation"
                                : "no clip to serve: no library file loaded (see above)");
    }
  }

  server::ServerConfig config;
  config.host = listen->host;
  config.port = listen->port;
  config.tcp = tcp;
  config.tick_hz = options.tick_hz;
  config.threads = options.threads;
  config.watch = options.watch;
  config.max_connections = options.max_connections;
  config.max_subscriptions_per_connection = options.max_subscriptions;
  config.idle_timeout = std::chrono::milliseconds(std::int64_t(options.idle_timeout_s * 1000.0));
  config.request_timeout =
      std::chrono::milliseconds(std::int64_t(options.request_timeout_s * 1000.0));
  config.max_connections_per_peer = options.limits.max_connections_per_peer;
  config.reserved_connections = options.limits.reserved_connections;
  config.max_subscriptions = options.limits.max_subscriptions;
  config.max_subscriptions_per_peer = options.limits.max_subscriptions_per_peer;
  config.max_joints_per_tick = options.limits.max_joints_per_tick;
  config.max_joints_per_tick_per_peer = options.limits.max_joints_per_tick_per_peer;
  config.max_bytes_per_second_per_peer = options.limits.max_bytes_per_second_per_peer;
  config.stats_interval =
      std::chrono::milliseconds(std::int64_t(options.stats_interval_s * 1000.0));
  if (options.http_listen != "off") {
    const bool explicit_http = !options.http_listen.empty();
    const std::string wanted =
        explicit_http ? options.http_listen
                      : std::string("127.0.0.1:") + (listen->port == 0 ? "0" : "7451");
    Result<protocol::HostPort> http = protocol::parse_host_port(wanted, protocol::PortZero::kAllow);
    if (!http) fail("--http-listen wants HOST:PORT or off: " + http.error().message);
    config.http = true;
    config.http_required = explicit_http;
    config.http_host = http->host;
    config.http_port = http->port;
    config.web_root =
        options.web_root.empty() ? default_web_root() : std::filesystem::path(options.web_root);
  }
  if (!options.nats.empty()) {
    std::string::size_type begin = 0;
    while (begin <= options.nats.size()) {
      const std::string::size_type end =
          std::min(options.nats.find(',', begin), options.nats.size());
      const std::string url = options.nats.substr(begin, end - begin);
      if (url.empty()) {
        fail("--nats wants URL[,URL…] with no empty entry, got '" + options.nats + "'");
      }
      config.nats_servers.push_back(url);
      begin = end + 1;
    }
    config.nats_prefix = options.nats_prefix;
  }
  config.handle_signals = true;
  config.logger = logger;
  const std::size_t clip_count = library.size();
  const std::string first_clip = clip_count ? library.clips().front()->name : "CLIP";
  Result<std::unique_ptr<server::Server>> server =
      server::Server::create(std::move(config), std::move(library));
  if (!server) fail(server.error().message);

  const std::string where = protocol::host_port_text((*server)->host(), (*server)->port());
  if (!(*server)->loopback_only()) {
    logger->warn("listening on {}, reachable from other machines: the server has no "
                 "authentication, so anyone who can reach it may subscribe and read every clip",
                 where);
  }
  const std::string self = self_command();
  if (tcp) {
    std::printf("inbetween serve: listening on %s (%zu clips, %g Hz)\n", where.c_str(),
                clip_count, options.tick_hz);
    std::printf("connect with:  %s client list --server %s\n", self.c_str(), where.c_str());
    std::printf("               %s client watch %s --server %s --count 3\n", self.c_str(),
                first_clip.c_str(), where.c_str());
  } else {
    std::printf("inbetween serve: no TCP port (--listen off), clients through NATS only (%zu "
                "clips, %g Hz)\n",
                clip_count, options.tick_hz);
    std::printf("connect with:  %s client list --nats %s --nats-prefix %s\n", self.c_str(),
                options.nats.c_str(), options.nats_prefix.c_str());
  }
  if ((*server)->http_port() != 0) {
    const std::string viewer =
        protocol::host_port_text((*server)->http_host(), (*server)->http_port());
    std::printf("viewer:        http://%s/  (WebSocket: ws://%s/ws)\n", viewer.c_str(),
                viewer.c_str());
  }
  if (!options.nats.empty()) {
    std::printf("NATS:          %s, subjects %s.* (schema/README.md, \"A cluster on NATS\")\n",
                options.nats.c_str(), options.nats_prefix.c_str());
  }
  std::printf("stop with Ctrl-C; the protocol is described in schema/README.md\n");
  std::fflush(stdout);
  (*server)->run();
}

const CommandRegistration registration([](CLI::App& app) {
  auto options = std::make_shared<ServeOptions>();
  CLI::App* cmd = app.add_subcommand("serve", "Serve the clip library over TCP (the pose server)");
  cmd->add_option("--library", options->library,
                  "glTF (.gltf/.glb) and BVH (.bvh) files and directories of them; default: "
                  "the demo library")
      ->expected(1, -1);
  cmd->add_option("--http-listen", options->http_listen,
                  "HOST:PORT of the viewer's HTTP port: the viewer page, /library/FILE-STEM, "
                  "the protocol over WebSocket at /ws, /metrics for Prometheus, /healthz and "
                  "/readyz; off disables it (default: 127.0.0.1:7451, or a free port when "
                  "--listen's port is 0)");
  cmd->add_option("--web-root", options->web_root,
                  "Folder of the viewer's files (default: the build's clients/web/dist)");
  cmd->add_option("--listen", options->listen,
                  "HOST:PORT to listen on (port 0: any free port), or off for none (with --nats: "
                  "a node whose clients all come through NATS)")
      ->capture_default_str();
  cmd->add_option("--tick-hz", options->tick_hz, "Ticks per second")
      ->check(in_range(0.001, 10000.0))
      ->capture_default_str();
  cmd->add_option("--threads", options->threads, "Threads for each tick's batch evaluation")
      ->check(in_range(1, 256))
      ->capture_default_str();
  cmd->add_option("--log-level", options->log_level,
                  "trace, debug, info, warn, error, critical or off")
      ->capture_default_str();
  cmd->add_flag("--watch", options->watch, "Reload library files when they change");
  cmd->add_option("--bvh-scale", options->bvh_scale,
                  "BVH files: multiply offsets and positions by this (0.01: centimetres to "
                  "metres)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--allow-external-resources", options->allow_external_resources,
                "Let a glTF's buffer URIs name files outside its folder (trusted libraries only: "
                "a library file could otherwise stream any file the server can read)");
  cmd->add_option("--max-connections", options->max_connections, "Connection limit")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--max-subscriptions", options->max_subscriptions,
                  "Subscription limit per connection")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--idle-timeout", options->idle_timeout_s,
                  "Seconds a client with data waiting may take nothing before it is dropped")
      ->check(positive())
      ->capture_default_str();
  // Per-peer limits and budgets (a peer is a remote address); docs/RELIABILITY.md explains each.
  server::ServerConfig& limits = options->limits;
  cmd->add_option("--max-peer-connections", limits.max_connections_per_peer,
                  "Connections one address may hold")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--reserved-connections", limits.reserved_connections,
                  "Connection slots kept for addresses that hold none")
      ->check(non_negative())
      ->capture_default_str();
  cmd->add_option("--max-server-subscriptions", limits.max_subscriptions,
                  "Subscriptions of all clients together")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--max-peer-subscriptions", limits.max_subscriptions_per_peer,
                  "Subscriptions one address may hold")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--max-joints-per-tick", limits.max_joints_per_tick,
                  "Joints all subscriptions together may cost per tick")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--max-peer-joints-per-tick", limits.max_joints_per_tick_per_peer,
                  "Joints one address's subscriptions may cost per tick")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--max-peer-bytes-per-second", limits.max_bytes_per_second_per_peer,
                  "Estimated frame bytes per second one address's subscriptions may cost")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--request-timeout", options->request_timeout_s,
                  "Seconds a connection with no subscription may send nothing (a Ping counts)")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--stats-interval", options->stats_interval_s, "Seconds between stats log lines")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--nats", options->nats,
                  "Join a NATS cluster at URL[,URL…] (nats://HOST:PORT): serve characters on "
                  "PREFIX.create and publish their frames (schema/README.md, \"A cluster on "
                  "NATS\")");
  cmd->add_option("--nats-prefix", options->nats_prefix,
                  "The cluster's subject prefix (one token: letters, digits, '-', '_')")
      ->capture_default_str();
  cmd->callback([options] { run_serve(*options); });
});

}  // namespace
}  // namespace inbetween::tools
