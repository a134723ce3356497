// The `afm` command line: one file per subcommand, each registering itself with AFM_COMMAND.
// A subcommand receives its own arguments (after the subcommand name) and returns an exit code.
#pragma once
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace afm::cli {

using CommandFn = std::function<int(const std::vector<std::string>& args)>;

struct Command {
  std::string name;
  std::string summary;
  CommandFn run;
};

std::map<std::string, Command>& Registry();

struct Registrar {
  Registrar(const char* name, const char* summary, CommandFn fn) {
    Registry()[name] = Command{name, summary, std::move(fn)};
  }
};

// `--key value` / `--flag` parser. Options must be declared with their help text; an unknown
// option or a missing value is an error naming the option.
class Args {
 public:
  Args(std::string command, std::string usage) : command_(std::move(command)), usage_(std::move(usage)) {}
  // Declare an option taking a value (default shown in --help).
  Args& opt(const std::string& name, const std::string& def, const std::string& help);
  // Declare a flag without value.
  Args& flag(const std::string& name, const std::string& help);
  // Parse; returns false on error (message printed) or when --help was given (help printed);
  // exit_code() then tells what main should return.
  bool parse(const std::vector<std::string>& args);
  int exit_code() const { return exit_code_; }
  std::string get(const std::string& name) const;
  double number(const std::string& name) const;  // aborts the command on a non-number
  bool has(const std::string& name) const;       // flag given / option given explicitly
  const std::vector<std::string>& positional() const { return positional_; }
  std::string help() const;
  bool number_ok(const std::string& name, double& out, double lo, double hi) const;

 private:
  struct Opt {
    std::string def, help, value;
    bool is_flag = false, given = false;
  };
  std::string command_, usage_;
  std::map<std::string, Opt> opts_;
  std::vector<std::string> order_;
  std::vector<std::string> positional_;
  int exit_code_ = 0;
};

// Create a directory (and parents); false with a message on failure.
bool EnsureDir(const std::string& dir);

}  // namespace afm::cli

#define AFM_CLI_CAT2(a, b) a##b
#define AFM_CLI_CAT(a, b) AFM_CLI_CAT2(a, b)
#define AFM_COMMAND(name, summary, fn) \
  static ::afm::cli::Registrar AFM_CLI_CAT(afm_cmd_, __LINE__)(name, summary, fn)
