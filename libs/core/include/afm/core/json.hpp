// Loading JSON with field-named errors. A JsonReader walks one object; every accessor records the
// first error as "<path>.<field>: <what> (allowed <range>)" and returns a default, so a loader
// reads all fields then checks reader.status() once. Unknown fields are reported too, so a typo
// in a profile never silently falls back to a default.
#pragma once
#include <nlohmann/json.hpp>

#include <set>
#include <string>
#include <vector>

#include "afm/core/status.hpp"

namespace afm {

using Json = nlohmann::json;

class JsonReader {
 public:
  JsonReader(const Json& j, std::string path);

  bool has(const std::string& key) const;
  // Required number in [lo, hi].
  double number(const std::string& key, double lo, double hi);
  // Optional number in [lo, hi]; def when absent.
  double number_or(const std::string& key, double def, double lo, double hi);
  int integer(const std::string& key, int lo, int hi);
  int integer_or(const std::string& key, int def, int lo, int hi);
  bool boolean_or(const std::string& key, bool def);
  std::string string(const std::string& key);
  std::string string_or(const std::string& key, const std::string& def);
  // Required string from a fixed set of choices.
  std::string choice(const std::string& key, const std::vector<std::string>& allowed);
  std::string choice_or(const std::string& key, const std::string& def, const std::vector<std::string>& allowed);
  std::vector<double> numbers_or(const std::string& key, double lo, double hi);
  // Sub-object / array access (records an error if present but of the wrong type).
  const Json* object(const std::string& key, bool required);
  const Json* array(const std::string& key, bool required);
  std::string path_of(const std::string& key) const { return path_ + "." + key; }

  // Record an error found by the caller (cross-field checks).
  void fail(const std::string& key, const std::string& what);
  // Error for any key not read so far (call last).
  void reject_unknown();
  // Merge the first error of a nested reader.
  void merge(const Status& s);
  Status status() const { return status_; }
  bool ok() const { return status_.ok(); }

 private:
  const Json& j_;
  std::string path_;
  std::set<std::string> seen_;
  Status status_;
};

// The end of a FromJson that read value with r: unknown fields are refused, then the value's own
// check runs; the first error is returned. The check is T::Validate(path) when T has one (it names
// its fields under path itself), else T::Validate(), whose error keeps its code and gets "<path>: "
// in front.
template <typename T>
Result<T> FinishFromJson(JsonReader& r, T value, const std::string& path) {
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if constexpr (requires { value.Validate(path); }) {
    AFM_RETURN_IF_ERROR(value.Validate(path));
  } else {
    Status v = value.Validate();
    if (!v.ok()) return v.WithPrefix(path);
  }
  return value;
}

// A JSON file (comments allowed): a regular file (opened O_NONBLOCK: a FIFO or device is refused,
// never waited on) within limits (default kFileJsonLimits of json_limits.hpp: 64 MiB, depth 64),
// checked by the non-recursive pre-scan before it is parsed.
struct JsonLimits;
Result<Json> ReadJsonFile(const std::string& path);
Result<Json> ReadJsonFile(const std::string& path, const JsonLimits& limits);
Status WriteJsonFile(const std::string& path, const Json& j);

}  // namespace afm
