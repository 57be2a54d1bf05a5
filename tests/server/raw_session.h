// A raw, welcomed protocol session for tests that send requests built by hand (any field value,
// any byte), and helpers to read the server's answers. Shared by the error and hostile-peer tests.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "server/server_test_support.h"

namespace inbetween::testing {

using protocol::ErrorCode;

// A welcomed raw connection: requests are built by hand, so any field value can be sent.
class RawSession {
 public:
  // source: the local address to connect from (see RawSocket), to play another peer.
  explicit RawSession(std::uint16_t port, const char* source = nullptr)
      : socket_(port, 0, source) {
    EXPECT_TRUE(socket_.connected());
    flatbuffers::FlatBufferBuilder hello = hello_message();
    socket_.send(hello);
    welcome_ = socket_.receive_message();
    const protocol::Envelope* e = envelope_of(welcome_);
    EXPECT_TRUE(e && e->message_type() == protocol::Message::Welcome);
  }

  // Sends a finished request and returns the next message that is not a frame.
  std::vector<std::uint8_t> exchange(const flatbuffers::FlatBufferBuilder& request) {
    EXPECT_TRUE(socket_.send(request));
    for (;;) {
      std::vector<std::uint8_t> reply = socket_.receive_message();
      if (reply.empty()) return reply;
      const protocol::Envelope* e = envelope_of(reply);
      if (e && e->message_type() != protocol::Message::PoseFrame) return reply;
    }
  }

  RawSocket& socket() { return socket_; }

 private:
  RawSocket socket_;
  std::vector<std::uint8_t> welcome_;
};

struct ErrorReply {
  std::uint32_t request_id = 0;
  ErrorCode code = ErrorCode::Unspecified;
  std::string message;
  bool fatal = false;
};

inline std::optional<ErrorReply> as_error(const std::vector<std::uint8_t>& message) {
  if (message.empty()) return std::nullopt;
  const protocol::Envelope* e = envelope_of(message);
  if (!e || e->message_type() != protocol::Message::Error) return std::nullopt;
  const protocol::Error* error = e->message_as_Error();
  return ErrorReply{e->request_id(), error->code(),
                    error->message() ? error->message()->str() : std::string(), error->fatal()};
}

// The connection still answers a ping with the given request id.
inline void expect_usable(RawSession& session, std::uint32_t rid = 999) {
  flatbuffers::FlatBufferBuilder b;
  protocol::finish_envelope(b, rid, protocol::CreatePing(b, 7));
  const std::vector<std::uint8_t> reply = session.exchange(b);
  const protocol::Envelope* e = reply.empty() ? nullptr : envelope_of(reply);
  ASSERT_NE(e, nullptr) << "no answer after the error";
  EXPECT_EQ(e->message_type(), protocol::Message::Pong);
  EXPECT_EQ(e->request_id(), rid);
}

inline flatbuffers::FlatBufferBuilder subscribe_request(std::uint32_t rid, const char* clip,
                                                 float rate = 1.0f, double start = 0.0,
                                                 protocol::LoopMode loop = protocol::LoopMode::Loop,
                                                 protocol::Space space = protocol::Space::Local,
                                                 std::vector<std::string> joints = {},
                                                 double send_hz = 0.0) {
  flatbuffers::FlatBufferBuilder b;
  flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<flatbuffers::String>>> joint_vector;
  if (!joints.empty()) joint_vector = b.CreateVectorOfStrings(joints);
  flatbuffers::Offset<flatbuffers::String> clip_name;
  if (clip) clip_name = b.CreateString(clip);
  protocol::finish_envelope(
      b, rid,
      protocol::CreateSubscribe(b, clip_name, rate, start, loop, space, joint_vector, send_hz));
  return b;
}

}  // namespace inbetween::testing
