// `inbetween client list --server HOST:PORT`
//   One clip per line: name, a tab, duration in seconds, a tab, joint count.
// `inbetween client watch CLIP --server HOST:PORT [--count N] [--json] [--reconnect]`
//   Subscribes to CLIP (local space, every joint) and prints frames. With --json one object per
//   line, {"clip": NAME, "sequence": N, "clip_time": T, "joints": [{"name": NAME, "translation":
//   [x,y,z], "rotation": [x,y,z,w], "scale": [x,y,z]}, …]}, joints in skeleton order; without it a
//   compact human-readable line per frame. With --reconnect a lost server is reconnected (with
//   back-off, within --timeout per frame) and the clip resumes at the time its last frame showed;
//   each reconnect is said on stderr, and the new subscription's sequence starts again at 0.
//
// Other files add subcommands to `client` (record, replay, …): each finds or creates the `client`
// command (find_or_add_subcommand), so registration order does not matter. The JSON line is
// frame_json.h's, shared with `client replay --json`.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <string>

#include "command_registry.h"
#include "frame_json.h"
#include "inbetween/client/client.h"
#include "inbetween/client/reconnecting_client.h"

namespace inbetween::tools {
namespace {

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "inbetween client: %s\n", message.c_str());
  throw CLI::RuntimeError(1);
}

client::ClientOptions client_options(double timeout_s) {
  client::ClientOptions options;
  options.client_name = "inbetween-client-cli";
  options.connect_timeout = client::Duration(std::int64_t(timeout_s * 1000.0));
  options.request_timeout = options.connect_timeout;
  return options;
}

client::Client connect_or_fail(const std::string& server, double timeout_s) {
  Result<client::Client> connected = client::Client::connect(server, client_options(timeout_s));
  if (!connected) fail(connected.error().message);
  return std::move(*connected);
}

struct ListOptions {
  std::string server = "127.0.0.1:7450";
  double timeout_s = 5.0;
};

void run_list(const ListOptions& options) {
  client::Client client = connect_or_fail(options.server, options.timeout_s);
  Result<std::vector<client::ClipInfo>> clips = client.list_clips();
  if (!clips) fail(clips.error().message);
  for (const client::ClipInfo& clip : *clips) {
    std::printf("%s\t%s\t%u\n", clip.name.c_str(), float_text(float(clip.duration_s)).c_str(),
                clip.joint_count);
  }
}

struct WatchOptions {
  std::string clip;
  std::string server = "127.0.0.1:7450";
  std::uint64_t count = 0;
  bool json = false;
  std::string loop = "loop";
  float rate = 1.0f;
  double timeout_s = 5.0;
  bool reconnect = false;
};

std::string frame_json(const client::Frame& frame) {
  const client::SubscriptionInfo& sub = *frame.subscription;
  return frame_json_line(
      sub.clip, frame.sequence, frame.clip_time_s, frame.local,
      [&sub](std::size_t k) { return sub.skeleton.joint_names()[sub.joints[k]]; });
}

std::string frame_line(const client::Frame& frame) {
  const client::SubscriptionInfo& sub = *frame.subscription;
  char line[256];
  std::snprintf(line, sizeof line, "%s  seq %llu  tick %llu  clip %.3f s  %zu joints",
                sub.clip.c_str(), static_cast<unsigned long long>(frame.sequence),
                static_cast<unsigned long long>(frame.tick), frame.clip_time_s, frame.local.size());
  std::string text = line;
  if (!frame.local.empty()) {
    const Transform& root = frame.local.front();
    std::snprintf(line, sizeof line, "  %s t(%.3f, %.3f, %.3f) r(%.3f, %.3f, %.3f, %.3f)",
                  sub.skeleton.joint_names()[sub.joints.front()].c_str(), root.translation.x,
                  root.translation.y, root.translation.z, root.rotation.x, root.rotation.y,
                  root.rotation.z, root.rotation.w);
    text += line;
  }
  return text;
}

void print_frame(const WatchOptions& options, const client::Frame& frame) {
  std::cout << (options.json ? frame_json(frame) : frame_line(frame)) << '\n';
  std::cout.flush();
}

const client::Frame& frame_of(const client::Frame& frame) { return frame; }
const client::Frame& frame_of(const client::HandleFrame& frame) { return frame.frame; }

// Prints frames until --count of them (forever at 0); next_frame(timeout) returns a Result of
// the next one, plain or reconnecting.
template <class NextFrame>
void print_frames(const WatchOptions& options, NextFrame next_frame) {
  const auto frame_timeout = client::Duration(std::int64_t(options.timeout_s * 1000.0));
  for (std::uint64_t n = 0; options.count == 0 || n < options.count; ++n) {
    auto frame = next_frame(frame_timeout);
    if (!frame) fail(frame.error().message);
    print_frame(options, frame_of(*frame));
  }
}

void run_watch_reconnecting(const WatchOptions& options,
                            const client::SubscribeOptions& subscribe) {
  Result<client::HostPort> address = client::parse_host_port(options.server);
  if (!address) fail(address.error().message);
  client::ReconnectOptions reconnect;
  reconnect.client = client_options(options.timeout_s);
  Result<client::ReconnectingClient> connected =
      client::ReconnectingClient::connect(*address, reconnect);
  if (!connected) fail(connected.error().message);
  client::ReconnectingClient& client = *connected;
  Result<std::uint32_t> handle = client.subscribe(subscribe);
  if (!handle) fail(handle.error().message);
  std::uint64_t reconnects = 0;
  print_frames(options, [&](client::Duration timeout) {
    Result<client::HandleFrame> frame = client.next_frame(timeout);
    if (frame && client.reconnects() != reconnects) {
      reconnects = client.reconnects();
      std::fprintf(stderr, "inbetween client: the connection was lost; reconnected to %s (%llu)\n",
                   options.server.c_str(), static_cast<unsigned long long>(reconnects));
    }
    return frame;
  });
  (void)client.unsubscribe(*handle);
}

void run_watch(const WatchOptions& options) {
  Result<LoopMode> loop = parse_loop_mode(options.loop);
  if (!loop) fail(loop.error().message);
  client::SubscribeOptions subscribe;
  subscribe.clip = options.clip;
  subscribe.loop = *loop;
  subscribe.rate = options.rate;
  subscribe.space = client::Space::kLocal;
  if (options.reconnect) return run_watch_reconnecting(options, subscribe);
  client::Client client = connect_or_fail(options.server, options.timeout_s);
  Result<std::shared_ptr<const client::SubscriptionInfo>> sub = client.subscribe(subscribe);
  if (!sub) fail(sub.error().message);
  print_frames(options, [&](client::Duration timeout) { return client.next_frame(timeout); });
  // Polite, not required: the server ends the subscription when the connection closes anyway.
  (void)client.unsubscribe((*sub)->id);
}

const CommandRegistration registration([](CLI::App& app) {
  CLI::App* client = find_or_add_subcommand(app, "client", "Talk to a running pose server");

  auto list = std::make_shared<ListOptions>();
  CLI::App* list_cmd = client->add_subcommand("list", "List the clips a server serves");
  list_cmd->add_option("--server", list->server, "HOST:PORT of the server")->capture_default_str();
  list_cmd->add_option("--timeout", list->timeout_s, "Seconds to wait for the server")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  list_cmd->callback([list] { run_list(*list); });

  auto watch = std::make_shared<WatchOptions>();
  CLI::App* watch_cmd = client->add_subcommand("watch", "Subscribe to a clip and print its frames");
  watch_cmd->add_option("clip", watch->clip, "Clip name, as `client list` prints it")->required();
  watch_cmd->add_option("--server", watch->server, "HOST:PORT of the server")
      ->capture_default_str();
  watch_cmd->add_option("--count", watch->count, "Frames to print (0: until interrupted)")
      ->capture_default_str();
  watch_cmd->add_flag("--json", watch->json, "One JSON object per frame and line");
  watch_cmd->add_option("--loop", watch->loop, "clamp, loop or pingpong")->capture_default_str();
  watch_cmd->add_option("--rate", watch->rate, "Playback rate")->capture_default_str();
  watch_cmd
      ->add_option("--timeout", watch->timeout_s,
                   "Seconds to wait for the server and for each frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  watch_cmd->add_flag("--reconnect", watch->reconnect,
                      "Reconnect to a lost server and resume the clip where it was");
  watch_cmd->callback([watch] { run_watch(*watch); });
});

}  // namespace
}  // namespace inbetween::tools
