// Why a request was refused: the code and message of the Error the client gets.
#pragma once

#include <string>

#include "inbetween/protocol/wire.h"

namespace inbetween::server {

struct Refusal {
  protocol::ErrorCode code = protocol::ErrorCode::BadRequest;
  std::string message;
};

}  // namespace inbetween::server
