// `inbetween serve [--library DIR|FILE…] [--listen HOST:PORT] [--tick-hz N] [--threads N]
//                  [--log-level L] [--watch] [--bvh-scale S]`: the pose server.
//
// Its first line on stdout is always
//   inbetween serve: listening on HOST:PORT (N clips, HZ Hz)
// with the port actually bound (useful with port 0), followed by how to connect. Logs go to
// stderr. SIGINT/SIGTERM shut down gracefully (exit 0); SIGHUP reloads changed library files.
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <charconv>
#include <cstdio>
#include <string>
#include <vector>

#include "command_registry.h"
#include "inbetween/loader/load_animation_file.h"
#include "inbetween/server/server.h"

namespace inbetween::tools {
namespace {

struct ServeOptions {
  std::vector<std::string> library;
  std::string listen = "127.0.0.1:7450";
  double tick_hz = 60.0;
  std::size_t threads = 1;
  std::string log_level = "info";
  bool watch = false;
  float bvh_scale = 1.0f;  // BVH files' offsets and positions are multiplied by it
  std::size_t max_connections = 256;
  std::size_t max_subscriptions = 1024;
  double idle_timeout_s = 10.0;
  double stats_interval_s = 10.0;
};

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "inbetween serve: %s\n", message.c_str());
  throw CLI::RuntimeError(1);
}

// "HOST:PORT", where HOST is a numeric IPv4 address or a bracketed IPv6 one ("[::1]:7450").
Result<std::pair<std::string, std::uint16_t>> parse_listen(const std::string& text) {
  const std::size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0) {
    return make_error("--listen wants HOST:PORT (for example 127.0.0.1:7450), got '", text, "'");
  }
  std::string host = text.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  const std::string port_text = text.substr(colon + 1);
  unsigned port = 0;
  const auto [end, ec] =
      std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (ec != std::errc() || end != port_text.data() + port_text.size() || port > 65535 ||
      port_text.empty()) {
    return make_error("--listen port must be a number from 0 to 65535, got '", port_text, "'");
  }
  return std::pair{host, std::uint16_t(port)};
}

std::string endpoint_text(const std::string& host, std::uint16_t port) {
  const bool v6 = host.find(':') != std::string::npos;
  return (v6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

void run_serve(const ServeOptions& options) {
  auto logger = spdlog::stderr_color_mt("inbetween-serve");
  const spdlog::level::level_enum level = spdlog::level::from_str(options.log_level);
  if (level == spdlog::level::off && options.log_level != "off") {
    fail("--log-level must be trace, debug, info, warn, error, critical or off; got '" +
         options.log_level + "'");
  }
  logger->set_level(level);

  Result<std::pair<std::string, std::uint16_t>> listen = parse_listen(options.listen);
  if (!listen) fail(listen.error().message);

  server::ClipLibrary library;
  if (options.library.empty()) {
    library = server::ClipLibrary::demo();
  } else {
    std::vector<std::filesystem::path> sources(options.library.begin(), options.library.end());
    std::vector<std::string> problems;
    loader::LoadOptions load_options;
    load_options.bvh.scale = options.bvh_scale;
    library = server::ClipLibrary::load(std::move(sources), problems, load_options);
    for (const std::string& problem : problems) logger->warn("{} (skipped)", problem);
  }
  if (library.size() == 0 && !options.watch) {
    fail("no clip to serve: every library file failed to load (see above)");
  }

  server::ServerConfig config;
  config.host = listen->first;
  config.port = listen->second;
  config.tick_hz = options.tick_hz;
  config.threads = options.threads;
  config.watch = options.watch;
  config.max_connections = options.max_connections;
  config.max_subscriptions_per_connection = options.max_subscriptions;
  config.idle_timeout = std::chrono::milliseconds(std::int64_t(options.idle_timeout_s * 1000.0));
  config.stats_interval =
      std::chrono::milliseconds(std::int64_t(options.stats_interval_s * 1000.0));
  config.handle_signals = true;
  config.logger = logger;
  const std::size_t clip_count = library.size();
  const std::string first_clip = clip_count ? library.clips().front()->name : "CLIP";
  Result<std::unique_ptr<server::Server>> server =
      server::Server::create(std::move(config), std::move(library));
  if (!server) fail(server.error().message);

  const std::string where = endpoint_text((*server)->host(), (*server)->port());
  std::printf("inbetween serve: listening on %s (%zu clips, %g Hz)\n", where.c_str(), clip_count,
              options.tick_hz);
  std::printf("connect with:  inbetween client list --server %s\n", where.c_str());
  std::printf("               inbetween client watch %s --server %s --count 3\n",
              first_clip.c_str(), where.c_str());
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
  cmd->add_option("--listen", options->listen, "HOST:PORT to listen on (port 0: any free port)")
      ->capture_default_str();
  cmd->add_option("--tick-hz", options->tick_hz, "Ticks per second")
      ->check(CLI::Range(0.001, 10000.0))
      ->capture_default_str();
  cmd->add_option("--threads", options->threads, "Threads for each tick's batch evaluation")
      ->check(CLI::Range(1, 256))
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
  cmd->add_option("--max-connections", options->max_connections, "Connection limit")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-subscriptions", options->max_subscriptions,
                  "Subscription limit per connection")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--idle-timeout", options->idle_timeout_s,
                  "Seconds a client with data waiting may take nothing before it is dropped")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--stats-interval", options->stats_interval_s, "Seconds between stats log lines")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->callback([options] { run_serve(*options); });
});

}  // namespace
}  // namespace inbetween::tools
