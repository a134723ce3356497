// The `afm` command line: one file per subcommand, each registering itself with AFM_COMMAND.
// A subcommand receives its own arguments (after the subcommand name) and returns an exit code.
#pragma once
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "afm/core/args.hpp"

namespace afm::cli {

using CommandFn = std::function<int(const std::vector<std::string>& args)>;

struct Command {
  std::string name;
  std::string summary;
  CommandFn run;
};

std::map<std::string, Command>& Registry();

struct Registrar {
  Registrar(const char* name, const char* summary, CommandFn fn) { Registry()[name] = Command{name, summary, std::move(fn)}; }
};

// The project's argument parser (afm/core/args.hpp), naming the subcommand in its messages.
class Args : public ArgParser {
 public:
  Args(const std::string& command, std::string usage) : ArgParser("afm " + command, std::move(usage)) {}
};

// Create a directory (and parents); false with a message on failure.
bool EnsureDir(const std::string& dir);

// "a,b,,c" -> {"a", "b", "c"} (empty items dropped): list options such as --cases.
inline std::vector<std::string> SplitComma(const std::string& s) {
  std::vector<std::string> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) v.push_back(item);
  return v;
}

}  // namespace afm::cli

#define AFM_CLI_CAT2(a, b) a##b
#define AFM_CLI_CAT(a, b) AFM_CLI_CAT2(a, b)
#define AFM_COMMAND(name, summary, fn) static ::afm::cli::Registrar AFM_CLI_CAT(afm_cmd_, __LINE__)(name, summary, fn)
