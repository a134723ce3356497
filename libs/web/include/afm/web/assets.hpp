// The web view's page (libs/web/assets/: index.html, app.js, style.css), compiled into the binary.
#pragma once
#include <string>
#include <string_view>
#include <vector>

namespace afm::web {

struct Asset {
  const char* name;       // file name under libs/web/assets/ ("app.js")
  std::string_view data;  // its bytes
};
const std::vector<Asset>& Assets();
// The asset of that exact name (no folders: any '/', "..", or unknown name gives nullptr).
const Asset* FindAsset(std::string_view name);
// "text/html; charset=utf-8", "text/javascript; charset=utf-8", "text/css; charset=utf-8",
// "image/png", "application/json", else "application/octet-stream"; by the name's extension.
const char* ContentTypeOf(std::string_view name);

}  // namespace afm::web
