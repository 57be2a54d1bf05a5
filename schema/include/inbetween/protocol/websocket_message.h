// Verifying a message that arrived over the WebSocket transport (schema/README.md, "Over a
// WebSocket"): a binary message holds an Envelope without the TCP size prefix. Writers may build
// it as a plain FlatBuffer (Finish: fields aligned from the message's first byte) or as a
// size-prefixed one sent without its prefix (fields aligned from 4 bytes before it, as the
// server's own messages are); the bytes mean the same either way, only their padding differs,
// so both are accepted.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "inbetween/protocol/wire.h"
#include "inbetween/result.h"

namespace inbetween::protocol {

// Free bytes a receiver keeps in front of a WebSocket message's body for
// verify_websocket_message: the body starts 8-byte aligned, with room to shift it by 4.
inline constexpr std::size_t kWebSocketHeadroom = 8;

// message: kWebSocketHeadroom free bytes, then the body, in a buffer starting 8-byte aligned (a
// fresh allocation). Checks the body as a plain FlatBuffer in place, else moves it 4 bytes down
// behind a size prefix and checks it as verify_envelope does. The envelope points into message.
Result<const Envelope*> verify_websocket_message(std::span<std::uint8_t> message,
                                                 const VerifyLimits& limits = {});

}  // namespace inbetween::protocol
