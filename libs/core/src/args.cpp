#include "afm/core/args.hpp"

#include "afm/core/validate.hpp"

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <sstream>

namespace afm {

ArgParser& ArgParser::opt(const std::string& name, const std::string& def, const std::string& help) {
  opts_[name] = Opt{def, help, def, false, false};
  order_.push_back(name);
  return *this;
}

ArgParser& ArgParser::flag(const std::string& name, const std::string& help) {
  opts_[name] = Opt{"", help, "", true, false};
  order_.push_back(name);
  return *this;
}

ArgParser& ArgParser::epilog(const std::string& text) {
  epilog_ = text;
  return *this;
}

std::string ArgParser::help() const {
  std::ostringstream o;
  o << "usage: " << program_ << " " << usage_ << "\n\noptions:\n";
  for (const auto& n : order_) {
    const Opt& p = opts_.at(n);
    o << "  --" << n << (p.is_flag ? "" : " VALUE");
    o << "\n      " << p.help;
    if (!p.is_flag && !p.def.empty()) o << " (default: " << p.def << ")";
    o << "\n";
  }
  o << "  --help\n      show this help\n";
  if (!epilog_.empty()) o << "\n" << epilog_ << "\n";
  return o.str();
}

bool ArgParser::parse(int argc, char** argv) {
  std::vector<std::string> v;
  for (int i = 1; i < argc; ++i) v.emplace_back(argv[i]);
  return parse(v);
}

bool ArgParser::parse(const std::vector<std::string>& args) {
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      std::cout << help();
      exit_code_ = 0;
      return false;
    }
    if (a.rfind("--", 0) == 0) {
      std::string name = a.substr(2), value;
      bool inline_value = false;
      if (auto eq = name.find('='); eq != std::string::npos) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
        inline_value = true;
      }
      auto it = opts_.find(name);
      if (it == opts_.end()) {
        std::cerr << program_ << ": unknown option --" << name << " (see --help)\n";
        exit_code_ = 2;
        return false;
      }
      it->second.given = true;
      if (it->second.is_flag) continue;
      if (!inline_value) {
        if (i + 1 >= args.size()) {
          std::cerr << program_ << ": option --" << name << " needs a value\n";
          exit_code_ = 2;
          return false;
        }
        value = args[++i];
      }
      it->second.value = value;
    } else {
      positional_.push_back(a);
    }
  }
  return true;
}

std::string ArgParser::get(const std::string& name) const {
  auto it = opts_.find(name);
  return it == opts_.end() ? std::string() : it->second.value;
}

bool ArgParser::has(const std::string& name) const {
  auto it = opts_.find(name);
  return it != opts_.end() && it->second.given;
}

double ArgParser::number(const std::string& name) const {
  const std::string v = get(name);
  char* end = nullptr;
  double x = std::strtod(v.c_str(), &end);
  if (v.empty() || end == nullptr || *end != '\0') {
    std::cerr << program_ << ": --" << name << " must be a number, got \"" << v << "\"\n";
    std::exit(2);
  }
  return x;
}

bool ArgParser::number_ok(const std::string& name, double& out, double lo, double hi) const {
  out = number(name);
  if (!(out >= lo && out <= hi)) {
    std::cerr << program_ << ": --" << name << " = " << out << " out of range [" << lo << ", " << hi << "]\n";
    return false;
  }
  return true;
}

Status ArgParser::number_in(const std::string& name, double lo, double hi, bool whole, double* out) const {
  const std::string v = get(name);
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  const std::string opt = "--" + name;
  if (v.empty() || end == nullptr || *end != '\0' || !std::isfinite(x))
    return Status::InvalidArgument(opt + ": must be a number, got \"" + v.substr(0, 64) + "\"");
  if (!(x >= lo && x <= hi)) return Status::InvalidArgument(opt + ": value " + FormatNumber(x) + " out of range " + FormatRange(lo, hi));
  if (whole && x != std::floor(x)) return Status::InvalidArgument(opt + ": must be a whole number, got " + FormatNumber(x));
  *out = x;
  return Status::Ok();
}

}  // namespace afm
