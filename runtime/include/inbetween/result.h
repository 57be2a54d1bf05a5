// Result<T>: the value of an operation that can fail for a reason the caller must handle — a bad
// file, a refused request — shaped like std::expected (which GCC 12 lacks under C++20).
// Contract violations (bugs) are asserts instead; no exception crosses a module boundary.
#pragma once

#include <cassert>
#include <charconv>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>

namespace inbetween {

// A failure with a human-readable message that says what was wrong and where.
struct Error {
  std::string message;
};

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : state_(std::in_place_index<0>, std::move(value)) {}  // NOLINT: implicit
  Result(Error error) : state_(std::in_place_index<1>, std::move(error)) {}  // NOLINT: implicit

  bool ok() const { return state_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & { assert(ok()); return std::get<0>(state_); }
  const T& value() const& { assert(ok()); return std::get<0>(state_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(state_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const Error& error() const { assert(!ok()); return std::get<1>(state_); }

 private:
  std::variant<T, Error> state_;
};

// Result<void>: success or an Error.
template <>
class [[nodiscard]] Result<void> {
 public:
  Result() = default;
  Result(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT: implicit

  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const { assert(!ok_); return error_; }

 private:
  Error error_;
  bool ok_ = true;
};

using Status = Result<void>;

// Builds an Error from pieces, for messages such as make_error("track ", i, ": key ", k, " is NaN").
template <class... Parts>
Error make_error(const Parts&... parts) {
  std::string message;
  auto append = [&message](const auto& part) {
    if constexpr (std::is_convertible_v<decltype(part), std::string_view>) {
      message += std::string_view(part);
    } else if constexpr (std::is_floating_point_v<std::remove_cvref_t<decltype(part)>>) {
      // Shortest round-trip form ("0.1", "1e-07", "nan"): std::to_string's fixed six decimals
      // would print a tiny time as "0.000000" and hide what was wrong.
      char buffer[64];
      const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, part);
      message.append(buffer, ec == std::errc() ? end : buffer);
    } else {
      message += std::to_string(part);
    }
  };
  (append(parts), ...);
  return Error{std::move(message)};
}

}  // namespace inbetween
