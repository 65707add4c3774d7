// Checkpoint and resume (issue 14): a deposit, a stress solve, a scan or a cooling interrupted by SIGINT saves its
// loop's state in OUT.checkpoint, exits 130 and writes no OUT; the same command with --resume continues from the
// checkpoint, removes it, and writes the bed an uninterrupted run writes, bit for bit (one thread; only the
// provenance differs). A checkpoint of another command, a damaged one or another file is refused, naming the file,
// and kept; --resume without a checkpoint starts from the beginning. The runs are a few seconds; the signal goes
// when the run is seen running (progress lines), or after a delay, and a run that ends before it (a fast, idle
// machine) is retried with the signal sooner or skipped.
#include <gtest/gtest.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>

#include "io/stage_file.hpp"
#include "support/stage_differences.hpp"
#include "support/stress_fixtures.hpp"
#include "support/test_support.hpp"

using namespace lpbf;
namespace fs = std::filesystem;

namespace {

struct Stopped {
  int exit_code = -1;  // -1: killed by a signal or did not end
  std::string err;
  // The point the checkpoint holds: "DEM step K of N", "particle K of N", "load increment K of N", or the scan's
  // and the cooling's "step K (t = ...)" (of: -1).
  long long reached = -1, of = -1;
};

// `tool arguments`, sent SIGINT once ready(stderr so far, seconds) holds (test::interrupt_tool), with the point its
// checkpoint holds read from the message.
Stopped interrupt_run(const std::string& tool, const std::string& arguments,
                      const std::function<bool(const std::string&, double)>& ready) {
  const auto run = test::interrupt_tool(tool, arguments, SIGINT, ready);
  Stopped r;
  r.exit_code = run.exit_code;
  r.err = run.err;
  std::smatch m;
  if (std::regex_search(r.err, m, std::regex("(?:DEM step|particle|load increment) ([0-9]+) of ([0-9]+)"))) {
    r.reached = std::stoll(m[1]);
    r.of = std::stoll(m[2]);
  } else if (std::regex_search(r.err, m, std::regex("state at step ([0-9]+) \\(t = "))) {
    r.reached = std::stoll(m[1]);
  }
  return r;
}

// The tools print a progress line every 10 % ("sedimentation: 40%", "stress: 40%", "scan: 30%"; the DEM with
// --steps exactly): ready once `percent` of `label` is printed.
std::function<bool(const std::string&, double)> at_progress(const std::string& label, int percent) {
  const std::string line = label + ": " + std::to_string(percent) + "%";
  return [line](const std::string& err, double) { return err.find(line) != std::string::npos; };
}

// For a run with no progress lines to watch: the signal after a delay, shortened when the run ended first and
// lengthened when it came before the loop's first point (up to 4 attempts; the output and checkpoint removed before
// each).
Stopped interrupt_after_a_delay(const std::string& tool, const std::string& arguments, const fs::path& out) {
  Stopped r;
  double wait = 1.0;
  for (int attempt = 0; attempt < 4; ++attempt) {
    fs::remove(out), fs::remove(out.string() + ".checkpoint");
    r = interrupt_run(tool, arguments, [&](const std::string&, double t) { return t >= wait; });
    if (r.exit_code == 0) wait /= 3.0;
    else if (r.reached <= 0) wait *= 2.0;
    else break;
  }
  return r;
}

// An interrupted run's expectations: exit 130, a message saying where the state went and how to resume, the
// checkpoint, no output and no temporary file.
void expect_checkpointed(const Stopped& r, const fs::path& out) {
  const fs::path checkpoint = out.string() + ".checkpoint";
  EXPECT_EQ(r.exit_code, 130) << r.err;
  EXPECT_NE(r.err.find("interrupted by SIGINT: stopped before writing any output"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(checkpoint.string()), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--resume"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(checkpoint));
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(out.parent_path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

// The bed a resumed run wrote against the uninterrupted one's (run under the same file name, then moved, so the
// stored parameters compare too).
void expect_same_bed(const fs::path& reference, const fs::path& resumed) {
  const auto a = io::read_stage_file(reference);
  const auto b = io::read_stage_file(resumed);
  EXPECT_GT(a.particles.size(), 1000u);
  EXPECT_EQ(test::differences(a, b), "");
  EXPECT_EQ(a.parameters.find("resume"), std::string::npos) << "--resume is not a setting of the bed";
}

}  // namespace

TEST(Resume, a_dem_deposit_interrupted_twice_and_resumed_ends_bit_identical_to_an_uninterrupted_one) {
  test::TempDir dir;
  // 1,600 particles on the default substrate, 50,000 steps (~2 s): free fall for the first ~20,000, then contacts;
  // with sleeping particles, so that the sleep state (calm counts, sleepers, a pending near-list rewire) is saved.
  const std::string scene = " --extent 0.4mm,0.4mm --method dem --steps 50000 --sleep-speed 1e-3m/s";
  const fs::path out = dir / "bed.vtkhdf", checkpoint = out.string() + ".checkpoint";
  const fs::path reference = dir / "reference.vtkhdf";
  const auto plain = test::run_tool("lpbf-deposit", "-o " + out.string() + scene + " -q --report -");
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_NE(plain.out.find("\"resumed\": false"), std::string::npos);
  EXPECT_NE(plain.out.find("\"fell_asleep\": "), std::string::npos);
  EXPECT_EQ(plain.out.find("\"fell_asleep\": 0,"), std::string::npos) << "no particle slept: the test saves no sleep state";
  fs::rename(out, reference);

  // Stopped at ~40 % (the cloud still falling), resumed and stopped again at ~80 % (settling: springs, touching
  // flags and plane contacts in the state), resumed to the end.
  const auto first = interrupt_run("lpbf-deposit", "-o " + out.string() + scene, at_progress("sedimentation", 40));
  if (first.exit_code == 0) GTEST_SKIP() << "the deposit ended before the signal: " << first.err;
  expect_checkpointed(first, out);
  EXPECT_GT(first.reached, 0);
  EXPECT_LT(first.reached, 50000);
  const auto second =
      interrupt_run("lpbf-deposit", "-o " + out.string() + scene + " --resume", at_progress("sedimentation", 80));
  if (second.exit_code == 0) GTEST_SKIP() << "the resumed deposit ended before the signal: " << second.err;
  expect_checkpointed(second, out);
  EXPECT_NE(second.err.find("resuming from " + checkpoint.string()), std::string::npos) << second.err;
  EXPECT_GT(second.reached, first.reached);
  EXPECT_LT(second.reached, 50000);
  std::printf("interrupted at DEM steps %lld and %lld of 50000\n", first.reached, second.reached);

  const auto last = test::run_tool("lpbf-deposit", "-o " + out.string() + scene + " --resume -q --report -");
  ASSERT_EQ(last.exit_code, 0) << last.err;
  EXPECT_NE(last.out.find("\"resumed\": true"), std::string::npos);
  EXPECT_FALSE(fs::exists(checkpoint)) << "the checkpoint is removed once the bed is written";
  expect_same_bed(reference, out);
}

TEST(Resume, a_geometric_deposit_interrupted_and_resumed_ends_bit_identical_to_an_uninterrupted_one) {
  test::TempDir dir;
  // 160,000 particles (~2 s of drops, after ~0.2 s of set-up).
  const std::string scene = " --extent 4mm,4mm -q";
  const fs::path out = dir / "bed.vtkhdf", checkpoint = out.string() + ".checkpoint";
  const fs::path reference = dir / "reference.vtkhdf";
  const auto plain = test::run_tool("lpbf-deposit", "-o " + out.string() + scene);
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  fs::rename(out, reference);

  // No progress lines to watch.
  const Stopped r = interrupt_after_a_delay("lpbf-deposit", "-o " + out.string() + scene, out);
  if (r.exit_code == 0 || r.reached <= 0) GTEST_SKIP() << "could not interrupt the deposit mid-run: " << r.err;
  expect_checkpointed(r, out);
  EXPECT_LT(r.reached, r.of);
  std::printf("interrupted at particle %lld of %lld\n", r.reached, r.of);

  const auto resumed = test::run_tool("lpbf-deposit", "-o " + out.string() + scene + " --resume");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_FALSE(fs::exists(checkpoint));
  expect_same_bed(reference, out);
}

TEST(Resume, a_checkpoint_of_another_command_a_damaged_one_or_another_file_is_refused_and_kept) {
  test::TempDir dir;
  const fs::path out = dir / "bed.vtkhdf", checkpoint = out.string() + ".checkpoint";
  const std::string scene = " --extent 0.4mm,0.4mm --method dem --steps 50000";
  const auto r = interrupt_run("lpbf-deposit", "-o " + out.string() + scene, at_progress("sedimentation", 10));
  if (r.exit_code == 0) GTEST_SKIP() << "the deposit ended before the signal: " << r.err;
  expect_checkpointed(r, out);
  const std::string saved = test::slurp(checkpoint);

  auto expect_refused = [&](const std::string& arguments, const std::string& why) {
    const auto run = test::run_tool("lpbf-deposit", "-o " + out.string() + arguments + " --resume -q");
    EXPECT_EQ(run.exit_code, 1) << arguments << ": " << run.err;
    EXPECT_NE(run.err.find(checkpoint.string() + ": "), std::string::npos) << run.err;
    EXPECT_NE(run.err.find(why), std::string::npos) << run.err;
    EXPECT_FALSE(fs::exists(out)) << arguments;
    EXPECT_EQ(test::slurp(checkpoint), saved) << arguments << ": the checkpoint is kept";
  };
  // Another seed, another method, another input (a previous bed instead of a fresh substrate).
  expect_refused(scene + " --seed 2", "is of another run (seed=1 there, seed=2 here)");
  expect_refused(" --extent 0.4mm,0.4mm --method geometric --steps 50000", "method=\"dem\" there");
  const fs::path previous = dir / "previous.vtkhdf";
  ASSERT_EQ(test::run_tool("lpbf-deposit", "-o " + previous.string() + " --extent 0.4mm,0.4mm --powder none -q")
                .exit_code,
            0);
  expect_refused(" " + previous.string() + scene, "PREVIOUS=");

  // A damaged checkpoint (one byte flipped) and a file that is not a checkpoint.
  std::string damaged = saved;
  damaged[damaged.size() / 2] = char(damaged[damaged.size() / 2] ^ 0x20);
  std::ofstream(checkpoint, std::ios::binary) << damaged;
  {
    const auto run = test::run_tool("lpbf-deposit", "-o " + out.string() + scene + " --resume -q");
    EXPECT_EQ(run.exit_code, 1);
    EXPECT_NE(run.err.find(checkpoint.string() + ": the checkpoint is damaged"), std::string::npos) << run.err;
  }
  std::ofstream(checkpoint, std::ios::binary) << "not a checkpoint\n";
  {
    const auto run = test::run_tool("lpbf-deposit", "-o " + out.string() + scene + " --resume -q");
    EXPECT_EQ(run.exit_code, 1);
    EXPECT_NE(run.err.find(checkpoint.string() + ": not an lpbf checkpoint file"), std::string::npos) << run.err;
  }
  EXPECT_FALSE(fs::exists(out));
}

TEST(Resume, without_a_checkpoint_starts_from_the_beginning_and_a_completed_run_removes_a_stale_one) {
  test::TempDir dir;
  const fs::path out = dir / "bed.vtkhdf", checkpoint = out.string() + ".checkpoint";
  const auto fresh = test::run_tool("lpbf-deposit", "-o " + out.string() + " --extent 0.3mm,0.3mm --resume");
  EXPECT_EQ(fresh.exit_code, 0) << fresh.err;
  EXPECT_NE(fresh.err.find("no checkpoint " + checkpoint.string() + ": starting from the beginning"),
            std::string::npos)
      << fresh.err;
  EXPECT_TRUE(fs::exists(out));
  // A run without --resume ignores a checkpoint and, once its bed is written, removes it (it is the output's).
  std::ofstream(checkpoint) << "stale";
  const auto again = test::run_tool("lpbf-deposit", "-o " + out.string() + " --extent 0.3mm,0.3mm");
  EXPECT_EQ(again.exit_code, 0) << again.err;
  EXPECT_FALSE(fs::exists(checkpoint));
  EXPECT_NE(again.err.find("removed the stale checkpoint"), std::string::npos) << again.err;
  // --resume is a command-line flag only: not a setting a config file gives.
  std::ofstream(dir / "print.toml") << "resume = true\n";
  const auto config = test::run_tool("lpbf-deposit", "-o " + out.string() + " --extent 0.3mm,0.3mm --config " +
                                                         (dir / "print.toml").string());
  EXPECT_NE(config.exit_code, 0);
}

// The stress solve, interrupted between two load increments and resumed, ends where an uninterrupted one ends: the
// stress, displacement and plastic fields and the springs' state bit for bit. A bonded block cooled by 100 K in
// 0.25 K increments (400 equilibria, plastic), stopped once the progress passes 40 %.
TEST(Resume, a_stress_solve_interrupted_between_increments_and_resumed_ends_bit_identical) {
  test::TempDir dir;
  test::write_bonded_bed(dir / "bed.vtkhdf", true);
  test::write_stress_calibration(dir / "cal.json");
  const fs::path out = dir / "stress.vtkhdf", checkpoint = out.string() + ".checkpoint";
  const fs::path reference = dir / "reference.vtkhdf";
  const std::string args = (dir / "bed.vtkhdf").string() + " -o " + out.string() + " --calibration " +
                           (dir / "cal.json").string() + " --no-cache --max-increment 0.25K";
  const auto plain = test::run_tool("lpbf-stress", args + " -q --report -");
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  EXPECT_NE(plain.out.find("\"resumed\": false"), std::string::npos);
  fs::rename(out, reference);

  const auto first = interrupt_run("lpbf-stress", args, at_progress("stress", 40));
  if (first.exit_code == 0) GTEST_SKIP() << "the stress solve ended before the signal: " << first.err;
  expect_checkpointed(first, out);
  EXPECT_GT(first.reached, 1);
  EXPECT_LT(first.reached, first.of);
  std::printf("interrupted before load increment %lld of %lld\n", first.reached, first.of);
  const auto last = test::run_tool("lpbf-stress", args + " --resume -q --report -");
  ASSERT_EQ(last.exit_code, 0) << last.err;
  EXPECT_NE(last.out.find("\"resumed\": true"), std::string::npos);
  EXPECT_FALSE(fs::exists(checkpoint));
  const auto a = io::read_stage_file(reference), b = io::read_stage_file(out);
  EXPECT_GT(a.point_data.count("von_mises"), 0u);
  EXPECT_EQ(test::differences(a, b), "");
  // Another increment size is another load: its checkpoint is refused.
  const auto again = interrupt_run("lpbf-stress", args, at_progress("stress", 40));
  if (again.exit_code == 130) {
    const auto other = test::run_tool("lpbf-stress", (dir / "bed.vtkhdf").string() + " -o " + out.string() +
                                                         " --calibration " + (dir / "cal.json").string() +
                                                         " --no-cache --max-increment 0.5K --resume -q");
    EXPECT_EQ(other.exit_code, 1) << other.err;
    EXPECT_NE(other.err.find("max-increment"), std::string::npos) << other.err;
    EXPECT_TRUE(fs::exists(checkpoint));
  }
}

namespace {

// A scraped 50 µm layer of the 15–45 µm powder on a 1 mm x 0.6 mm plate (4,457 particles) and one 0.8 mm track at
// 100 W and 50 mm/s, slow enough for the scan to take a few seconds: melting, bonds, the powder cover and the
// track's measures all carry state across the interruption.
struct TrackScene {
  test::TempDir dir;
  fs::path bed = dir / "scraped.vtkhdf", gcode = dir / "track.gcode";
  TrackScene() {
    const fs::path deposited = dir / "deposited.vtkhdf";
    EXPECT_EQ(test::run_tool("lpbf-deposit", "-o " + deposited.string() + " --extent 1mm,0.6mm --layer-thickness 50um -q")
                  .exit_code,
              0);
    EXPECT_EQ(test::run_tool("lpbf-scrape", deposited.string() + " -o " + bed.string() + " -q").exit_code, 0);
    std::ofstream(gcode) << "G21 G90\n;LAYER:1 Z:0.05\nG0 X0.1 Y0.3\nM3 S100\nG1 X0.9 Y0.3 F3000\nM5\n";
  }
  std::string scan_arguments(const fs::path& out, const std::string& extra = "") const {
    return bed.string() + " --gcode " + gcode.string() + " --layer 1 --bc=-z=fixed:303K --cool-time 1ms -o " +
           out.string() + extra;
  }
};

// The report's answers (everything but the clocks, the memory and `resumed`).
nlohmann::json answers(const std::string& report_text) {
  auto j = nlohmann::json::parse(report_text);
  for (const char* key : {"wall_time_s", "integration_wall_time_s", "peak_rss_bytes", "resumed", "command_line"})
    j.erase(key);
  return j;
}

}  // namespace

// The scan, interrupted twice between time steps and resumed, ends where an uninterrupted scan ends: temperatures,
// peaks, states, bonds and their solidification temperatures, the observables bit for bit, and the report's melt
// pool, tracks and energy ledger; with the default explicit scheme on every particle, with the print's active
// region, the local stability bound and a probe, and with the print's multirate far field (three tiers) and rebuild
// interval.
TEST(Resume, a_scan_interrupted_twice_and_resumed_ends_bit_identical_to_an_uninterrupted_one) {
  TrackScene scene;
  for (const std::string extra : {"", " --active-region --active-margin 50um --explicit-bound local "
                                       "--probe 0.5mm,0.3mm,0.03mm",
                                   " --active-region --active-margin 50um --explicit-bound local "
                                   "--active-far-steps 4 --active-far-tiers 3 --active-rebuild-steps 40"}) {
    SCOPED_TRACE(extra);
    const fs::path out = scene.dir / "scan.vtkhdf", checkpoint = out.string() + ".checkpoint";
    const fs::path reference = scene.dir / "reference.vtkhdf";
    const auto plain = test::run_tool("lpbf-scan", scene.scan_arguments(out, extra) + " -q --report -");
    ASSERT_EQ(plain.exit_code, 0) << plain.err;
    if (extra.find("far-steps") != std::string::npos) {
      EXPECT_GT(nlohmann::json::parse(plain.out)["active_region"]["far_catch_ups"].get<long>(), 0)
          << "the far part is caught up (its state is in the checkpoint)";
    }
    fs::rename(out, reference);

    const auto first = interrupt_run("lpbf-scan", scene.scan_arguments(out, extra), at_progress("scan", 30));
    if (first.exit_code == 0) GTEST_SKIP() << "the scan ended before the signal: " << first.err;
    expect_checkpointed(first, out);
    const auto second =
        interrupt_run("lpbf-scan", scene.scan_arguments(out, extra) + " --resume", at_progress("scan", 70));
    if (second.exit_code == 0) GTEST_SKIP() << "the resumed scan ended before the signal: " << second.err;
    expect_checkpointed(second, out);
    EXPECT_NE(second.err.find("resuming from " + checkpoint.string()), std::string::npos) << second.err;
    const long long k1 = first.reached, k2 = second.reached;
    EXPECT_GT(k1, 0) << first.err;
    EXPECT_GT(k2, k1) << second.err;
    std::printf("scan%s: interrupted at steps %lld and %lld\n", extra.c_str(), k1, k2);

    const auto last = test::run_tool("lpbf-scan", scene.scan_arguments(out, extra) + " --resume -q --report -");
    ASSERT_EQ(last.exit_code, 0) << last.err;
    EXPECT_NE(last.out.find("\"resumed\": true"), std::string::npos);
    EXPECT_FALSE(fs::exists(checkpoint)) << "the checkpoint is removed once the bed is written";
    const auto a = io::read_stage_file(reference), b = io::read_stage_file(out);
    EXPECT_GT(a.bonds.pairs.size(), 100u) << "the track melts powder and bonds it";
    EXPECT_EQ(test::differences(a, b), "");
    EXPECT_EQ(answers(plain.out), answers(last.out));
    fs::remove(out);
  }
}

// The cooling (implicit steps under an error bound, which carry the last step's rates), interrupted and resumed,
// ends where an uninterrupted one ends, bit for bit, at the same time to the target.
TEST(Resume, a_cooling_interrupted_and_resumed_ends_bit_identical_to_an_uninterrupted_one) {
  TrackScene scene;
  const fs::path scanned = scene.dir / "scanned.vtkhdf";
  ASSERT_EQ(test::run_tool("lpbf-scan", scene.scan_arguments(scanned, " -q")).exit_code, 0);
  // Also with the far field lumped (lib/stages/lumping.hpp): the lumping is made again from the same bed.
  for (const std::string lump : {"", " --lump-cell 40um --lump-tolerance 100K"}) {
    SCOPED_TRACE(lump);
    const fs::path out = scene.dir / "cooled.vtkhdf", reference = scene.dir / "reference.vtkhdf";
    const std::string args =
        scanned.string() + " --bc=-z=fixed:303K --target 304K --step-error 0.05K" + lump + " -o " + out.string();
    const auto plain = test::run_tool("lpbf-cool", args + " -q --report -");
    ASSERT_EQ(plain.exit_code, 0) << plain.err;
    if (!lump.empty()) {
      EXPECT_GT(nlohmann::json::parse(plain.out)["lumped"]["groups"].get<long>(), 0) << plain.out;
    }
    fs::rename(out, reference);
    // The progress follows the simulated time against --max-time, which the target ends long before: the signal
    // after a delay instead.
    const Stopped first = interrupt_after_a_delay("lpbf-cool", args, out);
    if (first.exit_code == 0) GTEST_SKIP() << "the cooling ended before the signal: " << first.err;
    expect_checkpointed(first, out);
    EXPECT_GT(first.reached, 0) << first.err;
    std::printf("cooling%s: interrupted at step %lld\n", lump.c_str(), first.reached);
    const auto last = test::run_tool("lpbf-cool", args + " --resume -q --report -");
    ASSERT_EQ(last.exit_code, 0) << last.err;
    EXPECT_EQ(test::differences(io::read_stage_file(reference), io::read_stage_file(out)), "");
    EXPECT_EQ(answers(plain.out), answers(last.out));
    EXPECT_FALSE(fs::exists(out.string() + ".checkpoint"));
    fs::remove(reference);
    fs::remove(out);
  }
}

// A scan checkpoint of another power is refused, naming the option, and kept; --resume is refused with a path read
// from stdin (nothing to check the checkpoint against) and with snapshots (written as the run goes).
TEST(Resume, a_scan_checkpoint_of_another_power_is_refused_and_stdin_or_snapshots_cannot_resume) {
  TrackScene scene;
  const fs::path out = scene.dir / "scan.vtkhdf", checkpoint = out.string() + ".checkpoint";
  const auto r = interrupt_run("lpbf-scan", scene.scan_arguments(out), at_progress("scan", 20));
  if (r.exit_code == 0) GTEST_SKIP() << "the scan ended before the signal: " << r.err;
  expect_checkpointed(r, out);
  const std::string saved = test::slurp(checkpoint);
  const auto other = test::run_tool("lpbf-scan", scene.scan_arguments(out, " --power 120W --resume -q"));
  EXPECT_EQ(other.exit_code, 1) << other.err;
  EXPECT_NE(other.err.find(checkpoint.string() + ": the checkpoint is of another run"), std::string::npos)
      << other.err;
  EXPECT_NE(other.err.find("power"), std::string::npos) << other.err;
  EXPECT_EQ(test::slurp(checkpoint), saved);
  EXPECT_FALSE(fs::exists(out));

  const auto piped = test::run_tool("lpbf-scan",
                                    scene.bed.string() + " --gcode - --layer 1 -o " + out.string() + " --resume -q",
                                    test::slurp(scene.gcode));
  EXPECT_EQ(piped.exit_code, 2) << piped.err;
  EXPECT_NE(piped.err.find("--resume needs the laser path in a file"), std::string::npos) << piped.err;
  const auto snapshots = test::run_tool("lpbf-scan", scene.scan_arguments(out, " --snapshot-every 1ms --resume -q"));
  EXPECT_EQ(snapshots.exit_code, 2) << snapshots.err;
  EXPECT_NE(snapshots.err.find("--snapshot-every"), std::string::npos) << snapshots.err;
  EXPECT_EQ(test::slurp(checkpoint), saved);
}
