// `inbetween`: every subcommand of the product in one executable (see command_registry.h).
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>

#include "command_registry.h"

namespace inbetween::tools {
std::vector<CommandSetup>& command_registry() {
  static std::vector<CommandSetup> registry;
  return registry;
}
}  // namespace inbetween::tools

int main(int argc, char** argv) {
  CLI::App app{"Inbetween: a real-time animation runtime service for game engines", "inbetween"};
  app.require_subcommand(1);
  for (const auto& setup : inbetween::tools::command_registry()) setup(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "inbetween: %s\n", e.what());
    return 1;
  }
  return 0;
}
