// The `inbetween` command line is one executable whose subcommands (sample, demo, serve, client,
// load, …) live in their own *_command.cpp files. Each file registers itself with a static
// CommandRegistration, so adding a command touches no other file.
//
// A subcommand reports failure by throwing CLI::RuntimeError(exit_code) after printing its error
// to stderr; main() turns that into the process exit code. Nothing else may escape a command.
#pragma once

#include <functional>
#include <vector>

#include <CLI/CLI.hpp>

namespace inbetween::tools {

using CommandSetup = std::function<void(CLI::App& app)>;

std::vector<CommandSetup>& command_registry();

struct CommandRegistration {
  explicit CommandRegistration(CommandSetup setup) {
    command_registry().push_back(std::move(setup));
  }
};

}  // namespace inbetween::tools
