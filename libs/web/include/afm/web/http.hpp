// HTTP as the web view's pure part sees it: a request (method, path, query, headers, body) in, a
// response out. The HTTP server of the adapter (cpp-httplib) fills and sends these; nothing here
// knows sockets. Every error response of the API is JSON {"error": <message naming the field or
// the reason>, "code": <stable snake_case word scripts branch on>}.
#pragma once
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "afm/core/json.hpp"

namespace afm::web {

struct Request {
  std::string method;  // "GET", "POST", "DELETE", ...
  std::string path;    // without the query ("/api/jobs/abc")
  std::map<std::string, std::string> query;
  std::map<std::string, std::string> headers;  // names in lower case
  std::string body;
  std::string Header(const std::string& lower_name) const;
  // The value of cookie `name` of the Cookie header; empty when absent.
  std::string Cookie(const std::string& name) const;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  // extra headers (Set-Cookie, ...)
};

Response JsonResponse(int status, const Json& body);
Response ErrorResponse(int status, const std::string& code, const std::string& message);

}  // namespace afm::web
