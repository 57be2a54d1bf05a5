// What both sides of the C API share: versions, the per-thread last error and string copies.
#include <algorithm>
#include <cstring>

#include "boundary.h"
#include "inbetween/inbetween.h"

namespace inbetween::capi {

Result<LoopMode> to_loop_mode(inbetween_loop_mode loop) {
  switch (loop) {
    case INBETWEEN_LOOP_CLAMP:
      return LoopMode::kClamp;
    case INBETWEEN_LOOP_LOOP:
      return LoopMode::kLoop;
    case INBETWEEN_LOOP_PINGPONG:
      return LoopMode::kPingPong;
  }
  return make_error("loop mode ", int(loop),
                    " is not one of INBETWEEN_LOOP_CLAMP, _LOOP or _PINGPONG");
}

std::string& last_error() {
  thread_local std::string message;
  return message;
}

inbetween_status copy_string(std::string_view text, char* buffer, std::size_t capacity,
                             std::size_t* length) {
  if (length) *length = text.size();
  if (capacity == 0 && !buffer) return INBETWEEN_OK;  // asking for the length only
  if (!buffer) return fail(INBETWEEN_ERROR_INVALID_ARGUMENT, "buffer is NULL");
  const std::size_t n = std::min(text.size(), capacity ? capacity - 1 : 0);
  if (capacity) {
    std::memcpy(buffer, text.data(), n);
    buffer[n] = '\0';
  }
  if (n < text.size()) {
    return fail(INBETWEEN_ERROR_BUFFER_TOO_SMALL, "a buffer of ", capacity, " bytes for ",
                text.size() + 1, " bytes ('", text, "')");
  }
  return INBETWEEN_OK;
}

}  // namespace inbetween::capi

extern "C" {

const char* inbetween_version(void) { return INBETWEEN_C_VERSION; }

int inbetween_abi_version(void) { return INBETWEEN_ABI_VERSION; }

const char* inbetween_last_error(void) { return inbetween::capi::last_error().c_str(); }

const char* inbetween_status_name(inbetween_status status) {
  switch (status) {
    case INBETWEEN_OK:
      return "INBETWEEN_OK";
    case INBETWEEN_ERROR_INVALID_ARGUMENT:
      return "INBETWEEN_ERROR_INVALID_ARGUMENT";
    case INBETWEEN_ERROR_BUFFER_TOO_SMALL:
      return "INBETWEEN_ERROR_BUFFER_TOO_SMALL";
    case INBETWEEN_ERROR_NOT_FOUND:
      return "INBETWEEN_ERROR_NOT_FOUND";
    case INBETWEEN_ERROR_FILE:
      return "INBETWEEN_ERROR_FILE";
    case INBETWEEN_ERROR_CONNECTION:
      return "INBETWEEN_ERROR_CONNECTION";
    case INBETWEEN_ERROR_SERVER:
      return "INBETWEEN_ERROR_SERVER";
    case INBETWEEN_ERROR_TIMEOUT:
      return "INBETWEEN_ERROR_TIMEOUT";
    case INBETWEEN_ERROR_INTERNAL:
      return "INBETWEEN_ERROR_INTERNAL";
  }
  return "unknown status";
}

}  // extern "C"
