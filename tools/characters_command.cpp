// `inbetween characters`: the networked-characters example. Drives one character per clip from a
// subscription, plays them a fixed delay behind the server through interpolation buffers at a
// render rate of its own, prints a status line a second and a summary, and says when a buffer
// ran dry. With --states A,B,C (protocol 1.4) it runs --characters N characters through a state
// machine instead: each holds a state --hold-s seconds, then asks the server for a crossfade of
// --crossfade-s seconds to the next state's clip, and says so on a line of its own.
#include <cstdio>
#include <thread>

#include "command_registry.h"
#include "inbetween/characters/character_driver.h"

namespace inbetween::tools {
namespace {

struct CharactersArgs {
  std::string server = "127.0.0.1:7450";
  std::vector<std::string> clips;
  double delay_ms = 100.0;
  double render_hz = 60.0;
  double seconds = 10.0;
  std::vector<std::string> states;
  std::size_t characters = 3;
  double hold_s = 2.0;
  double crossfade_s = 0.4;
};

void run(const CharactersArgs& args) {
  auto fail = [](const std::string& message) {
    std::fprintf(stderr, "inbetween characters: %s\n", message.c_str());
    throw CLI::RuntimeError(1);
  };
  client::ClientOptions client_options;
  client_options.client_name = "inbetween-characters";
  Result<client::Client> connected = client::Client::connect(args.server, client_options);
  if (!connected) fail(connected.error().message);
  client::Client client = std::move(*connected);

  if (args.clips.empty() == args.states.empty()) fail("give either --clips or --states");
  characters::CharacterOptions options;
  options.clips = args.clips;
  options.delay_s = args.delay_ms * 1e-3;
  for (const std::string& clip : args.states) options.states.push_back({clip, args.hold_s});
  options.characters = args.characters;
  options.crossfade_s = args.crossfade_s;
  Result<characters::CharacterDriver> started = characters::CharacterDriver::start(client, options);
  if (!started) fail(started.error().message);
  characters::CharacterDriver driver = std::move(*started);

  using Clock = std::chrono::steady_clock;
  const auto frame_period = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(1.0 / args.render_hz));
  const Clock::time_point start = Clock::now();
  const Clock::time_point end = start + std::chrono::duration_cast<Clock::duration>(
                                            std::chrono::duration<double>(args.seconds));
  Clock::time_point next_status = start + std::chrono::seconds(1);
  std::vector<characters::PlayoutState> previous(driver.characters().size());
  std::vector<std::size_t> transitions_seen(driver.characters().size(), 0);
  for (Clock::time_point frame = start; frame < end; frame += frame_period) {
    std::this_thread::sleep_until(frame);
    if (Status s = driver.update(Clock::now()); !s) fail(s.error().message);
    for (std::size_t i = 0; i < driver.characters().size(); ++i) {
      const characters::Character& c = driver.characters()[i];
      if (c.state == characters::PlayoutState::kDry && previous[i] != c.state) {
        std::printf("%s: buffer ran dry (no frame for the playout time; holding the last pose)\n",
                    c.clip.c_str());
      }
      previous[i] = c.state;
      for (; transitions_seen[i] < c.transitions.size(); ++transitions_seen[i]) {
        const characters::Transition& t = c.transitions[transitions_seen[i]];
        std::printf(
            "character %zu: %s -> %s, crossfade of %.2f s from composition time %.3f "
            "(tick %llu, %zu layers)\n",
            i + 1, args.states[t.from].c_str(), args.states[t.to].c_str(), args.crossfade_s,
            t.changed.time_s, (unsigned long long)t.changed.tick, t.changed.layers.size());
      }
    }
    if (Clock::now() >= next_status) {
      next_status += std::chrono::seconds(1);
      for (const characters::Character& c : driver.characters()) {
        std::printf("%-24s clip_time %7.3f  %-13s buffered %2zu  lost %llu  dry %llu\n",
                    c.clip.c_str(), c.clip_time_s, characters::to_string(c.state), c.buffer.size(),
                    (unsigned long long)c.buffer.stats().frames_lost,
                    (unsigned long long)c.buffer.stats().dry_events);
      }
      std::fflush(stdout);
    }
  }
  std::printf("summary after %.1f s at %.0f Hz, %.0f ms behind the server:\n", args.seconds,
              args.render_hz, args.delay_ms);
  for (const characters::Character& c : driver.characters()) {
    const characters::PlayoutStats& s = c.buffer.stats();
    std::printf(
        "%-24s frames %llu  lost %llu  late %llu  ran dry %llu times (%llu of %llu "
        "render frames)\n",
        c.clip.c_str(), (unsigned long long)s.frames_received, (unsigned long long)s.frames_lost,
        (unsigned long long)s.frames_late, (unsigned long long)s.dry_events,
        (unsigned long long)s.dry_samples, (unsigned long long)s.samples);
  }
}

const CommandRegistration kRegistration{[](CLI::App& app) {
  auto args = std::make_shared<CharactersArgs>();
  CLI::App* cmd = app.add_subcommand("characters",
                                     "Networked-characters example: play clips through client-side "
                                     "interpolation buffers a fixed delay behind the server");
  cmd->add_option("--server", args->server, "HOST:PORT of the server")->capture_default_str();
  cmd->add_option("--clips", args->clips, "one character per clip name")->delimiter(',');
  cmd->add_option("--states", args->states,
                  "a state machine's clips, in order (one file's: DemoRig/idle,DemoRig/walk,…)")
      ->delimiter(',');
  cmd->add_option("--characters", args->characters, "characters running the state machine")
      ->check(CLI::Range(std::size_t(1), std::size_t(1000)))
      ->capture_default_str();
  cmd->add_option("--hold-s", args->hold_s, "seconds in each state")
      ->check(positive())
      ->capture_default_str();
  cmd->add_option("--crossfade-s", args->crossfade_s, "seconds each crossfade lasts")
      ->check(in_range(0.0, 60.0))
      ->capture_default_str();
  cmd->add_option("--delay-ms", args->delay_ms, "playout delay behind the server clock")
      ->check(in_range(0.0, 10000.0))
      ->capture_default_str();
  cmd->add_option("--render-hz", args->render_hz, "the example's own frame rate")
      ->check(in_range(1.0, 1000.0))
      ->capture_default_str();
  cmd->add_option("--seconds", args->seconds, "how long to run")
      ->check(positive())
      ->capture_default_str();
  cmd->callback([args] { run(*args); });
}};

}  // namespace
}  // namespace inbetween::tools
