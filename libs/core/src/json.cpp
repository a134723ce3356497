#include "afm/core/json.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "afm/core/json_limits.hpp"
#include "afm/core/path_policy.hpp"

namespace afm {
namespace {
std::string Range(double lo, double hi) {
  std::ostringstream os;
  os << "[" << lo << ", " << hi << "]";
  return os.str();
}
}  // namespace

JsonReader::JsonReader(const Json& j, std::string path) : j_(j), path_(std::move(path)) {
  if (!j_.is_object()) status_ = Status::InvalidArgument(path_ + ": expected a JSON object");
}

bool JsonReader::has(const std::string& key) const { return j_.is_object() && j_.contains(key); }

void JsonReader::fail(const std::string& key, const std::string& what) {
  if (status_.ok()) status_ = Status::InvalidArgument(path_of(key) + ": " + what);
}

void JsonReader::merge(const Status& s) {
  if (status_.ok() && !s.ok()) status_ = s;
}

double JsonReader::number(const std::string& key, double lo, double hi) {
  seen_.insert(key);
  if (!has(key)) {
    fail(key, "missing (required number in " + Range(lo, hi) + ")");
    return lo;
  }
  const Json& v = j_.at(key);
  if (!v.is_number()) {
    fail(key, "must be a number in " + Range(lo, hi));
    return lo;
  }
  double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi) {
    std::ostringstream os;
    os << "value " << x << " out of range " << Range(lo, hi);
    fail(key, os.str());
    return lo;
  }
  return x;
}

double JsonReader::number_or(const std::string& key, double def, double lo, double hi) {
  if (!has(key)) {
    seen_.insert(key);
    return def;
  }
  return number(key, lo, hi);
}

int JsonReader::integer(const std::string& key, int lo, int hi) {
  seen_.insert(key);
  if (!has(key)) {
    fail(key, "missing (required integer in " + Range(lo, hi) + ")");
    return lo;
  }
  const Json& v = j_.at(key);
  if (!v.is_number_integer()) {
    fail(key, "must be an integer in " + Range(lo, hi));
    return lo;
  }
  long long x = v.get<long long>();
  if (x < lo || x > hi) {
    fail(key, "value " + std::to_string(x) + " out of range " + Range(lo, hi));
    return lo;
  }
  return static_cast<int>(x);
}

int JsonReader::integer_or(const std::string& key, int def, int lo, int hi) {
  if (!has(key)) {
    seen_.insert(key);
    return def;
  }
  return integer(key, lo, hi);
}

bool JsonReader::boolean_or(const std::string& key, bool def) {
  seen_.insert(key);
  if (!has(key)) return def;
  if (!j_.at(key).is_boolean()) {
    fail(key, "must be true or false");
    return def;
  }
  return j_.at(key).get<bool>();
}

std::string JsonReader::string(const std::string& key) {
  seen_.insert(key);
  if (!has(key)) {
    fail(key, "missing (required string)");
    return {};
  }
  if (!j_.at(key).is_string()) {
    fail(key, "must be a string");
    return {};
  }
  return j_.at(key).get<std::string>();
}

std::string JsonReader::string_or(const std::string& key, const std::string& def) {
  if (!has(key)) {
    seen_.insert(key);
    return def;
  }
  return string(key);
}

static std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::string("\"") + v[i] + "\"";
  return s;
}

std::string JsonReader::choice(const std::string& key, const std::vector<std::string>& allowed) {
  std::string s = string(key);
  if (!status_.ok()) return s;
  for (const auto& a : allowed)
    if (a == s) return s;
  // A client's value is quoted whole only when short: a refusal never echoes megabytes back.
  const std::string quoted =
      s.size() <= 64 ? "\"" + s + "\"" : "\"" + s.substr(0, 64) + "...\" (" + std::to_string(s.size()) + " characters)";
  fail(key, quoted + " is not one of " + Join(allowed));
  return s;
}

std::string JsonReader::choice_or(const std::string& key, const std::string& def, const std::vector<std::string>& allowed) {
  if (!has(key)) {
    seen_.insert(key);
    return def;
  }
  return choice(key, allowed);
}

std::vector<double> JsonReader::numbers_or(const std::string& key, double lo, double hi) {
  seen_.insert(key);
  std::vector<double> out;
  if (!has(key)) return out;
  const Json& v = j_.at(key);
  if (!v.is_array()) {
    fail(key, "must be an array of numbers in " + Range(lo, hi));
    return out;
  }
  for (size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>()) || v[i].get<double>() < lo || v[i].get<double>() > hi) {
      fail(key + "[" + std::to_string(i) + "]", "must be a number in " + Range(lo, hi));
      return {};
    }
    out.push_back(v[i].get<double>());
  }
  return out;
}

const Json* JsonReader::object(const std::string& key, bool required) {
  seen_.insert(key);
  if (!has(key)) {
    if (required) fail(key, "missing (required object)");
    return nullptr;
  }
  if (!j_.at(key).is_object()) {
    fail(key, "must be an object");
    return nullptr;
  }
  return &j_.at(key);
}

const Json* JsonReader::array(const std::string& key, bool required) {
  seen_.insert(key);
  if (!has(key)) {
    if (required) fail(key, "missing (required array)");
    return nullptr;
  }
  if (!j_.at(key).is_array()) {
    fail(key, "must be an array");
    return nullptr;
  }
  return &j_.at(key);
}

void JsonReader::reject_unknown() {
  if (!j_.is_object()) return;
  for (auto it = j_.begin(); it != j_.end(); ++it) {
    if (!seen_.count(it.key()) && it.key() != "comment" && it.key().rfind("_", 0) != 0) {
      // A client's key is named whole only when short (a refusal never echoes megabytes back).
      const std::string& k = it.key();
      fail(k.size() <= 64 ? k : k.substr(0, 64) + "...",
           k.size() <= 64 ? "unknown field" : "unknown field (a key of " + std::to_string(k.size()) + " characters)");
      return;
    }
  }
}

Result<Json> ReadJsonFile(const std::string& path) { return ReadJsonFile(path, kFileJsonLimits); }

Result<Json> ReadJsonFile(const std::string& path, const JsonLimits& limits) {
  auto text = ReadRegularFile(path, limits.max_bytes, "");
  if (!text.ok()) return text.status();
  auto j = ParseJsonText(*text, limits, path, /*comments=*/true);
  if (!j.ok() && j.message().rfind(path + ": not JSON: ", 0) == 0)
    return Status::InvalidArgument(path + ": invalid JSON: " + j.message().substr(path.size() + 12));
  return j;
}

Status WriteJsonFile(const std::string& path, const Json& j) {
  std::ofstream out(path);
  if (!out) return Status::Io(path + ": cannot write: " + std::strerror(errno));
  out << j.dump(2) << "\n";
  out.close();  // the last buffer's write is checked too (disk full)
  return out ? Status::Ok() : Status::Io(path + ": write failed: " + std::strerror(errno));
}

}  // namespace afm
