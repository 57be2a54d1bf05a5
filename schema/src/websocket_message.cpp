#include "inbetween/protocol/websocket_message.h"

#include <cstring>

namespace inbetween::protocol {

Result<const Envelope*> verify_websocket_message(std::span<std::uint8_t> message,
                                                 const VerifyLimits& limits) {
  if (message.size() < kWebSocketHeadroom + kMinMessageBytes) {
    return make_error("message of ", message.size() - std::min(message.size(), kWebSocketHeadroom),
                      " bytes cannot hold an envelope");
  }
  std::span<std::uint8_t> body = message.subspan(kWebSocketHeadroom);
  if (body.size() >= FLATBUFFERS_MAX_BUFFER_SIZE) {
    return make_error("message of ", body.size(), " bytes exceeds the FlatBuffers limit");
  }
  // As a plain FlatBuffer, aligned from its own first byte (the body sits 8-byte aligned).
  if (EnvelopeBufferHasIdentifier(body.data())) {
    flatbuffers::Verifier::Options options;
    options.max_depth = limits.max_depth;
    options.max_tables = limits.max_tables;
    options.check_alignment = true;
    flatbuffers::Verifier verifier(body.data(), body.size(), options);
    if (VerifyEnvelopeBuffer(verifier)) {
      const Envelope* envelope = GetEnvelope(body.data());
      if (envelope->message_type() != Message::NONE && envelope->message() == nullptr) {
        return make_error("message of type ", message_name(envelope->message_type()),
                          " has no table");
      }
      return envelope;
    }
  }
  // As a size-prefixed buffer without its prefix: put the prefix back in front, at the aligned
  // start of the buffer, and check the whole.
  flatbuffers::WriteScalar<flatbuffers::uoffset_t>(message.data(),
                                                    flatbuffers::uoffset_t(body.size()));
  std::memmove(message.data() + kSizePrefixBytes, body.data(), body.size());
  return verify_envelope(message.first(kSizePrefixBytes + body.size()), limits);
}

}  // namespace inbetween::protocol
