#include "afm/web/auth.hpp"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>
#include <sys/stat.h>

#include <algorithm>
#include <fstream>

#include "afm/core/json_limits.hpp"

namespace afm::web {
namespace {

std::string Hex(const unsigned char* p, size_t n) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (size_t i = 0; i < n; ++i) s += d[p[i] >> 4], s += d[p[i] & 15];
  return s;
}

bool Unhex(const std::string& h, std::string* out) {
  if (h.size() % 2 != 0) return false;
  out->clear();
  auto v = [](char c) { return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1; };
  for (size_t i = 0; i < h.size(); i += 2) {
    const int a = v(h[i]), b = v(h[i + 1]);
    if (a < 0 || b < 0) return false;
    out->push_back(static_cast<char>(a * 16 + b));
  }
  return true;
}

}  // namespace

bool ValidUserName(const std::string& name) {
  if (name.empty() || name.size() > 32) return false;
  for (char c : name)
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-')) return false;
  return true;
}

std::string RandomHex(int bytes) {
  std::string b(static_cast<size_t>(bytes), '\0');
  if (RAND_bytes(reinterpret_cast<unsigned char*>(b.data()), bytes) != 1) std::abort();  // no entropy: never hand out guessable tokens
  return Hex(reinterpret_cast<const unsigned char*>(b.data()), b.size());
}

Result<std::string> HashPassword(const std::string& password, const std::string& salt_hex, int iterations) {
  std::string salt;
  if (!Unhex(salt_hex, &salt) || salt.size() < 8 || salt.size() > 64)
    return Status::InvalidArgument("salt: 16 to 128 lower-case hex digits expected");
  if (iterations < 1000 || iterations > 10000000)
    return Status::InvalidArgument("iterations: " + std::to_string(iterations) + " outside [1000, 1e7]");
  unsigned char out[32];
  if (PKCS5_PBKDF2_HMAC(password.data(), static_cast<int>(password.size()), reinterpret_cast<const unsigned char*>(salt.data()),
                        static_cast<int>(salt.size()), iterations, EVP_sha256(), sizeof out, out) != 1)
    return Status::Internal("PBKDF2 failed");
  return Hex(out, sizeof out);
}

Result<WebUser> MakeUser(const std::string& name, const std::string& password, const std::string& identity, int iterations) {
  if (!ValidUserName(name)) return Status::InvalidArgument("user name '" + name.substr(0, 64) + "': 1 to 32 of a-z 0-9 _ - expected");
  if (password.size() < 8 || password.size() > 1024) return Status::InvalidArgument("password: 8 to 1024 bytes expected");
  WebUser u;
  u.name = name;
  u.salt_hex = RandomHex(16);
  u.iterations = iterations;
  u.identity = identity;
  auto h = HashPassword(password, u.salt_hex, iterations);
  if (!h.ok()) return h.status();
  u.hash_hex = *h;
  return u;
}

bool VerifyPassword(const WebUser& u, const std::string& password) {
  auto h = HashPassword(password, u.salt_hex, u.iterations);
  return h.ok() && h->size() == u.hash_hex.size() && CRYPTO_memcmp(h->data(), u.hash_hex.data(), h->size()) == 0;
}

Result<UsersFile> UsersFile::FromJson(const Json& j, const std::string& path) {
  if (!j.is_object() || j.value("schema", "") != "afm-web-users/1")
    return Status::InvalidArgument(path + ": an object with \"schema\": \"afm-web-users/1\" expected");
  if (!j.contains("users") || !j["users"].is_array()) return Status::InvalidArgument(path + ".users: an array expected");
  UsersFile f;
  for (size_t i = 0; i < j["users"].size(); ++i) {
    const Json& e = j["users"][i];
    const std::string at = path + ".users[" + std::to_string(i) + "]";
    if (!e.is_object()) return Status::InvalidArgument(at + ": an object expected");
    for (auto it = e.begin(); it != e.end(); ++it)
      if (it.key() != "name" && it.key() != "salt" && it.key() != "hash" && it.key() != "iterations" && it.key() != "identity")
        return Status::InvalidArgument(at + "." + it.key() + ": unknown field (allowed name, salt, hash, iterations, identity)");
    WebUser u;
    auto str = [&](const char* k, std::string* v, bool required) -> Status {
      if (!e.contains(k)) return required ? Status::InvalidArgument(at + "." + k + ": required") : Status::Ok();
      if (!e[k].is_string()) return Status::InvalidArgument(at + "." + k + ": a string expected");
      *v = e[k].get<std::string>();
      return Status::Ok();
    };
    AFM_RETURN_IF_ERROR(str("name", &u.name, true));
    AFM_RETURN_IF_ERROR(str("salt", &u.salt_hex, true));
    AFM_RETURN_IF_ERROR(str("hash", &u.hash_hex, true));
    AFM_RETURN_IF_ERROR(str("identity", &u.identity, false));
    if (!ValidUserName(u.name)) return Status::InvalidArgument(at + ".name: 1 to 32 of a-z 0-9 _ - expected");
    if (e.contains("iterations")) {
      if (!e["iterations"].is_number_integer()) return Status::InvalidArgument(at + ".iterations: an integer in [1000, 1e7] expected");
      const auto n = e["iterations"].get<int64_t>();
      if (n < 1000 || n > 10000000) return Status::InvalidArgument(at + ".iterations: " + std::to_string(n) + " outside [1000, 1e7]");
      u.iterations = static_cast<int>(n);
    }
    std::string tmp;
    if (!Unhex(u.salt_hex, &tmp) || tmp.size() < 8 || tmp.size() > 64)
      return Status::InvalidArgument(at + ".salt: 16 to 128 hex digits expected");
    if (!Unhex(u.hash_hex, &tmp) || tmp.size() != 32) return Status::InvalidArgument(at + ".hash: 64 hex digits expected");
    if (f.Find(u.name) != nullptr) return Status::InvalidArgument(at + ".name: '" + u.name + "' appears twice");
    f.users.push_back(u);
  }
  return f;
}

Result<UsersFile> UsersFile::Load(const std::string& path) {
  auto j = ReadJsonFile(path, JsonLimits{1u << 20, 8});
  if (!j.ok()) return j.status();
  return FromJson(*j, path);
}

Json UsersFile::ToJson() const {
  Json a = Json::array();
  for (const auto& u : users) {
    Json e{{"name", u.name}, {"salt", u.salt_hex}, {"hash", u.hash_hex}, {"iterations", u.iterations}};
    if (!u.identity.empty()) e["identity"] = u.identity;
    a.push_back(e);
  }
  return Json{{"schema", "afm-web-users/1"}, {"users", a}};
}

Status UsersFile::Save(const std::string& path) const {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream o(tmp, std::ios::trunc);
    o << ToJson().dump(2) << "\n";
    if (!o) return Status::Io("cannot write " + tmp);
  }
  if (chmod(tmp.c_str(), 0600) != 0 || std::rename(tmp.c_str(), path.c_str()) != 0) return Status::Io("cannot write " + path);
  return Status::Ok();
}

const WebUser* UsersFile::Find(const std::string& name) const {
  for (const auto& u : users)
    if (u.name == name) return &u;
  return nullptr;
}

Session Sessions::Create(const std::string& user, double now_s) {
  Session s;
  s.token = RandomHex(32);
  s.csrf = RandomHex(32);
  s.user = user;
  s.created_s = s.last_s = now_s;
  std::lock_guard<std::mutex> l(mu_);
  while (by_token_.size() >= max_ && !by_token_.empty()) {
    auto oldest = by_token_.begin();
    for (auto it = by_token_.begin(); it != by_token_.end(); ++it)
      if (it->second.created_s < oldest->second.created_s) oldest = it;
    by_token_.erase(oldest);
  }
  by_token_[s.token] = s;
  return s;
}

Result<Session> Sessions::Find(const std::string& token, double now_s) {
  std::lock_guard<std::mutex> l(mu_);
  const auto it = by_token_.find(token);
  if (token.empty() || it == by_token_.end()) return Status::NotFound("no session");
  if (now_s - it->second.last_s > idle_s_ || now_s - it->second.created_s > max_age_s_) {
    by_token_.erase(it);
    return Status::NotFound("session expired");
  }
  it->second.last_s = now_s;
  return it->second;
}

void Sessions::Remove(const std::string& token) {
  std::lock_guard<std::mutex> l(mu_);
  by_token_.erase(token);
}

size_t Sessions::size() const {
  std::lock_guard<std::mutex> l(mu_);
  return by_token_.size();
}

bool LoginThrottle::Allowed(const std::string& user, double now_s) {
  std::lock_guard<std::mutex> l(mu_);
  auto& v = failed_[user.substr(0, 64)];
  v.erase(std::remove_if(v.begin(), v.end(), [&](double t) { return now_s - t > window_s_; }), v.end());
  if (failed_.size() > 10000) failed_.clear();  // bounded memory under a flood of names
  return static_cast<int>(v.size()) < max_;
}

void LoginThrottle::Failed(const std::string& user, double now_s) {
  std::lock_guard<std::mutex> l(mu_);
  failed_[user.substr(0, 64)].push_back(now_s);
}

void LoginThrottle::Succeeded(const std::string& user) {
  std::lock_guard<std::mutex> l(mu_);
  failed_.erase(user.substr(0, 64));
}

}  // namespace afm::web
