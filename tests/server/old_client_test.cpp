// A client built on the frozen 1.0 schema (tests/schema/v1_0, namespace protocol_v1_0) talks to
// today's server: the handshake, the clip list, a subscription and its frames, and a ping whose
// 1.1 stats it cannot see. This is the schema-evolution promise, end to end.
#include <gtest/gtest.h>

#include "inbetween/protocol_v1_0/inbetween_generated.h"
#include "server/server_test_support.h"

namespace inbetween::testing {
namespace {

namespace v1 = protocol_v1_0;

// What a 1.0 client does with a received message: verify it with its own generated code.
const v1::Envelope* as_v1(const std::vector<std::uint8_t>& message) {
  if (message.empty()) return nullptr;
  flatbuffers::Verifier verifier(message.data(), message.size());
  if (!v1::SizePrefixedEnvelopeBufferHasIdentifier(message.data()) ||
      !v1::VerifySizePrefixedEnvelopeBuffer(verifier)) {
    ADD_FAILURE() << "a 1.0 client cannot verify the server's message";
    return nullptr;
  }
  return v1::GetSizePrefixedEnvelope(message.data());
}

template <class T>
void send_v1(RawSocket& socket, std::uint32_t rid, flatbuffers::FlatBufferBuilder& b,
             flatbuffers::Offset<T> message) {
  v1::FinishSizePrefixedEnvelopeBuffer(
      b, v1::CreateEnvelope(b, rid, v1::MessageTraits<T>::enum_value, message.Union()));
  ASSERT_TRUE(socket.send(b));
}

TEST(OldClient, AProtocol10ClientStreamsFromTheCurrentServer) {
  TestServer server(library_of({make_test_asset("Rig")}));
  const Asset rig = make_test_asset("Rig");
  RawSocket socket(server.port());

  flatbuffers::FlatBufferBuilder hello;
  send_v1(socket, 1, hello, v1::CreateHello(hello, 1, 0, hello.CreateString("old-client/1.0")));
  std::vector<std::uint8_t> message = socket.receive_message();
  const v1::Envelope* e = as_v1(message);
  ASSERT_NE(e, nullptr);
  ASSERT_EQ(e->message_type(), v1::Message::Welcome);
  EXPECT_EQ(e->message_as_Welcome()->protocol_major(), 1);
  EXPECT_EQ(e->message_as_Welcome()->tick_hz(), 100.0);
  EXPECT_TRUE(server.log().contains("protocol 1.0"));

  flatbuffers::FlatBufferBuilder list;
  send_v1(socket, 2, list, v1::CreateListClips(list));
  message = socket.receive_message();
  e = as_v1(message);
  ASSERT_NE(e, nullptr);
  ASSERT_EQ(e->message_type(), v1::Message::ClipList);
  ASSERT_EQ(e->message_as_ClipList()->clips()->size(), 2u);
  EXPECT_EQ(e->message_as_ClipList()->clips()->Get(0)->name()->str(), "Rig/move");

  flatbuffers::FlatBufferBuilder subscribe;
  send_v1(socket, 3, subscribe,
          v1::CreateSubscribe(subscribe, subscribe.CreateString("Rig/move"), 2.0f));
  message = socket.receive_message();
  e = as_v1(message);
  ASSERT_NE(e, nullptr);
  ASSERT_EQ(e->message_type(), v1::Message::Subscribed);
  const v1::Subscribed* sub = e->message_as_Subscribed();
  ASSERT_EQ(sub->joint_names()->size(), 4u);
  EXPECT_EQ(sub->joint_names()->Get(2)->str(), "arm");
  EXPECT_EQ(sub->parents()->Get(2), 1);

  int frames = 0;
  while (frames < 5) {
    message = socket.receive_message();
    e = as_v1(message);
    ASSERT_NE(e, nullptr);
    ASSERT_EQ(e->message_type(), v1::Message::PoseFrame);
    const v1::PoseFrame* f = e->message_as_PoseFrame();
    ASSERT_EQ(f->local()->size(), 4u);
    const Pose pose = reference_pose(rig.clips[0], rig.skeleton, f->clip_time());
    for (std::uint32_t j = 0; j < 4; ++j) {
      const v1::Transform* t = f->local()->Get(j);
      EXPECT_NEAR(t->translation().x(), pose.local[j].translation.x, kPositionTolerance);
      EXPECT_NEAR(t->translation().y(), pose.local[j].translation.y, kPositionTolerance);
      EXPECT_NEAR(t->rotation().w(), pose.local[j].rotation.w, kRotationTolerance);
      EXPECT_NEAR(t->rotation().y(), pose.local[j].rotation.y, kRotationTolerance);
      EXPECT_NEAR(t->scale().z(), pose.local[j].scale.z, kPositionTolerance);
    }
    ++frames;
  }

  flatbuffers::FlatBufferBuilder ping;
  send_v1(socket, 4, ping, v1::CreatePing(ping, 1234));
  for (;;) {
    message = socket.receive_message();
    e = as_v1(message);
    ASSERT_NE(e, nullptr);
    if (e->message_type() == v1::Message::PoseFrame) continue;
    ASSERT_EQ(e->message_type(), v1::Message::Pong);
    EXPECT_EQ(e->request_id(), 4u);
    EXPECT_EQ(e->message_as_Pong()->client_time_ns(), 1234);
    EXPECT_GT(e->message_as_Pong()->tick(), 0u);
    // The same bytes carry the 1.1 stats, which the current code sees.
    Result<const protocol::Envelope*> now = protocol::verify_envelope(message);
    ASSERT_TRUE(now.ok());
    EXPECT_NE((*now)->message_as_Pong()->stats(), nullptr);
    break;
  }
}

}  // namespace
}  // namespace inbetween::testing
