// `inbetween load`: the load generator (see clients/load). Prints a live progress line on a
// terminal and a final summary (text, or one JSON object with --json).
#include <unistd.h>

#include <cstdio>
#include <string>

#include "command_registry.h"
#include "inbetween/load/load_generator.h"

namespace inbetween::tools {
namespace {

struct LoadArgs {
  std::string server = "127.0.0.1:7450";
  load::LoadOptions options;
  std::string clips;
  bool json = false;
};

// "HOST:PORT" into options; false with a message on stderr when it is not one.
bool parse_server(const std::string& text, load::LoadOptions& options) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) {
    std::fprintf(stderr, "inbetween load: --server wants HOST:PORT, got '%s'\n", text.c_str());
    return false;
  }
  try {
    std::size_t used = 0;
    const int port = std::stoi(text.substr(colon + 1), &used);
    if (used != text.size() - colon - 1 || port < 1 || port > 65535) throw std::out_of_range("");
    options.port = static_cast<std::uint16_t>(port);
  } catch (const std::exception&) {
    std::fprintf(stderr, "inbetween load: bad port in --server '%s'\n", text.c_str());
    return false;
  }
  options.host = text.substr(0, colon);
  if (options.host.size() > 2 && options.host.front() == '[' && options.host.back() == ']') {
    options.host = options.host.substr(1, options.host.size() - 2);
  }
  return true;
}

void run(const LoadArgs& args_in) {
  LoadArgs args = args_in;
  if (!parse_server(args.server, args.options)) throw CLI::RuntimeError(2);
  std::size_t start = 0;
  while (!args.clips.empty() && start <= args.clips.size()) {
    const std::size_t comma = std::min(args.clips.find(',', start), args.clips.size());
    if (comma > start) args.options.clips.push_back(args.clips.substr(start, comma - start));
    start = comma + 1;
  }
  const bool terminal = isatty(STDERR_FILENO) != 0;
  auto progress = [&](const load::Progress& p) {
    if (!terminal) return;
    std::fprintf(stderr, "\r%6.1f s  %9.0f frames/s  dropped %llu  p99 %.2f ms   ", p.elapsed_s,
                 p.frames_per_second, (unsigned long long)p.dropped, p.latency_p99_ms);
    std::fflush(stderr);
  };
  Result<load::LoadReport> report = load::run_load(args.options, progress);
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
  cmd->add_option("--server", args->server, "HOST:PORT of the server")->capture_default_str();
  cmd->add_option("--connections", args->options.connections, "TCP connections to open")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--subscriptions-per-connection", args->options.subscriptions_per_connection,
                  "subscriptions on each connection")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--clips", args->clips,
                  "comma-separated clip names, used round-robin (default: every clip listed)");
  cmd->add_option("--seconds", args->options.seconds, "measured seconds (after the warm-up)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--warmup", args->options.warmup_s, "seconds not measured after subscribing")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_flag("--json", args->json, "print the summary as one JSON object");
  cmd->callback([args] { run(*args); });
}};

}  // namespace
}  // namespace inbetween::tools
