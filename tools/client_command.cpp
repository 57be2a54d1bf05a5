// `inbetween client list --server HOST:PORT`
//   One clip per line: name, a tab, duration in seconds, a tab, joint count, a tab, float count
//   (morph weights and float properties). A server with no clips prints nothing on stdout and
//   says so on stderr.
// `inbetween client watch CLIP --server HOST:PORT [--count N] [--json] [--space local|model]
//                          [--joints A,B,…] [--encoding float32|compact] [--reconnect]`
//   Subscribes to CLIP (every joint in skeleton order, or the --joints named, in local or model
//   space, float32 or, protocol 1.3, Compact-encoded: the printed transforms are the decoded
//   ones) and prints frames, as JSON lines with --json or a compact line each without: the
//   formats are frame_json.h's, which `client replay` prints with too. With --reconnect a lost
//   server is reconnected (with back-off, within --timeout per frame) and the clip resumes at the
//   time its last frame showed; each reconnect is said on stderr, and the new subscription's
//   sequence starts again at 0.
//   With --composition FILE.json (protocol 1.4) it subscribes to a blend of clips instead, written
//   as `inbetween sample --composition` reads it (blend/composition_json.h); CLIP then names the
//   library file ("DemoRig", or a clip of it such as "DemoRig/walk"), and each layer's animation
//   is a clip of that file ("walk" becomes "DemoRig/walk"; a full "DemoRig/walk" is kept). Frames
//   print as for a clip, with the composition time as clip time.
//   With --root-motion [--root-joint NAME] (protocol 1.5) the root streams in place and each frame
//   prints its ground motion; events a frame crossed print with it (frame_json.h says how).
// `inbetween client list --nats URL[,URL…] [--nats-prefix P]`
// `inbetween client watch NAME --nats URL[,URL…] [--nats-prefix P] [--create CLIP] [options]`
//   The same against a cluster on NATS (schema/README.md, "A cluster on NATS"), printed the same
//   way: list asks whichever server answers; watch prints the frames of character NAME, which
//   --create first creates from CLIP (with --loop, --rate, --space, --joints, --encoding and
//   --root-motion as for a clip) and removes again at the end. A takeover by another server or a
//   reload is followed without a word; --reconnect and --composition are TCP only.
//
// Other files add subcommands to `client` (record, replay, …): each finds or creates the `client`
// command (find_or_add_subcommand), so registration order does not matter.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "command_registry.h"
#include "frame_json.h"
#include "inbetween/blend/composition_json.h"
#include "inbetween/client/client.h"
#include "inbetween/client/reconnecting_client.h"
#include "inbetween/nats/nats_client.h"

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

nats::NatsClient connect_nats_or_fail(const std::string& servers, const std::string& prefix,
                                      double timeout_s) {
  nats::NatsOptions options;
  options.servers = servers;
  options.prefix = prefix;
  options.client_name = "inbetween-client-cli";
  options.connect_timeout = client::Duration(std::int64_t(timeout_s * 1000.0));
  options.request_timeout = options.connect_timeout;
  Result<nats::NatsClient> connected = nats::NatsClient::connect(options);
  if (!connected) fail(connected.error().message);
  return std::move(*connected);
}

void print_clips(const std::vector<client::ClipInfo>& clips, const std::string& where) {
  if (clips.empty()) {
    // Not on stdout, which stays one clip per line for scripts.
    std::fprintf(stderr, "inbetween client: %s serves no clips\n", where.c_str());
    return;
  }
  for (const client::ClipInfo& clip : clips) {
    std::printf("%s\t%s\t%u\t%u\n", clip.name.c_str(), float_text(float(clip.duration_s)).c_str(),
                clip.joint_count, clip.float_count);
  }
}

struct ListOptions {
  std::string server = "127.0.0.1:7450";
  std::string nats;  // set: the cluster on NATS at these URLs instead of --server
  std::string nats_prefix = "inbetween";
  double timeout_s = 5.0;
};

void run_list(const ListOptions& options) {
  if (!options.nats.empty()) {
    nats::NatsClient client = connect_nats_or_fail(options.nats, options.nats_prefix,
                                                   options.timeout_s);
    Result<std::vector<client::ClipInfo>> clips = client.list_clips();
    if (!clips) fail(clips.error().message);
    print_clips(*clips, "the cluster '" + options.nats_prefix + "' at " + options.nats);
    return;
  }
  client::Client client = connect_or_fail(options.server, options.timeout_s);
  Result<std::vector<client::ClipInfo>> clips = client.list_clips();
  if (!clips) fail(clips.error().message);
  print_clips(*clips, "the server at " + client.stream().peer());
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
  std::string space = "local";
  std::vector<std::string> joints;
  std::string encoding = "float32";
  std::string composition;
  bool root_motion = false;
  std::string root_joint;
  std::string nats;  // set: clip names a character of the cluster on NATS at these URLs
  std::string nats_prefix = "inbetween";
  std::string create;  // with nats: create the character from this clip first
};

// The layers of a composition file as the client sends them: animations named within the file
// whose stem is the prefix of clip.
std::vector<client::CompositionLayer> composition_layers(const std::string& path,
                                                         const std::string& clip,
                                                         LoopMode default_loop) {
  Result<std::vector<blend::LayerSpec>> specs = blend::read_composition_file(path, default_loop);
  if (!specs) fail(specs.error().message);
  const std::string stem = clip.substr(0, clip.find('/'));
  std::vector<client::CompositionLayer> layers;
  for (const blend::LayerSpec& spec : *specs) {
    client::CompositionLayer layer;
    layer.clip = spec.animation.find('/') == std::string::npos ? stem + "/" + spec.animation
                                                               : spec.animation;
    layer.weight = spec.weight;
    layer.additive = spec.mode == blend::BlendMode::kAdditive;
    layer.time_offset_s = spec.time_offset_s;
    layer.rate = spec.rate;
    layer.loop = spec.loop;
    layer.mask_root = spec.mask_root;
    layer.mask_joints = spec.mask_joints;
    layer.reference_time_s = spec.reference_time_s;
    if (spec.fade) {
      layer.fade = client::LayerFade{spec.fade->start_s, spec.fade->duration_s, spec.fade->from,
                                     spec.fade->to,
                                     spec.fade->curve == blend::FadeCurve::kSmoothstep};
    }
    layers.push_back(std::move(layer));
  }
  return layers;
}

const client::Frame& frame_of(const client::Frame& frame) { return frame; }
const client::Frame& frame_of(const client::HandleFrame& frame) { return frame.frame; }

// Prints frames until --count of them (forever at 0); next_frame(timeout) returns a Result of
// the next one, plain or reconnecting.
template <class NextFrame>
void print_frames(const WatchOptions& options, NextFrame next_frame) {
  const auto frame_timeout = client::Duration(std::int64_t(options.timeout_s * 1000.0));
  FramePrinter printer(options.json);
  // The names of the joints a frame carries, in frame order: made again when a reload or a
  // reconnect brings a new subscription.
  std::shared_ptr<const client::SubscriptionInfo> named;  // held, so its address is not reused
  std::vector<std::string> joint_names;
  std::vector<PrintedFrame::Event> events;
  for (std::uint64_t n = 0; options.count == 0 || n < options.count; ++n) {
    auto next = next_frame(frame_timeout);
    if (!next) fail(next.error().message);
    const client::Frame& frame = frame_of(*next);
    const client::SubscriptionInfo& sub = *frame.subscription;
    if (named != frame.subscription) {
      joint_names.clear();
      for (const std::uint32_t j : sub.joints) joint_names.push_back(sub.skeleton.joint_names()[j]);
      named = frame.subscription;
    }
    PrintedFrame printed;
    printed.clip = sub.clip;
    printed.sequence = frame.sequence;
    printed.tick = frame.tick;
    printed.time_ns = frame.time_ns;
    printed.clip_time_s = frame.clip_time_s;
    printed.joint_names = joint_names;
    printed.skeleton_joint_count = sub.skeleton.joint_count();
    printed.local = frame.local;
    printed.model = frame.model;
    printed.float_names = sub.float_names;
    printed.floats = frame.floats;
    if (frame.root_motion) {
      const client::RootMotionDelta& m = *frame.root_motion;
      printed.root_motion = PrintedFrame::Motion{
          sub.root_motion_joint >= 0 ? std::string_view(sub.skeleton.joint_names()[std::size_t(
                                           sub.root_motion_joint)])
                                     : std::string_view(),
          m.translation, m.yaw_rad, m.position_x, m.position_z, m.yaw_total_rad};
    }
    events.clear();
    for (const client::FrameEvent& e : frame.events) events.push_back({e.name, e.time_s, e.layer});
    printed.events = events;
    std::cout << printer.line(printed) << '\n';
    std::cout.flush();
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

void run_watch_nats(const WatchOptions& options, client::SubscribeOptions subscribe) {
  if (options.reconnect) fail("--reconnect is for --server; NATS follows a takeover by itself");
  if (!options.composition.empty()) fail("--composition is for --server, not --nats");
  nats::NatsClient client = connect_nats_or_fail(options.nats, options.nats_prefix,
                                                 options.timeout_s);
  const std::string& name = options.clip;
  if (!options.create.empty()) {
    subscribe.clip = options.create;
    Result<nats::Character> created = client.create(subscribe, name);
    if (!created) fail(created.error().message);
  }
  Result<nats::CharacterWatch> watch = client.watch(name);
  if (!watch) fail(watch.error().message);
  print_frames(options, [&](client::Duration timeout) { return watch->next_frame(timeout); });
  if (!options.create.empty()) {
    if (Status removed = client.remove(name); !removed) fail(removed.error().message);
  }
}

void run_watch(const WatchOptions& options) {
  Result<LoopMode> loop = parse_loop_mode(options.loop);
  if (!loop) fail(loop.error().message);
  client::SubscribeOptions subscribe;
  subscribe.clip = options.clip;
  subscribe.loop = *loop;
  subscribe.rate = options.rate;
  subscribe.space = options.space == "model" ? client::Space::kModel : client::Space::kLocal;
  subscribe.joints = options.joints;
  subscribe.encoding =
      options.encoding == "compact" ? client::Encoding::kCompact : client::Encoding::kFloat32;
  if (!options.composition.empty()) {
    subscribe.composition = composition_layers(options.composition, options.clip, *loop);
  }
  if (options.root_motion) subscribe.root_motion = options.root_joint;
  if (!options.nats.empty()) return run_watch_nats(options, subscribe);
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
  CLI::Option* list_server =
      list_cmd->add_option("--server", list->server, "HOST:PORT of the server")
          ->capture_default_str();
  list_cmd
      ->add_option("--nats", list->nats,
                   "NATS URL(s) of a cluster (nats://HOST:PORT, comma-separated), instead of "
                   "--server")
      ->excludes(list_server);
  list_cmd->add_option("--nats-prefix", list->nats_prefix, "The cluster's subject prefix")
      ->needs("--nats")
      ->capture_default_str();
  list_cmd->add_option("--timeout", list->timeout_s, "Seconds to wait for the server")
      ->check(positive())
      ->capture_default_str();
  list_cmd->callback([list] { run_list(*list); });

  auto watch = std::make_shared<WatchOptions>();
  CLI::App* watch_cmd = client->add_subcommand("watch", "Subscribe to a clip and print its frames");
  watch_cmd
      ->add_option("clip", watch->clip,
                   "Clip name, as `client list` prints it (with --nats: the character's name)")
      ->required();
  CLI::Option* watch_server =
      watch_cmd->add_option("--server", watch->server, "HOST:PORT of the server")
          ->capture_default_str();
  watch_cmd
      ->add_option("--nats", watch->nats,
                   "NATS URL(s) of a cluster (nats://HOST:PORT, comma-separated): watch the "
                   "character named, instead of a clip on --server")
      ->excludes(watch_server);
  watch_cmd->add_option("--nats-prefix", watch->nats_prefix, "The cluster's subject prefix")
      ->needs("--nats")
      ->capture_default_str();
  watch_cmd
      ->add_option("--create", watch->create,
                   "With --nats: create the character from this clip first (removed at the end)")
      ->needs("--nats");
  watch_cmd->add_option("--count", watch->count, "Frames to print (0: until interrupted)")
      ->capture_default_str();
  watch_cmd->add_flag("--json", watch->json, "One JSON object per frame and line");
  watch_cmd->add_option("--loop", watch->loop, "clamp, loop or pingpong")->capture_default_str();
  watch_cmd->add_option("--rate", watch->rate, "Playback rate")->capture_default_str();
  watch_cmd
      ->add_option("--timeout", watch->timeout_s,
                   "Seconds to wait for the server and for each frame")
      ->check(positive())
      ->capture_default_str();
  watch_cmd->add_flag("--reconnect", watch->reconnect,
                      "Reconnect to a lost server and resume the clip where it was");
  watch_cmd
      ->add_option("--space", watch->space,
                   "local (each joint relative to its parent) or model (relative to the root)")
      ->check(CLI::IsMember({"local", "model"}))
      ->capture_default_str();
  watch_cmd
      ->add_option("--joints", watch->joints,
                   "Comma-separated joint names to stream (default: every joint); the text "
                   "line then shows each of them")
      ->delimiter(',');
  watch_cmd
      ->add_option("--encoding", watch->encoding,
                   "float32, or compact (quantised, protocol 1.3, local space only): how the "
                   "server sends the joints; what is printed is decoded either way")
      ->check(CLI::IsMember({"float32", "compact"}))
      ->capture_default_str();
  watch_cmd
      ->add_option("--composition", watch->composition,
                   "A blend of CLIP's file's clips, as `sample --composition` reads it (JSON)")
      ->check(CLI::ExistingFile);
  watch_cmd->add_flag("--root-motion", watch->root_motion,
                      "Stream the root in place and print its ground motion (protocol 1.5)");
  watch_cmd
      ->add_option("--root-joint", watch->root_joint,
                   "With --root-motion: the motion root (default: the highest joint the clip "
                   "translates)")
      ->needs("--root-motion");
  watch_cmd->callback([watch] { run_watch(*watch); });
});

}  // namespace
}  // namespace inbetween::tools
