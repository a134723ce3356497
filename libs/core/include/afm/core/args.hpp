// The one command-line parser of the project: `afm <command>` and every service main() use it.
// `--key value`, `--key=value` and `--flag`; options are declared with their help text, so
// --help lists them; an unknown option or a missing value is an error naming the option.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "afm/core/status.hpp"

namespace afm {

class ArgParser {
 public:
  // program: how messages name the caller ("afm sim", "afm-scan").
  ArgParser(std::string program, std::string usage) : program_(std::move(program)), usage_(std::move(usage)) {}
  // Declare an option taking a value (default shown in --help).
  ArgParser& opt(const std::string& name, const std::string& def, const std::string& help);
  // Declare a flag without value.
  ArgParser& flag(const std::string& name, const std::string& help);
  // Text after the options in --help (environment, notes).
  ArgParser& epilog(const std::string& text);
  // Parse; returns false on error (message printed) or when --help was given (help printed);
  // exit_code() then tells what main should return.
  bool parse(const std::vector<std::string>& args);
  bool parse(int argc, char** argv);  // argv[1..]
  int exit_code() const { return exit_code_; }
  std::string get(const std::string& name) const;
  double number(const std::string& name) const;  // exits with 2 on a non-number
  bool has(const std::string& name) const;       // flag given / option given explicitly
  const std::vector<std::string>& positional() const { return positional_; }
  std::string help() const;
  // number(name) within [lo, hi]; false with a message naming the option and the range.
  bool number_ok(const std::string& name, double& out, double lo, double hi) const;
  // The same as a value (nothing printed, no exit): *out = the option's number when it is a finite
  // number within [lo, hi] (whole: without a fraction); else kInvalidArgument naming --name
  // ("--max-samples: value 0 out of range [1, 1e+12]").
  Status number_in(const std::string& name, double lo, double hi, bool whole, double* out) const;
  const std::string& program() const { return program_; }

 private:
  struct Opt {
    std::string def, help, value;
    bool is_flag = false, given = false;
  };
  std::string program_, usage_, epilog_;
  std::map<std::string, Opt> opts_;
  std::vector<std::string> order_;
  std::vector<std::string> positional_;
  int exit_code_ = 0;
};

}  // namespace afm
