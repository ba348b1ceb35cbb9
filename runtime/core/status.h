// Errors as values: Status (ok or an error with a code and a message a user can act on) and
// Result<T> (a value or the Status that explains why there is none).
//
// Untrusted input (files, messages, requests) reports problems through these types; broken
// invariants inside the program use FUSION_CHECK, which aborts with the failed condition.
// All types here are value types: thread-compatible, not internally synchronised.
#pragma once

#include <cstdlib>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>

namespace fusion {

enum class ErrorCode {
  kOk = 0,
  kInvalidArgument,     // the caller's input is malformed (bad value, wrong shape, bad field)
  kNotFound,            // a file, array, joint or session does not exist
  kParseError,          // a text or binary format could not be read (file and line in message)
  kIoError,             // the operating system refused a read or write
  kUnsupported,         // valid input that this build does not handle (dtype, version, ...)
  kFailedPrecondition,  // the call is valid but the object is not in a state to serve it
  kOutOfRange,          // an index or time outside what exists
  kResourceExhausted,   // a limit (size, rate, sessions) was reached
  kInternal,            // a bug: an invariant failed where it could be reported
};

// Short lower-case name of a code, e.g. "invalid argument".
std::string_view error_code_name(ErrorCode code);

class [[nodiscard]] Status {
 public:
  // An ok status.
  Status() = default;

  static Status error(ErrorCode code, std::string message) {
    return Status(code, std::move(message));
  }

  bool ok() const { return code_ == ErrorCode::kOk; }
  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }

  // Prefixes the message with what was being done: "loading 'a.npz': array 'f' missing".
  Status with_context(std::string_view context) const&;
  Status with_context(std::string_view context) &&;

  // "invalid argument: <message>", or "ok".
  std::string to_string() const;

 private:
  Status(ErrorCode code, std::string message) : code_(code), message_(std::move(message)) {}

  ErrorCode code_ = ErrorCode::kOk;
  std::string message_;
};

inline Status ok_status() { return Status(); }

namespace detail {
[[noreturn]] void check_failed(const char* file, int line, const char* condition,
                               std::string_view message);
}  // namespace detail

// Aborts with file, line and condition when an invariant of the program does not hold.
#define FUSION_CHECK(condition, message)                                       \
  do {                                                                         \
    if (!(condition)) [[unlikely]] {                                           \
      ::fusion::detail::check_failed(__FILE__, __LINE__, #condition, message); \
    }                                                                          \
  } while (false)

template <typename T>
class [[nodiscard]] Result {
  static_assert(!std::is_same_v<std::decay_t<T>, Status>, "Result<Status> makes no sense");

 public:
  Result(T value) : state_(std::in_place_index<0>, std::move(value)) {}        // NOLINT: implicit
  Result(Status status) : state_(std::in_place_index<1>, std::move(status)) {  // NOLINT
    FUSION_CHECK(!std::get<1>(state_).ok(), "a Result built from a Status must hold an error");
  }

  bool ok() const { return state_.index() == 0; }

  // The error; an ok status when a value is held.
  Status status() const { return ok() ? Status() : std::get<1>(state_); }

  // The value. Calling these on an error is a bug and aborts with the error's message.
  T& value() & { return std::get<0>(checked()); }
  const T& value() const& { return std::get<0>(checked()); }
  T&& value() && { return std::get<0>(std::move(checked())); }

  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Status>& checked() {
    if (!ok())
      detail::check_failed(__FILE__, __LINE__, "result.ok()", std::get<1>(state_).to_string());
    return state_;
  }
  const std::variant<T, Status>& checked() const {
    if (!ok())
      detail::check_failed(__FILE__, __LINE__, "result.ok()", std::get<1>(state_).to_string());
    return state_;
  }

  std::variant<T, Status> state_;
};

}  // namespace fusion

#define FUSION_CONCAT_INNER(a, b) a##b
#define FUSION_CONCAT(a, b) FUSION_CONCAT_INNER(a, b)

// Returns the Status of `expr` from the enclosing function when it is an error.
#define FUSION_RETURN_IF_ERROR(expr)                 \
  do {                                               \
    ::fusion::Status fusion_status_ = (expr);        \
    if (!fusion_status_.ok()) return fusion_status_; \
  } while (false)

// `lhs = value of expr`, or returns the error from the enclosing function.
#define FUSION_ASSIGN_OR_RETURN(lhs, expr) \
  FUSION_ASSIGN_OR_RETURN_IMPL(FUSION_CONCAT(fusion_result_, __LINE__), lhs, expr)
#define FUSION_ASSIGN_OR_RETURN_IMPL(result, lhs, expr) \
  auto result = (expr);                                 \
  if (!result.ok()) return result.status();             \
  lhs = std::move(result).value()
