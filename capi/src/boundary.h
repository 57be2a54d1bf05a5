// The C boundary: every exported function runs its body through guarded(), which turns any C++
// exception into INBETWEEN_ERROR_INTERNAL, and reports errors through fail(), which keeps the
// message for inbetween_last_error() on the calling thread.
#pragma once

#include <exception>
#include <new>
#include <string>
#include <string_view>

#include "inbetween/clip.h"
#include "inbetween/inbetween.h"
#include "inbetween/result.h"

namespace inbetween::capi {

// The calling thread's last error message.
std::string& last_error();

// The runtime's loop mode for a C one; an error naming the value for anything else.
Result<LoopMode> to_loop_mode(inbetween_loop_mode loop);

template <class... Parts>
inbetween_status fail(inbetween_status status, const Parts&... parts) {
  last_error() = make_error(parts...).message;
  return status;
}

// Runs body (returning an inbetween_status) so that no exception leaves it.
template <class Body>
inbetween_status guarded(Body&& body) noexcept {
  try {
    return body();
  } catch (const std::bad_alloc&) {
    last_error() = "out of memory";
  } catch (const std::exception& e) {
    try {
      last_error() = std::string("internal error: ") + e.what();
    } catch (...) {
    }
  } catch (...) {
    last_error() = "internal error: an unknown exception";
  }
  return INBETWEEN_ERROR_INTERNAL;
}

// snprintf-style copy of text into the caller's buffer (see the header's conventions).
inbetween_status copy_string(std::string_view text, char* buffer, std::size_t capacity,
                             std::size_t* length);

}  // namespace inbetween::capi
