// Who may change something through the web view: the users file, password hashes, sessions and
// the per-session CSRF token, and a throttle on failed logins.
//
// Users file (afm-web-users/1, JSON; `afm web passwd FILE NAME` adds or replaces a user):
//   {"schema": "afm-web-users/1", "users": [{"name": "alice", "salt": HEX, "hash": HEX,
//     "iterations": 200000, "identity": "/abs/lab-pki/identities/alice"}]}
// name: 1 to 32 of a-z 0-9 _ - (DDS identity names use the same letters); salt: 16 random bytes;
// hash: PBKDF2-HMAC-SHA256(password, salt, iterations), 32 bytes; iterations [1000, 10^7];
// identity: the user's DDS identity folder (`afm web --secure`: required; without it unused).
#pragma once
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::web {

struct WebUser {
  std::string name;
  std::string salt_hex;
  std::string hash_hex;
  int iterations = 200000;
  std::string identity;  // DDS identity folder; empty: none
};

struct UsersFile {
  std::vector<WebUser> users;
  static Result<UsersFile> FromJson(const Json& j, const std::string& path);
  static Result<UsersFile> Load(const std::string& path);
  Json ToJson() const;
  Status Save(const std::string& path) const;  // written 0600
  const WebUser* Find(const std::string& name) const;
};

bool ValidUserName(const std::string& name);
// PBKDF2-HMAC-SHA256 as hex (64 digits); InvalidArgument for a bad salt or iteration count.
Result<std::string> HashPassword(const std::string& password, const std::string& salt_hex, int iterations);
// A user with a fresh random salt. Password: 8 to 1024 bytes.
Result<WebUser> MakeUser(const std::string& name, const std::string& password, const std::string& identity, int iterations = 200000);
// Constant-time comparison of the hash of `password` with the user's.
bool VerifyPassword(const WebUser& u, const std::string& password);
// `bytes` random bytes (OpenSSL RAND_bytes) as hex.
std::string RandomHex(int bytes);

struct Session {
  std::string token;  // the cookie's value (32 random bytes, hex)
  std::string csrf;   // the X-CSRF-Token every changing request must carry (32 random bytes, hex)
  std::string user;
  double created_s = 0, last_s = 0;  // the caller's clock (seconds)
};

// Sessions in memory (a restart of `afm web` logs everyone out). A session ends after idle_s
// without a request, or after max_age_s; at most max_sessions live (the oldest is dropped).
class Sessions {
 public:
  Sessions(double idle_s = 8 * 3600.0, double max_age_s = 24 * 3600.0, size_t max_sessions = 1000)
      : idle_s_(idle_s), max_age_s_(max_age_s), max_(max_sessions) {}
  Session Create(const std::string& user, double now_s);
  // The live session of that token (its last use set to now); NotFound otherwise.
  Result<Session> Find(const std::string& token, double now_s);
  void Remove(const std::string& token);
  size_t size() const;

 private:
  double idle_s_, max_age_s_;
  size_t max_;
  mutable std::mutex mu_;
  std::map<std::string, Session> by_token_;
};

// At most `failures` failed logins per user name in `window_s`; then refused until the window has
// passed (a guessing script gets 429, not a verdict).
class LoginThrottle {
 public:
  explicit LoginThrottle(int failures = 5, double window_s = 60) : max_(failures), window_s_(window_s) {}
  bool Allowed(const std::string& user, double now_s);
  void Failed(const std::string& user, double now_s);
  void Succeeded(const std::string& user);

 private:
  int max_;
  double window_s_;
  std::mutex mu_;
  std::map<std::string, std::vector<double>> failed_;
};

}  // namespace afm::web
