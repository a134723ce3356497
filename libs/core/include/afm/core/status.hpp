// Errors as values. A Status is either ok or carries a human-readable message that names the
// offending field and its allowed range (user input) or the failed operation (I/O, solver).
// Nothing on the real-time path throws; configuration code returns Status / Result<T>.
#pragma once
#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace afm {

class Status {
 public:
  Status() = default;
  static Status Ok() { return Status(); }
  static Status Error(std::string message) {
    Status s;
    s.message_ = std::move(message);
    s.ok_ = false;
    return s;
  }
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const std::string& message() const { return message_; }

 private:
  bool ok_ = true;
  std::string message_;
};

// A value or an error message. Access value() only after checking ok().
template <typename T>
class Result {
 public:
  Result(T value) : v_(std::move(value)) {}          // NOLINT: implicit by design
  Result(Status error) : v_(std::move(error)) {}     // NOLINT: must be an error status
  bool ok() const { return std::holds_alternative<T>(v_); }
  explicit operator bool() const { return ok(); }
  T& value() { return std::get<T>(v_); }
  const T& value() const { return std::get<T>(v_); }
  T& operator*() { return value(); }
  const T& operator*() const { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  Status status() const { return ok() ? Status::Ok() : std::get<Status>(v_); }
  std::string message() const { return ok() ? std::string() : std::get<Status>(v_).message(); }

 private:
  std::variant<T, Status> v_;
};

}  // namespace afm

// Propagate an error Status from an expression returning Status.
#define AFM_RETURN_IF_ERROR(expr)            \
  do {                                       \
    ::afm::Status afm_status_ = (expr);      \
    if (!afm_status_.ok()) return afm_status_; \
  } while (0)
