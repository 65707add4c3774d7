#include "support/test_support.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;

namespace lpbf::test {

TempDir::TempDir() {
  std::random_device rd;
  std::ostringstream name;
  name << "lpbf-test-" << ::getpid() << '-' << std::hex << rd();
  path_ = fs::temp_directory_path() / name.str();
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

RunResult run_tool(const std::string& tool, const std::string& arguments, const std::string& stdin_text) {
  TempDir io;
  const fs::path out = io / "stdout", err = io / "stderr", in = io / "stdin";
  std::ofstream(in, std::ios::binary) << stdin_text;
  const std::string command = std::string("'") + LPBF_BIN_DIR + "/" + tool + "' " + arguments + " <'" + in.string() +
                              "' >'" + out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(command.c_str());
  RunResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

InterruptResult interrupt_tool(const std::string& tool, const std::string& arguments, int signal,
                               const std::function<bool(const std::string&, double)>& ready) {
  TempDir io;
  const fs::path err = io / "stderr";
  const std::string command =
      "exec '" + std::string(LPBF_BIN_DIR) + "/" + tool + "' " + arguments + " </dev/null 2>'" + err.string() + "'";
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  InterruptResult r;
  int status = 0;
  bool ended = false;
  while (!ready(slurp(err), elapsed()) && elapsed() < 60.0) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      ended = r.ended_before_signal = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (!ended) {
    kill(pid, signal);
    while (!ended && elapsed() < 240.0) {
      if (waitpid(pid, &status, WNOHANG) == pid)
        ended = true;
      else
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (!ended) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
    }
  }
  r.exit_code = ended && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = slurp(err);
  return r;
}

fs::path testdata() {
  const fs::path p = LPBF_TESTDATA_DIR;
  std::error_code ec;
  return fs::is_directory(p, ec) ? p : fs::path();
}

}  // namespace lpbf::test
