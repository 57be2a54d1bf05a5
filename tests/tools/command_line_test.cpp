// The command line as a new user meets it (issue 9): `--version` and `help` exist, every error
// exits 1 with one line naming what was wrong (no CLI11 codes 105/106/109, no 300-digit ranges),
// `serve --listen` takes the same HOST:PORT spellings as the clients, and the start-up hints can
// be pasted into a shell as they are.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "inbetween/protocol/wire.h"
#include "support/run_command.h"
#include "support/temp_dir.h"

namespace inbetween::testing {
namespace {

// Runs `inbetween ARGS` with stderr folded into the output.
CommandResult inbetween(const std::string& args) {
  return run_command(std::string(INBETWEEN_TOOL) + " " + args + " 2>&1");
}

// Runs `inbetween serve ARGS` for about a second, then stops it with SIGINT (a graceful exit).
CommandResult serve_briefly(const std::string& args) {
  return run_command("timeout --foreground --preserve-status -s INT 1.5 " + std::string(INBETWEEN_TOOL) + " serve " + args +
                     " 2>&1");
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(CommandLine, VersionNamesTheToolAndTheProtocol) {
  const CommandResult r = inbetween("--version");
  EXPECT_EQ(r.exit_code, 0);
  const std::string protocol = "(protocol " + std::to_string(protocol::kProtocolMajor) + "." +
                               std::to_string(protocol::kProtocolMinor) + ")";
  EXPECT_EQ(r.out, "inbetween 0.1.0 " + protocol + "\n");
}

TEST(CommandLine, HelpListsTheCommandsAndShowsOneCommand) {
  const CommandResult all = inbetween("help");
  EXPECT_EQ(all.exit_code, 0);
  for (const char* command : {"serve", "sample", "client", "load", "demo"}) {
    EXPECT_TRUE(contains(all.out, command)) << command << " missing from:\n" << all.out;
  }
  const CommandResult watch = inbetween("help client watch");
  EXPECT_EQ(watch.exit_code, 0);
  EXPECT_TRUE(contains(watch.out, "--count")) << watch.out;
  const CommandResult unknown = inbetween("help nonsense");
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_TRUE(contains(unknown.out, "no command 'nonsense'")) << unknown.out;
}

TEST(CommandLine, EveryErrorExitsOneWithAReadableMessage) {
  struct Case {
    const char* args;
    const char* says;
  };
  const Case cases[] = {
      {"", "A subcommand is required"},
      {"frobnicate", "no command 'frobnicate'"},
      {"serve --no-such-flag", "--no-such-flag"},
      {"serve --tick-hz 0", "--tick-hz: must be from 0.001 to 10000 (got 0)"},
      {"serve --threads 0", "--threads: must be from 1 to 256 (got 0)"},
      {"serve --idle-timeout 0", "--idle-timeout: must be greater than 0 (got 0)"},
      {"serve --tick-hz fast", "expected a number, got 'fast'"},
      {"client record DemoRig/walk --seconds 0 --out x.rec", "--seconds: must be greater than 0 (got 0)"},
      {"load --connections 0", "--connections: must be from 1 to 100000 (got 0)"},
      {"serve --listen nonsense", "--listen wants HOST:PORT"},
      {"serve --listen 127.0.0.1:99999", "port must be a number from 0 to 65535"},
      {"client list --server localhost", "expected HOST:PORT"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const CommandResult r = inbetween(c.args);
    EXPECT_EQ(r.exit_code, 1) << r.out;
    EXPECT_TRUE(contains(r.out, c.says)) << r.out;
    // CLI11's own range text printed bounds with %f: 1.797693e308 as 309 digits.
    EXPECT_FALSE(contains(r.out, "179769313")) << r.out;
    EXPECT_FALSE(contains(r.out, "0.000000")) << r.out;
  }
}

TEST(CommandLine, ServeTakesAHostNameAndPrintsHintsThatRunAsPasted) {
  const CommandResult r = serve_briefly("--listen localhost:0");
  EXPECT_EQ(r.exit_code, 0) << r.out;
  const std::size_t at = r.out.find("listening on 127.0.0.1:");
  ASSERT_NE(at, std::string::npos) << r.out;
  // "connect with:  /abs/path/inbetween client list --server 127.0.0.1:PORT"
  const std::string marker = "connect with:  ";
  const std::size_t hint = r.out.find(marker);
  ASSERT_NE(hint, std::string::npos) << r.out;
  const std::string command = r.out.substr(hint + marker.size(),
                                           r.out.find(' ', hint + marker.size()) -
                                               (hint + marker.size()));
  EXPECT_TRUE(std::filesystem::path(command).is_absolute()) << command;
  EXPECT_TRUE(std::filesystem::equivalent(command, INBETWEEN_TOOL)) << command;
  EXPECT_FALSE(contains(r.out, "no authentication")) << r.out;
}

TEST(CommandLine, ServeWarnsWhenOtherMachinesCanReachIt) {
  // Bound for about a second; nothing connects.
  const CommandResult r = serve_briefly("--listen 0.0.0.0:0");
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "reachable from other machines: the server has no authentication"))
      << r.out;
}

TEST(CommandLine, ServeSaysWhenALibraryFolderHoldsNoFile) {
  const TempDir dir;
  std::filesystem::create_directories(dir.path() / "models" / "empty");
  const CommandResult r = inbetween("serve --listen 127.0.0.1:0 --library " +
                                    (dir.path() / "models").string());
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "no clip to serve: no .gltf/.glb/.bvh file under " +
                                  (dir.path() / "models").string()))
      << r.out;
  EXPECT_FALSE(contains(r.out, "see above")) << r.out;
}

}  // namespace
}  // namespace inbetween::testing
