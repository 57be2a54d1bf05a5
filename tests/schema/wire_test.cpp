#include "inbetween/protocol/wire.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace inbetween::protocol {
namespace {

// A finished size-prefixed message, copied to a fresh (aligned) allocation as a receiver's
// buffer is.
std::vector<std::uint8_t> message_of(const flatbuffers::FlatBufferBuilder& builder) {
  const auto span = builder.GetBufferSpan();
  return std::vector<std::uint8_t>(span.begin(), span.end());
}

std::vector<std::uint8_t> subscribe_body() {
  flatbuffers::FlatBufferBuilder b;
  const auto joints = b.CreateVectorOfStrings({"Hips", "Spine", "LeftHand"});
  const auto subscribe = CreateSubscribe(b, b.CreateString("DemoRig/walk"), 0.5f, 0.25,
                                         LoopMode::PingPong, Space::Model, joints, 30.0, true);
  finish_envelope(b, 42, subscribe);
  return message_of(b);
}

TEST(SizePrefix, ReadsLittleEndian) {
  // 0x00030210 written least significant byte first.
  const std::uint8_t bytes[4] = {0x10, 0x02, 0x03, 0x00};
  EXPECT_EQ(read_size_prefix(std::span<const std::uint8_t, 4>(bytes)), 0x00030210u);
  const std::uint8_t max[4] = {0xff, 0xff, 0xff, 0xff};
  EXPECT_EQ(read_size_prefix(std::span<const std::uint8_t, 4>(max)), 0xffffffffu);
}

TEST(SizePrefix, AnnouncesExactlyTheBodyThatFollows) {
  flatbuffers::FlatBufferBuilder b;
  finish_envelope(b, 7, CreatePing(b, 123456789));
  const auto span = b.GetBufferSpan();
  ASSERT_GT(span.size(), kSizePrefixBytes);
  const std::uint32_t announced =
      read_size_prefix(std::span<const std::uint8_t, 4>(span.data(), kSizePrefixBytes));
  EXPECT_EQ(announced, span.size() - kSizePrefixBytes);
}

TEST(WireStructs, HaveTheDocumentedFixedSizes) {
  // schema/README.md promises these sizes to writers of clients in other languages.
  EXPECT_EQ(sizeof(Vec3), 12u);
  EXPECT_EQ(sizeof(Quat), 16u);
  EXPECT_EQ(sizeof(protocol::Transform), 40u);
  EXPECT_EQ(sizeof(Affine), 48u);
}

TEST(VerifyEnvelope, AcceptsAndReadsBackASubscribe) {
  const std::vector<std::uint8_t> body = subscribe_body();
  const Result<const Envelope*> envelope = verify_envelope(body);
  ASSERT_TRUE(envelope.ok()) << envelope.error().message;
  EXPECT_EQ((*envelope)->request_id(), 42u);
  ASSERT_EQ((*envelope)->message_type(), Message::Subscribe);
  const Subscribe* s = (*envelope)->message_as_Subscribe();
  EXPECT_EQ(s->clip()->str(), "DemoRig/walk");
  EXPECT_EQ(s->rate(), 0.5f);
  EXPECT_EQ(s->start_time(), 0.25);
  EXPECT_EQ(s->loop_mode(), LoopMode::PingPong);
  EXPECT_EQ(s->space(), Space::Model);
  ASSERT_EQ(s->joints()->size(), 3u);
  EXPECT_EQ(s->joints()->Get(2)->str(), "LeftHand");
  EXPECT_EQ(s->send_hz(), 30.0);
  EXPECT_TRUE(s->paused());
}

TEST(VerifyEnvelope, AbsentFieldsReadAsTheSchemaDefaults) {
  flatbuffers::FlatBufferBuilder b;
  SubscribeBuilder sb(b);
  const auto subscribe = sb.Finish();
  finish_envelope(b, 1, subscribe);
  const std::vector<std::uint8_t> body = message_of(b);
  const Result<const Envelope*> envelope = verify_envelope(body);
  ASSERT_TRUE(envelope.ok()) << envelope.error().message;
  const Subscribe* s = (*envelope)->message_as_Subscribe();
  EXPECT_EQ(s->clip(), nullptr);
  EXPECT_EQ(s->rate(), 1.0f);
  EXPECT_EQ(s->loop_mode(), LoopMode::Loop);
  EXPECT_EQ(s->space(), Space::Local);
  EXPECT_EQ(s->send_hz(), 0.0);
  EXPECT_FALSE(s->paused());
}

TEST(VerifyEnvelope, OptionalScalarsTellAbsentFromDefault) {
  flatbuffers::FlatBufferBuilder b;
  finish_envelope(b, 3, CreateChangePlayback(b, 9, false, flatbuffers::nullopt, 0.0f));
  const std::vector<std::uint8_t> body = message_of(b);
  const Result<const Envelope*> envelope = verify_envelope(body);
  ASSERT_TRUE(envelope.ok()) << envelope.error().message;
  const ChangePlayback* c = (*envelope)->message_as_ChangePlayback();
  EXPECT_EQ(c->subscription_id(), 9u);
  ASSERT_TRUE(c->paused().has_value());
  EXPECT_FALSE(*c->paused());
  EXPECT_FALSE(c->seek_time().has_value());
  ASSERT_TRUE(c->rate().has_value());
  EXPECT_EQ(*c->rate(), 0.0f);
}

TEST(VerifyEnvelope, RefusesBuffersShorterThanAnEnvelopeHeader) {
  const std::vector<std::uint8_t> body = subscribe_body();
  for (std::size_t n = 0; n < kSizePrefixBytes + kMinMessageBytes; ++n) {
    EXPECT_FALSE(verify_envelope(std::span(body).first(n)).ok()) << n << " bytes";
  }
}

TEST(VerifyEnvelope, RefusesAPrefixThatDisagreesWithTheBodyLength) {
  std::vector<std::uint8_t> body = subscribe_body();
  body.push_back(0);  // one byte more than the prefix announces
  const Result<const Envelope*> envelope = verify_envelope(body);
  ASSERT_FALSE(envelope.ok());
  EXPECT_NE(envelope.error().message.find("prefix"), std::string::npos);
}

TEST(VerifyEnvelope, RefusesAWrongFileIdentifier) {
  std::vector<std::uint8_t> body = subscribe_body();
  // Prefix, root offset, then the identifier.
  ASSERT_EQ(std::memcmp(body.data() + 8, "INBT", 4), 0);
  body[8] = 'X';
  const Result<const Envelope*> envelope = verify_envelope(body);
  ASSERT_FALSE(envelope.ok());
  EXPECT_NE(envelope.error().message.find("identifier"), std::string::npos);
}

// Reads every field of the test Subscribe into one string, so two buffers can be compared.
std::string describe_subscribe(const Envelope& envelope) {
  const Subscribe* s = envelope.message_as_Subscribe();
  if (s == nullptr) return "not a Subscribe";
  std::string text = std::to_string(envelope.request_id()) + "|";
  text += s->clip() ? s->clip()->str() : "<no clip>";
  text += "|" + std::to_string(s->rate()) + "|" + std::to_string(s->start_time()) + "|" +
          std::to_string(int(s->loop_mode())) + "|" + std::to_string(int(s->space())) + "|" +
          std::to_string(s->send_hz()) + "|" + std::to_string(s->paused());
  if (s->joints()) {
    for (const auto* joint : *s->joints()) text += "|" + (joint ? joint->str() : "<null>");
  }
  return text;
}

TEST(VerifyEnvelope, RefusesTruncationsThatCutData) {
  // A truncated stream with its prefix patched to match. The builder writes children before
  // parents, back to front, so cutting into any object leaves an offset out of bounds; only the
  // alignment padding at the very end may go, and then every field must read the same.
  const std::vector<std::uint8_t> full = subscribe_body();
  const Result<const Envelope*> original = verify_envelope(full);
  ASSERT_TRUE(original.ok());
  const std::string expected = describe_subscribe(**original);
  int refused = 0;
  for (std::size_t n = kSizePrefixBytes + kMinMessageBytes; n < full.size(); ++n) {
    std::vector<std::uint8_t> cut(full.begin(), full.begin() + std::ptrdiff_t(n));
    const std::uint32_t body_bytes = std::uint32_t(n - kSizePrefixBytes);
    std::memcpy(cut.data(), &body_bytes, sizeof body_bytes);
    const Result<const Envelope*> envelope = verify_envelope(cut);
    if (!envelope.ok()) {
      ++refused;
      continue;
    }
    EXPECT_EQ(describe_subscribe(**envelope), expected) << n << " of " << full.size();
    EXPECT_GE(n + 8, full.size()) << "only trailing padding (under 8 bytes) may be cut";
  }
  EXPECT_GE(refused, int(full.size() - kSizePrefixBytes - kMinMessageBytes) - 7);
}

TEST(VerifyEnvelope, RefusesAKnownTagWithoutItsTable) {
  flatbuffers::FlatBufferBuilder b;
  EnvelopeBuilder e(b);
  e.add_request_id(3);
  e.add_message_type(Message::Subscribe);
  FinishSizePrefixedEnvelopeBuffer(b, e.Finish());
  const std::vector<std::uint8_t> message = message_of(b);
  const Result<const Envelope*> envelope = verify_envelope(message);
  ASSERT_FALSE(envelope.ok());
  EXPECT_NE(envelope.error().message.find("no table"), std::string::npos);
}

TEST(VerifyEnvelope, RefusesAnOffsetPointingOutsideTheBuffer) {
  std::vector<std::uint8_t> body = subscribe_body();
  // The root offset (the four bytes after the prefix) pointed past the end.
  const std::uint32_t past_end = std::uint32_t(body.size()) + 64;
  std::memcpy(body.data() + kSizePrefixBytes, &past_end, sizeof past_end);
  EXPECT_FALSE(verify_envelope(body).ok());
}

TEST(VerifyEnvelope, SurvivesRandomCorruptionAndEveryAcceptedBufferIsReadable) {
  // Seeded byte flips of a valid buffer: each must be refused or be fully readable. Run under
  // AddressSanitizer this shows the verifier leaves no out-of-bounds read for the reader.
  const std::vector<std::uint8_t> original = subscribe_body();
  std::mt19937 rng(1234);
  int accepted = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    std::vector<std::uint8_t> body = original;
    const int flips = 1 + int(rng() % 4);
    // The prefix is left alone: a wrong one is refused before the verifier runs.
    for (int f = 0; f < flips; ++f) {
      body[kSizePrefixBytes + rng() % (body.size() - kSizePrefixBytes)] = std::uint8_t(rng());
    }
    const Result<const Envelope*> envelope = verify_envelope(body);
    if (!envelope.ok()) continue;
    ++accepted;
    const Envelope* e = *envelope;
    if (e->message_type() != Message::Subscribe) continue;
    (void)describe_subscribe(*e);  // reads every field: must stay inside the buffer
    // Every string lies inside the buffer; offsets may alias, one string per field at most.
    const Subscribe* s = e->message_as_Subscribe();
    std::size_t chars = s->clip() ? s->clip()->size() : 0;
    std::size_t strings = 1;
    if (s->joints()) {
      for (const auto* joint : *s->joints()) chars += joint ? joint->size() : 0;
      strings += s->joints()->size();
    }
    EXPECT_LE(chars, strings * body.size());
  }
  // Flips in padding or in scalar fields leave a valid buffer, so some are accepted.
  EXPECT_GT(accepted, 0);
}

TEST(VerifyEnvelope, RandomBytesNeverVerify) {
  std::mt19937 rng(99);
  int refused = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    std::vector<std::uint8_t> body(12 + rng() % 120);
    for (auto& byte : body) byte = std::uint8_t(rng());
    // Random bytes would almost never carry a matching prefix and the identifier, which would
    // test only the first two checks: give them both, so the Verifier itself has to say no.
    const std::uint32_t body_bytes = std::uint32_t(body.size() - kSizePrefixBytes);
    std::memcpy(body.data(), &body_bytes, sizeof body_bytes);
    std::memcpy(body.data() + 8, "INBT", 4);
    // Every other trial the root offset points inside the buffer (4-byte aligned, past the
    // identifier), so the Verifier gets as far as the random table and its vtable.
    if (trial % 2 == 1 && body_bytes >= 12) {
      const std::uint32_t root = 8 + 4 * std::uint32_t(rng() % ((body_bytes - 8) / 4));
      std::memcpy(body.data() + kSizePrefixBytes, &root, sizeof root);
    }
    const Result<const Envelope*> envelope = verify_envelope(body);
    EXPECT_FALSE(envelope.ok()) << "trial " << trial << ": " << body.size()
                                << " random bytes verified as a "
                                << message_name((*envelope)->message_type());
    if (!envelope.ok()) {
      EXPECT_FALSE(envelope.error().message.empty()) << "trial " << trial;
      ++refused;
    }
  }
  EXPECT_EQ(refused, 20000);
}

TEST(VerifyEnvelope, PassesUnknownUnionTagsForTheReceiverToRefuse) {
  // A newer peer's message type: a well-formed table under a tag this build does not know. The
  // generated verifier cannot check it and accepts it; is_known_message must say no.
  flatbuffers::FlatBufferBuilder b;
  const auto table = CreatePing(b, 5);
  const auto envelope = CreateEnvelope(b, 8, static_cast<Message>(200), table.Union());
  FinishSizePrefixedEnvelopeBuffer(b, envelope);
  const std::vector<std::uint8_t> body = message_of(b);
  const Result<const Envelope*> verified = verify_envelope(body);
  ASSERT_TRUE(verified.ok()) << verified.error().message;
  EXPECT_FALSE(is_known_message((*verified)->message_type()));
  EXPECT_EQ(message_name((*verified)->message_type()), "unknown (200)");
}

TEST(KnownMessages, AreExactlyTheSchemaUnionMembers) {
  EXPECT_FALSE(is_known_message(Message::NONE));
  int known = 0;
  for (int tag = 0; tag < 256; ++tag) known += is_known_message(static_cast<Message>(tag));
  // Hello … Error, Ack (1.3), ChangeComposition and CompositionChanged (1.4), Heartbeat (1.5)
  // in schema/inbetween.fbs.
  EXPECT_EQ(known, 18);
  EXPECT_TRUE(is_known_message(Message::Heartbeat));
  EXPECT_TRUE(is_known_message(Message::Hello));
  EXPECT_TRUE(is_known_message(Message::Error));
  EXPECT_TRUE(is_known_message(Message::Ack));
  EXPECT_TRUE(is_known_message(Message::CompositionChanged));
  EXPECT_EQ(message_name(Message::PoseFrame), "PoseFrame");
  EXPECT_EQ(error_code_name(ErrorCode::UnknownClip), "UnknownClip");
  EXPECT_EQ(error_code_name(static_cast<ErrorCode>(999)), "code 999");
}

TEST(Conversions, TransformRoundTripsBitForBit) {
  inbetween::Transform t;
  t.translation = glm::vec3(1.5f, -2.25f, 1e-7f);
  t.rotation = glm::quat(0.5f, -0.5f, 0.5f, -0.5f);  // w, x, y, z
  t.scale = glm::vec3(2.0f, 3.0f, 0.125f);
  const protocol::Transform wire = to_wire(t);
  // On the wire the quaternion is x, y, z, w.
  EXPECT_EQ(wire.rotation().x(), -0.5f);
  EXPECT_EQ(wire.rotation().y(), 0.5f);
  EXPECT_EQ(wire.rotation().z(), -0.5f);
  EXPECT_EQ(wire.rotation().w(), 0.5f);
  const inbetween::Transform back = from_wire(wire);
  EXPECT_EQ(back.translation, t.translation);
  EXPECT_EQ(back.rotation, t.rotation);
  EXPECT_EQ(back.scale, t.scale);
}

TEST(Conversions, AffineKeepsTheUpperRowsColumnByColumn) {
  // A hand-built affine matrix: column c holds (c*10 + row) in rows 0..2 and (0|1) in row 3.
  glm::mat4 m(0.0f);
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 3; ++r) m[c][r] = float(c * 10 + r);
  }
  m[3][3] = 1.0f;
  const Affine a = to_wire(m);
  EXPECT_EQ(a.c0().x(), 0.0f);
  EXPECT_EQ(a.c1().y(), 11.0f);
  EXPECT_EQ(a.c2().z(), 22.0f);
  EXPECT_EQ(a.c3().x(), 30.0f);
  EXPECT_EQ(from_wire(a), m);
}

}  // namespace
}  // namespace inbetween::protocol
