// The `inbetween` command line is one executable whose subcommands (sample, demo, serve, client,
// load, …) live in their own *_command.cpp files. Each file registers itself with a static
// CommandRegistration, so adding a command touches no other file.
//
// A subcommand reports failure by throwing CLI::RuntimeError(exit_code) after printing its error
// to stderr; main() turns that into the process exit code. Nothing else may escape a command.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "cli_checks.h"

namespace inbetween::tools {

using CommandSetup = std::function<void(CLI::App& app)>;

std::vector<CommandSetup>& command_registry();

// The subcommand `name` of parent, created with description when no file has made it yet (for
// commands split over files, such as `client list|watch` and `client record|replay`).
inline CLI::App* find_or_add_subcommand(CLI::App& parent, const std::string& name,
                                        const std::string& description) {
  for (CLI::App* sub : parent.get_subcommands({})) {
    if (sub->get_name() == name) return sub;
  }
  CLI::App* sub = parent.add_subcommand(name, description);
  sub->require_subcommand(1);
  return sub;
}

struct CommandRegistration {
  explicit CommandRegistration(CommandSetup setup) {
    command_registry().push_back(std::move(setup));
  }
};

}  // namespace inbetween::tools
