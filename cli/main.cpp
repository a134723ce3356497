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
  for (const auto& [name, c] : afm::cli::Registry()) std::printf("  %-16s %s\n", name.c_str(), c.summary.c_str());
  std::cout << "\n'afm <command> --help' describes each command. Every command that talks to the instrument takes\n"
               "--identity DIR (an identity folder of `afm security init`, the same as AFM_DDS_IDENTITY=DIR) for a\n"
               "--secure instrument.\n";
}

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h" || std::string(argv[1]) == "help") {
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
  std::vector<std::string> args;
  for (int i = 2; i < argc; ++i) {
    const std::string s = argv[i];
    // --identity DIR (or --identity=DIR): the DDS Security identity of this client, for every
    // command (transport/dds.hpp AFM_DDS_IDENTITY).
    if (s == "--identity" || s.rfind("--identity=", 0) == 0) {
      const std::string dir = s == "--identity" ? (i + 1 < argc ? argv[++i] : "") : s.substr(11);
      if (dir.empty()) {
        std::cerr << "afm: --identity needs a folder (DIR/identities/NAME of `afm security init`)\n";
        return 2;
      }
      setenv("AFM_DDS_IDENTITY", dir.c_str(), 1);
      continue;
    }
    args.push_back(s);
  }
  return it->second.run(args);
}
