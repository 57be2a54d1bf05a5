// `inbetween client record CLIP --server HOST:PORT --seconds S --out FILE` captures one
// subscription's messages as they arrive (see clients/record/…/recording.h). FILE appears only
// when the recording succeeded: a failed one leaves nothing behind.
// `inbetween client replay FILE [--json]` prints the recorded frames through the same printer as
// `client watch` (frame_json.h), so a replay of a stream prints what watching it printed. A
// file that is not a recording, or holds no frame, is an error (exit 1) naming the file.
#include <chrono>
#include <cstdio>
#include <iostream>

#include "command_registry.h"
#include "frame_json.h"
#include "inbetween/client/client.h"
#include "inbetween/record/recording.h"

namespace inbetween::tools {
namespace {

namespace proto = inbetween::protocol;

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "inbetween client: %s\n", message.c_str());
  throw CLI::RuntimeError(1);
}

struct RecordArgs {
  std::string clip;
  std::string server = "127.0.0.1:7450";
  double seconds = 5.0;
  std::string out;
  std::string loop = "loop";
  float rate = 1.0f;
  double timeout_s = 5.0;
};

proto::LoopMode to_wire(LoopMode mode) {
  switch (mode) {
    case LoopMode::kClamp: return proto::LoopMode::Clamp;
    case LoopMode::kLoop: return proto::LoopMode::Loop;
    case LoopMode::kPingPong: return proto::LoopMode::PingPong;
  }
  return proto::LoopMode::Loop;
}

void run_record(const RecordArgs& args) {
  Result<LoopMode> loop = parse_loop_mode(args.loop);
  if (!loop) fail(loop.error().message);
  client::ClientOptions options;
  options.client_name = "inbetween-client-record";
  options.connect_timeout = client::Duration(std::int64_t(args.timeout_s * 1000.0));
  Result<client::Client> connected = client::Client::connect(args.server, options);
  if (!connected) fail(connected.error().message);
  client::Client client = std::move(*connected);
  Result<record::RecordingWriter> writer = record::RecordingWriter::create(args.out);
  if (!writer) fail(writer.error().message);

  // Subscribe on the raw stream, so the recording holds the Subscribed answer (the skeleton)
  // byte for byte, like every frame after it.
  flatbuffers::FlatBufferBuilder builder;
  const auto subscribe = proto::CreateSubscribeDirect(builder, args.clip.c_str(), args.rate, 0.0,
                                                      to_wire(*loop));
  proto::finish_envelope(builder, 1, subscribe);
  const auto timeout = options.connect_timeout;
  if (Status s = client.stream().send(builder.GetBufferSpan(), timeout); !s) fail(s.error().message);

  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  const Clock::time_point end =
      start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(args.seconds));
  std::uint64_t frames = 0;
  bool subscribed = false;
  while (Clock::now() < end) {
    const auto left = std::chrono::duration_cast<client::Duration>(end - Clock::now());
    Result<std::optional<client::ReceivedMessage>> message =
        client.stream().receive(subscribed ? std::max(left, client::Duration(1)) : timeout);
    if (!message) fail(message.error().message);
    if (!*message) {
      if (!subscribed) fail("no answer to the subscription within the timeout");
      continue;
    }
    const client::ReceivedMessage& m = **message;
    if (m.type() == proto::Message::Error) {
      const proto::Error& e = *m.envelope().message_as_Error();
      fail("server error " + proto::error_code_name(e.code()) + ": " +
           (e.message() ? e.message()->str() : std::string()));
    }
    if (m.type() == proto::Message::Subscribed) subscribed = true;
    if (m.type() == proto::Message::PoseFrame) ++frames;
    const auto t_ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - start).count();
    if (Status s = writer->append(t_ns, m.bytes()); !s) fail(s.error().message);
  }
  if (Status s = writer->close(); !s) fail(s.error().message);
  std::fprintf(stderr, "recorded %llu frames of %s in %.1f s to %s\n",
               (unsigned long long)frames, args.clip.c_str(), args.seconds, args.out.c_str());
}

struct ReplayArgs {
  std::string file;
  bool json = false;
};

void run_replay(const ReplayArgs& args) {
  Result<record::FrameReader> reader = record::FrameReader::open(args.file);
  if (!reader) fail(reader.error().message);
  FramePrinter printer(args.json);
  for (;;) {
    // Frames print as they are read, so a broken tail still shows every frame before it.
    Result<std::optional<record::ReplayedFrame>> next = reader->next();
    if (!next) {
      std::cout.flush();
      fail(next.error().message);
    }
    if (!*next) break;
    const record::ReplayedFrame& f = **next;
    PrintedFrame printed;
    printed.clip = f.clip;
    printed.sequence = f.sequence;
    printed.tick = f.tick;
    printed.time_ns = f.time_ns;
    printed.clip_time_s = f.clip_time_s;
    printed.joint_names = f.joint_names;
    printed.skeleton_joint_count = f.skeleton_joint_count;
    printed.local = f.local;
    printed.float_names = f.float_names;
    printed.floats = f.floats;
    std::cout << printer.line(printed) << '\n';
  }
}

const CommandRegistration kRegistration{[](CLI::App& app) {
  CLI::App* client = find_or_add_subcommand(app, "client", "Talk to a running pose server");

  auto record = std::make_shared<RecordArgs>();
  CLI::App* record_cmd =
      client->add_subcommand("record", "Capture a clip's stream to a file, as it arrives");
  record_cmd->add_option("clip", record->clip, "Clip name, as `client list` prints it")
      ->required();
  record_cmd->add_option("--server", record->server, "HOST:PORT of the server")
      ->capture_default_str();
  record_cmd->add_option("--seconds", record->seconds, "How long to record")
      ->check(positive())
      ->capture_default_str();
  record_cmd->add_option("--out", record->out, "The recording file to write")->required();
  record_cmd->add_option("--loop", record->loop, "clamp, loop or pingpong")->capture_default_str();
  record_cmd->add_option("--rate", record->rate, "Clip seconds per server second")
      ->capture_default_str();
  record_cmd->add_option("--timeout", record->timeout_s, "Seconds to wait for the server")
      ->check(positive())
      ->capture_default_str();
  record_cmd->callback([record] { run_record(*record); });

  auto replay = std::make_shared<ReplayArgs>();
  CLI::App* replay_cmd = client->add_subcommand(
      "replay", "Print the frames of a recording as `client watch` prints them");
  replay_cmd->add_option("file", replay->file, "A file written by `client record`")->required();
  replay_cmd->add_flag("--json", replay->json, "One JSON object per frame and line");
  replay_cmd->callback([replay] { run_replay(*replay); });
}};

}  // namespace
}  // namespace inbetween::tools
