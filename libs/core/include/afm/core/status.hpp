// Errors as values. A Status is either ok or carries a code (what kind of failure: callers branch
// on it) and a human-readable message that names the offending field and its allowed range (user
// input) or the failed operation (I/O, solver). Control flow never matches the message text.
// Nothing on the real-time path throws; configuration code returns Status / Result<T>.
#pragma once
#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace afm {

// The kinds of failure. A caller decides what to do from the code alone:
//   kInvalidArgument    bad user input (job, profile, option, message field); the message names
//                       the field and its allowed range. Repeating the request cannot help.
//   kOutOfRange         a value or an index beyond what the data holds (e.g. a time past the end
//                       of a recording); the input itself may be well-formed.
//   kNotFound           a named thing (file, profile, controller, job) does not exist.
//   kAlreadyExists      a thing to create exists already (e.g. a job id).
//   kFailedPrecondition the system is not in the state the operation needs (e.g. select a
//                       controller during a run, fit before any data).
//   kUnavailable        a peer or a transport is absent or was lost (a service not running, a
//                       controller that stopped answering, a lost plan or block): the instrument,
//                       not the request, failed; the request may succeed when repeated.
//   kDeadlineExceeded   an operation did not finish in its time budget.
//   kCancelled          stopped on request.
//   kResourceExhausted  out of a bounded resource (memory pool, queue slots, samples).
//   kDataLoss           stored data is corrupt or truncated (unreadable recording or queue file).
//   kIo                 the operating system refused a file or directory operation.
//   kUnimplemented      the operation exists in the interface but not for this object.
//   kInternal           an invariant of this program failed (a bug).
//   kUnknown            made by no code any more (reports of earlier versions carry it: "unknown").
enum class StatusCode {
  kOk = 0,
  kInvalidArgument,
  kOutOfRange,
  kNotFound,
  kAlreadyExists,
  kFailedPrecondition,
  kUnavailable,
  kDeadlineExceeded,
  kCancelled,
  kResourceExhausted,
  kDataLoss,
  kIo,
  kUnimplemented,
  kInternal,
  kUnknown,
};

// "ok", "invalid_argument", ... (snake case of the enumerator; stable: logs and JSON carry it).
const char* ToString(StatusCode c);

class Status {
 public:
  Status() = default;
  static Status Ok() { return Status(); }
  // An error of the given code; code must not be kOk (it is taken as kInternal then).
  static Status Make(StatusCode code, std::string message) {
    Status s;
    s.code_ = code == StatusCode::kOk ? StatusCode::kInternal : code;
    s.message_ = std::move(message);
    return s;
  }
  static Status InvalidArgument(std::string m) { return Make(StatusCode::kInvalidArgument, std::move(m)); }
  static Status OutOfRange(std::string m) { return Make(StatusCode::kOutOfRange, std::move(m)); }
  static Status NotFound(std::string m) { return Make(StatusCode::kNotFound, std::move(m)); }
  static Status AlreadyExists(std::string m) { return Make(StatusCode::kAlreadyExists, std::move(m)); }
  static Status FailedPrecondition(std::string m) { return Make(StatusCode::kFailedPrecondition, std::move(m)); }
  static Status Unavailable(std::string m) { return Make(StatusCode::kUnavailable, std::move(m)); }
  static Status DeadlineExceeded(std::string m) { return Make(StatusCode::kDeadlineExceeded, std::move(m)); }
  static Status Cancelled(std::string m) { return Make(StatusCode::kCancelled, std::move(m)); }
  static Status ResourceExhausted(std::string m) { return Make(StatusCode::kResourceExhausted, std::move(m)); }
  static Status DataLoss(std::string m) { return Make(StatusCode::kDataLoss, std::move(m)); }
  static Status Io(std::string m) { return Make(StatusCode::kIo, std::move(m)); }
  static Status Unimplemented(std::string m) { return Make(StatusCode::kUnimplemented, std::move(m)); }
  static Status Internal(std::string m) { return Make(StatusCode::kInternal, std::move(m)); }

  bool ok() const { return code_ == StatusCode::kOk; }
  explicit operator bool() const { return ok(); }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // The same code with context put in front of the message ("<prefix>: <message>").
  Status WithPrefix(const std::string& prefix) const { return ok() ? *this : Make(code_, prefix + ": " + message_); }

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

// A value or an error Status. Access value() only after checking ok().
template <typename T>
class Result {
 public:
  Result(T value) : v_(std::move(value)) {}      // NOLINT: implicit by design
  Result(Status error) : v_(std::move(error)) {  // NOLINT: must be an error status
    if (std::get<Status>(v_).ok()) v_ = Status::Internal("Result constructed from an ok Status");
  }
  bool ok() const { return std::holds_alternative<T>(v_); }
  explicit operator bool() const { return ok(); }
  T& value() { return std::get<T>(v_); }
  const T& value() const { return std::get<T>(v_); }
  T& operator*() { return value(); }
  const T& operator*() const { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  Status status() const { return ok() ? Status::Ok() : std::get<Status>(v_); }
  StatusCode code() const { return ok() ? StatusCode::kOk : std::get<Status>(v_).code(); }
  std::string message() const { return ok() ? std::string() : std::get<Status>(v_).message(); }

 private:
  std::variant<T, Status> v_;
};

}  // namespace afm

// Propagate an error Status from an expression returning Status.
#define AFM_RETURN_IF_ERROR(expr)              \
  do {                                         \
    ::afm::Status afm_status_ = (expr);        \
    if (!afm_status_.ok()) return afm_status_; \
  } while (0)
