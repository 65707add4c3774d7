// Interruption (issue 14): SIGINT or SIGTERM during a long scan or deposit stops the tool at its next step with
// exit 128 + signal (130, 143), one message, no output file, the snapshots it had written removed, and the
// inputs unchanged; an interrupted deposit leaves only its checkpoint (resuming from it: resume_test.cpp). A print
// rerun with make continues from the last complete stage file, since every output is written atomically.
#include <gtest/gtest.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include "io/stage_file.hpp"
#include "support/scan_fixtures.hpp"
#include "support/test_support.hpp"

using namespace lpbf;
namespace fs = std::filesystem;

namespace {

std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

struct Finished {
  int exit_code = -1;  // -1: killed by a signal or still running
  std::string err;
};

// Starts `tool arguments` (stderr to dir/err.txt), waits until `ready()` or `wait_s`, sends `signal`, and waits
// up to 60 s for the tool to end.
Finished interrupt_run(const test::TempDir& dir, const std::string& tool, const std::string& arguments, int signal,
                       const std::function<bool()>& ready, double wait_s) {
  const std::string command =
      "exec " + std::string(LPBF_BIN_DIR) + "/" + tool + " " + arguments + " 2> " + (dir / "err.txt").string();
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  while (!ready() && elapsed() < wait_s) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  kill(pid, signal);
  Finished f;
  int status = 0;
  while (elapsed() < wait_s + 60.0) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      if (WIFEXITED(status)) f.exit_code = WEXITSTATUS(status);
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (f.exit_code == -1 && kill(pid, 0) == 0) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
  }
  std::ifstream in(dir / "err.txt");
  std::ostringstream s;
  s << in.rdbuf();
  f.err = s.str();
  fs::remove(dir / "err.txt");
  return f;
}

}  // namespace

TEST(Interrupt, a_scan_stopped_by_sigint_or_sigterm_exits_128_plus_signal_with_no_output_and_no_snapshots) {
  test::TempDir dir;
  // 16 x 8 columns of 10 µm, 4 rows of substrate and 3 of powder (tests/support/scan_fixtures.hpp).
  io::write_stage_file(dir / "bed.vtkhdf", test::lattice_bed(16, 8, 4, 3, 10e-6));
  // One short track, then a second of cooling at explicit steps: far longer than the test waits.
  std::ofstream(dir / "track.gcode") << "G21 G90\n;LAYER:1 Z:0.03\nG0 X0.02 Y0\nM3 S10\nG1 X0.14 Y0 F30000\nM5\n";
  const auto before = listing(dir.path());
  for (int signal : {SIGINT, SIGTERM}) {
    const auto f = interrupt_run(
        dir, "lpbf-scan",
        (dir / "bed.vtkhdf").string() + " --gcode " + (dir / "track.gcode").string() + " -o " +
            (dir / "out.vtkhdf").string() + " --cool-time 1s --snapshot-every 100us -q",
        signal, [&] { return fs::exists(dir / "out.0001.vtkhdf"); }, 20.0);
    EXPECT_EQ(f.exit_code, 128 + signal) << f.err;
    EXPECT_NE(f.err.find(signal == SIGINT ? "interrupted by SIGINT" : "interrupted by SIGTERM"), std::string::npos)
        << f.err;
    EXPECT_EQ(listing(dir.path()), before) << "output, snapshots or temporary files left behind";
  }
}

TEST(Interrupt, a_dem_deposit_stopped_by_sigint_exits_130_with_no_output_but_its_checkpoint) {
  test::TempDir dir;
  auto before = listing(dir.path());
  before.insert("bed.vtkhdf.checkpoint");
  const auto f = interrupt_run(dir, "lpbf-deposit",
                               "-o " + (dir / "bed.vtkhdf").string() + " --extent 1mm,1mm --method dem -q", SIGINT,
                               [] { return false; }, 2.0);
  EXPECT_EQ(f.exit_code, 130) << f.err;
  EXPECT_NE(f.err.find("interrupted by SIGINT"), std::string::npos) << f.err;
  EXPECT_EQ(listing(dir.path()), before);
}
