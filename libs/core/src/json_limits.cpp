#include "afm/core/json_limits.hpp"

#include <climits>

namespace afm {

bool JsonLimits::IsValid(std::string* why) const {
  if (max_bytes < 2 || max_bytes > (uint64_t{1} << 31)) {
    *why = "json.max_bytes: value " + std::to_string(max_bytes) + " out of range [2, 2147483648]";
    return false;
  }
  if (max_depth < 1 || max_depth > 10000) {
    *why = "json.max_depth: value " + std::to_string(max_depth) + " out of range [1, 10000]";
    return false;
  }
  return true;
}

JsonShape MeasureJson(std::string_view text, bool comments) {
  JsonShape s;
  s.bytes = text.size();
  enum class In { kValue, kString, kLineComment, kBlockComment } in = In::kValue;
  int64_t depth = 0, deepest = 0;
  const size_t n = text.size();
  for (size_t i = 0; i < n; ++i) {
    const char c = text[i];
    switch (in) {
      case In::kValue:
        if (c == '[' || c == '{') {
          if (++depth > deepest) deepest = depth;
        } else if (c == ']' || c == '}') {
          if (depth > 0) --depth;  // unbalanced: the parser refuses it
        } else if (c == '"') {
          in = In::kString;
        } else if (comments && c == '/' && i + 1 < n) {
          if (text[i + 1] == '/')
            in = In::kLineComment, ++i;
          else if (text[i + 1] == '*')
            in = In::kBlockComment, ++i;
        }
        break;
      case In::kString:
        if (c == '\\')
          ++i;  // the escaped character (\" does not end the string)
        else if (c == '"')
          in = In::kValue;
        break;
      case In::kLineComment:
        if (c == '\n' || c == '\r') in = In::kValue;
        break;
      case In::kBlockComment:
        if (c == '*' && i + 1 < n && text[i + 1] == '/') in = In::kValue, ++i;
        break;
    }
  }
  s.max_depth = deepest > INT_MAX ? INT_MAX : static_cast<int>(deepest);
  return s;
}

Status CheckJsonText(std::string_view text, const JsonLimits& limits, const std::string& field, bool comments) {
  if (text.size() > limits.max_bytes)
    return Status::InvalidArgument(field + ": size " + std::to_string(text.size()) + " bytes exceeds the limit " +
                                   std::to_string(limits.max_bytes) + " bytes");
  const JsonShape s = MeasureJson(text, comments);
  if (s.max_depth > limits.max_depth)
    return Status::InvalidArgument(field + ": nesting depth " + std::to_string(s.max_depth) + " exceeds the limit " +
                                   std::to_string(limits.max_depth));
  return Status::Ok();
}

Result<Json> ParseJsonText(std::string_view text, const JsonLimits& limits, const std::string& field, bool comments) {
  AFM_RETURN_IF_ERROR(CheckJsonText(text, limits, field, comments));
  try {
    return Json::parse(text.begin(), text.end(), nullptr, true, comments);
  } catch (const std::exception& e) {
    return Status::InvalidArgument(field + ": not JSON: " + e.what());
  }
}

}  // namespace afm
