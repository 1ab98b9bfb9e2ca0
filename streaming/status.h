// Status and Result<T>: how every mend module reports failure.
//
// Nothing throws across a module boundary. A function that can fail returns
// Status (no value) or Result<T> (a value or a Status). A Status carries a code
// and a message a user can act on ("85_02.c3d: parameter section points past
// the end of the file (block 12 of 10)"). This is a small, self-contained type
// rather than std::expected so the same headers compile under clang 14, which
// builds the fuzzers and lacks the C++23 concepts libstdc++'s <expected> needs.
#ifndef MEND_STREAMING_STATUS_H_
#define MEND_STREAMING_STATUS_H_

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace mend {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,   // the caller passed something malformed
  kNotFound,          // a file, stream or key that does not exist
  kCorrupt,           // a file or message whose contents disagree with themselves
  kOutOfRange,        // a value or size beyond a configured limit
  kFailedPrecondition,// an operation in the wrong state (frame before description)
  kUnavailable,       // a transport or resource that is not reachable now
  kInternal,          // a bug: an invariant that should have held
  kIoError,           // the operating system refused a read or write
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;  // OK
  Status(StatusCode code, std::string message)
      : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }
  static Status InvalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
  static Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
  static Status Corrupt(std::string m) { return {StatusCode::kCorrupt, std::move(m)}; }
  static Status OutOfRange(std::string m) { return {StatusCode::kOutOfRange, std::move(m)}; }
  static Status FailedPrecondition(std::string m) { return {StatusCode::kFailedPrecondition, std::move(m)}; }
  static Status Unavailable(std::string m) { return {StatusCode::kUnavailable, std::move(m)}; }
  static Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }
  static Status IoError(std::string m) { return {StatusCode::kIoError, std::move(m)}; }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "corrupt: <message>", or "ok".
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

// A value or the Status that explains why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit on purpose
  Result(Status status) : status_(std::move(status)) {  // NOLINT
    assert(!status_.ok() && "Result built from an OK status has no value");
    if (status_.ok()) status_ = Status::Internal("Result built from OK status without a value");
  }

  bool ok() const { return value_.has_value(); }
  const Status& status() const { return status_; }
  T& value() & { assert(ok()); return *value_; }
  const T& value() const& { assert(ok()); return *value_; }
  T&& value() && { assert(ok()); return std::move(*value_); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

 private:
  std::optional<T> value_;
  Status status_;
};

}  // namespace mend

#endif  // MEND_STREAMING_STATUS_H_
