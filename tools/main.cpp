// `inbetween`: every subcommand of the product in one executable (see command_registry.h).
//
// Exit status, the same for every subcommand: 0 on success (and for --help, help, --version),
// 1 for any error — a wrong option or value as much as a file that fails to load or a server
// that cannot be reached. The error is one line on stderr that names what was wrong.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>

#include "command_registry.h"
#include "inbetween/protocol/wire.h"

namespace inbetween::tools {
std::vector<CommandSetup>& command_registry() {
  static std::vector<CommandSetup> registry;
  return registry;
}

namespace {

std::string version_text() {
  return "inbetween " INBETWEEN_VERSION " (protocol " + std::to_string(protocol::kProtocolMajor) +
         "." + std::to_string(protocol::kProtocolMinor) + ")";
}

// `inbetween help [COMMAND…]`: the help of the whole tool or of one (sub)command.
void add_help_command(CLI::App& app, std::vector<std::string>& topic) {
  CLI::App* help = app.add_subcommand("help", "Show help for the tool or for one command");
  help->add_option("command", topic, "A command, e.g. serve or client watch");
  help->callback([&app, &topic] {
    CLI::App* target = &app;
    for (const std::string& name : topic) {
      CLI::App* sub = nullptr;
      for (CLI::App* candidate : target->get_subcommands({})) {
        if (candidate->get_name() == name) sub = candidate;
      }
      if (sub == nullptr) {
        std::fprintf(stderr, "inbetween help: no command '%s'; `inbetween help` lists them\n",
                     name.c_str());
        throw CLI::RuntimeError(1);
      }
      target = sub;
    }
    // Through the formatter: App::help() would show the selected subcommand, `help` itself.
    std::string name = "inbetween";
    for (const std::string& part : topic) name += " " + part;
    std::fputs(target->get_formatter()->make_help(target, name, CLI::AppFormatMode::Normal).c_str(),
               stdout);
  });
}

}  // namespace
}  // namespace inbetween::tools

int main(int argc, char** argv) {
  using namespace inbetween::tools;
  CLI::App app{"Inbetween: a real-time animation runtime service for game engines", "inbetween"};
  app.set_version_flag("--version", version_text(), "Print the version and exit");
  app.require_subcommand(1);
  std::vector<std::string> help_topic;
  add_help_command(app, help_topic);
  for (const auto& setup : command_registry()) setup(app);
  // CLI11 would answer an unknown command with "A subcommand is required": name it instead.
  if (argc > 1 && argv[1][0] != '-') {
    const auto commands = app.get_subcommands({});
    const bool known = std::any_of(commands.begin(), commands.end(),
                                   [&](const CLI::App* c) { return c->get_name() == argv[1]; });
    if (!known) {
      std::fprintf(stderr, "inbetween: no command '%s'; `inbetween help` lists them\n", argv[1]);
      return 1;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::RuntimeError& e) {
    // A command that failed has printed its error already.
    return e.get_exit_code() == 0 ? 0 : 1;
  } catch (const CLI::ParseError& e) {
    // A wrong command line: CLI11's message (it names the option), then where to read more.
    std::fprintf(stderr, "inbetween: %s\nrun `inbetween help` or `inbetween COMMAND --help` for usage\n",
                 e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "inbetween: %s\n", e.what());
    return 1;
  }
  return 0;
}
