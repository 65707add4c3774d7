// Shared helpers for the tests: temporary directories, running a tool and capturing its output.
#pragma once
#include <filesystem>
#include <functional>
#include <string>

namespace lpbf::test {

// A fresh directory under the system temp dir, removed with its contents at destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

struct RunResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// The bytes of a file ("" when it cannot be read).
std::string slurp(const std::filesystem::path& path);

// Runs build/bin/<tool> with the shell-quoted argument string; stdin from `input` if not empty.
RunResult run_tool(const std::string& tool, const std::string& arguments, const std::string& stdin_text = "");

// Starts build/bin/<tool> with `arguments` and sends it `signal` once ready(its stderr so far, seconds since the
// start) holds, or after 60 s; waits up to 180 s for its end (then kills it). exit_code is the tool's (-1: killed by
// a signal); `ended_before_signal` says the tool ended before it was seen ready (no signal was sent).
struct InterruptResult : RunResult {
  bool ended_before_signal = false;
};
InterruptResult interrupt_tool(const std::string& tool, const std::string& arguments, int signal,
                               const std::function<bool(const std::string& err, double seconds)>& ready);

// The third-party test data folder (../shared/testdata beside the checkout), or empty when absent.
std::filesystem::path testdata();

}  // namespace lpbf::test
