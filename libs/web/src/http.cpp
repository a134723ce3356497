#include "afm/web/http.hpp"

namespace afm::web {

std::string Request::Header(const std::string& lower_name) const {
  const auto it = headers.find(lower_name);
  return it == headers.end() ? std::string() : it->second;
}

std::string Request::Cookie(const std::string& name) const {
  const std::string c = Header("cookie");
  size_t i = 0;
  while (i < c.size()) {
    size_t end = c.find(';', i);
    if (end == std::string::npos) end = c.size();
    size_t a = i;
    while (a < end && c[a] == ' ') ++a;
    const size_t eq = c.find('=', a);
    if (eq != std::string::npos && eq < end && c.compare(a, eq - a, name) == 0 && eq - a == name.size())
      return c.substr(eq + 1, end - eq - 1);
    i = end + 1;
  }
  return {};
}

Response JsonResponse(int status, const Json& body) {
  Response r;
  r.status = status;
  r.body = body.dump(-1, ' ', false, Json::error_handler_t::replace);
  return r;
}

Response ErrorResponse(int status, const std::string& code, const std::string& message) {
  return JsonResponse(status, Json{{"error", message}, {"code", code}});
}

}  // namespace afm::web
