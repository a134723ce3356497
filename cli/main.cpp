#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "command.hpp"

namespace afm::cli {

std::map<std::string, Command>& Registry() {
  static std::map<std::string, Command> r;
  return r;
}

Args& Args::opt(const std::string& name, const std::string& def, const std::string& help) {
  opts_[name] = Opt{def, help, def, false, false};
  order_.push_back(name);
  return *this;
}

Args& Args::flag(const std::string& name, const std::string& help) {
  opts_[name] = Opt{"", help, "", true, false};
  order_.push_back(name);
  return *this;
}

std::string Args::help() const {
  std::ostringstream o;
  o << "usage: afm " << command_ << " " << usage_ << "\n\noptions:\n";
  for (const auto& n : order_) {
    const Opt& p = opts_.at(n);
    o << "  --" << n << (p.is_flag ? "" : " VALUE");
    o << "\n      " << p.help;
    if (!p.is_flag && !p.def.empty()) o << " (default: " << p.def << ")";
    o << "\n";
  }
  o << "  --help\n      show this help\n";
  return o.str();
}

bool Args::parse(const std::vector<std::string>& args) {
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
        std::cerr << "afm " << command_ << ": unknown option --" << name << " (see --help)\n";
        exit_code_ = 2;
        return false;
      }
      it->second.given = true;
      if (it->second.is_flag) continue;
      if (!inline_value) {
        if (i + 1 >= args.size()) {
          std::cerr << "afm " << command_ << ": option --" << name << " needs a value\n";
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

std::string Args::get(const std::string& name) const {
  auto it = opts_.find(name);
  return it == opts_.end() ? std::string() : it->second.value;
}

bool Args::has(const std::string& name) const {
  auto it = opts_.find(name);
  return it != opts_.end() && it->second.given;
}

double Args::number(const std::string& name) const {
  const std::string v = get(name);
  char* end = nullptr;
  double x = std::strtod(v.c_str(), &end);
  if (v.empty() || end == nullptr || *end != '\0') {
    std::cerr << "afm " << command_ << ": --" << name << " must be a number, got \"" << v << "\"\n";
    std::exit(2);
  }
  return x;
}

bool Args::number_ok(const std::string& name, double& out, double lo, double hi) const {
  out = number(name);
  if (!(out >= lo && out <= hi)) {
    std::cerr << "afm " << command_ << ": --" << name << " = " << out << " out of range [" << lo
              << ", " << hi << "]\n";
    return false;
  }
  return true;
}

bool EnsureDir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    std::cerr << "cannot create directory " << dir << ": " << ec.message() << "\n";
    return false;
  }
  return true;
}

}  // namespace afm::cli

static void Usage() {
  std::cout << "afm - contact-mode AFM instrument stack\n\nusage: afm <command> [options]\n\n"
               "commands:\n";
  for (const auto& [name, c] : afm::cli::Registry())
    std::printf("  %-16s %s\n", name.c_str(), c.summary.c_str());
  std::cout << "\n'afm <command> --help' describes each command.\n";
}

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h" ||
      std::string(argv[1]) == "help") {
    Usage();
    return argc < 2 ? 2 : 0;
  }
  auto& reg = afm::cli::Registry();
  auto it = reg.find(argv[1]);
  if (it == reg.end()) {
    std::cerr << "afm: unknown command '" << argv[1] << "'\n";
    Usage();
    return 2;
  }
  std::vector<std::string> args(argv + 2, argv + argc);
  return it->second.run(args);
}
