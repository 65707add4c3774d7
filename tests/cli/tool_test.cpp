// The common CLI layer: quantity options, config files, exit codes, error format, refusing to overwrite inputs.
#include <gtest/gtest.h>

#include <fstream>

#include "cli/tool.hpp"
#include "core/error.hpp"
#include "support/test_support.hpp"

namespace {

struct Run {
  int code;
  std::string err;
  double power;
};

// Runs a Tool with a --power option in-process and captures stderr.
Run run_power_tool(std::vector<std::string> args) {
  lpbf::cli::Tool tool("demo", "demo tool");
  double power = 100.0;
  lpbf::cli::add_quantity(tool.app(), "--power", power, lpbf::units::power, "Laser power");
  args.insert(args.begin(), "lpbf-demo");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  testing::internal::CaptureStderr();
  const int code = tool.run(static_cast<int>(argv.size()), argv.data(), [](lpbf::cli::Tool&) {});
  return {code, testing::internal::GetCapturedStderr(), power};
}

}  // namespace

TEST(CliQuantity, BareWattsAndKilowattsMeanTheSame) {
  for (const char* value : {"45", "45W", "0.045kW"}) {
    const auto r = run_power_tool({"--power", value});
    EXPECT_EQ(r.code, 0) << value << ": " << r.err;
    EXPECT_DOUBLE_EQ(r.power, 45.0) << value;
  }
}

TEST(CliQuantity, WrongDimensionExitsTwoNamingTheOption) {
  const auto r = run_power_tool({"--power", "45m/s"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("lpbf-demo: error: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--power"), std::string::npos) << r.err;
}

TEST(CliQuantity, ConfigFileSetsAQuantity) {
  lpbf::test::TempDir dir;
  std::ofstream(dir / "c.toml") << "power = \"0.2kW\"\n";
  const auto r = run_power_tool({"--config", (dir / "c.toml").string()});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_DOUBLE_EQ(r.power, 200.0);
}

TEST(CliQuantity, UnknownOptionIsAUsageError) {
  const auto r = run_power_tool({"--powr", "45W"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("lpbf-demo: error:"), std::string::npos);
}

TEST(CliTool, FailureExitsOneWithTheToolPrefix) {
  lpbf::cli::Tool tool("demo", "demo");
  char name[] = "lpbf-demo";
  char* argv[] = {name};
  testing::internal::CaptureStderr();
  const int code = tool.run(1, argv, [](lpbf::cli::Tool&) { throw lpbf::Error("bed.vtkhdf: no such file"); });
  const auto err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, 1);
  EXPECT_EQ(err, "lpbf-demo: error: bed.vtkhdf: no such file\n");
}

TEST(CliTool, ReportIsWrittenAsJsonAfterSuccessOnly) {
  lpbf::test::TempDir dir;
  const auto report = (dir / "r.json").string();
  {
    lpbf::cli::Tool tool("demo", "demo");
    std::vector<std::string> args{"lpbf-demo", "--report", report};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    EXPECT_EQ(tool.run(3, argv.data(), [](lpbf::cli::Tool& t) { t.report()["answer"] = 42; }), 0);
    const auto j = nlohmann::json::parse(std::ifstream(report));
    EXPECT_EQ(j["answer"], 42);
    EXPECT_EQ(j["tool"], "lpbf-demo");
    EXPECT_TRUE(j.contains("wall_time_s"));
  }
  std::filesystem::remove(report);
  {
    // The peak resident memory: at least the 64 MB the body touched, and not absurdly more.
    lpbf::cli::Tool tool("demo", "demo");
    std::vector<std::string> args{"lpbf-demo", "--report", report};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    EXPECT_EQ(tool.run(3, argv.data(),
                       [](lpbf::cli::Tool& t) {
                         std::vector<char> block(64u << 20, 1);  // resident once written
                         t.report()["touched"] = static_cast<int>(block[block.size() / 2]);
                       }),
              0);
    const auto j = nlohmann::json::parse(std::ifstream(report));
    ASSERT_TRUE(j.contains("peak_rss_bytes"));
    EXPECT_GE(j["peak_rss_bytes"].get<std::int64_t>(), std::int64_t{64} << 20);
    EXPECT_LT(j["peak_rss_bytes"].get<std::int64_t>(), std::int64_t{8} << 30);
  }
  std::filesystem::remove(report);
  {
    lpbf::cli::Tool tool("demo", "demo");
    std::vector<std::string> args{"lpbf-demo", "--report", report};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    testing::internal::CaptureStderr();
    EXPECT_EQ(tool.run(3, argv.data(), [](lpbf::cli::Tool&) { throw lpbf::Error("boom"); }), 1);
    testing::internal::GetCapturedStderr();
    EXPECT_FALSE(std::filesystem::exists(report));
  }
}

TEST(CliTool, OutputEqualToAnInputIsRefused) {
  lpbf::test::TempDir dir;
  std::ofstream(dir / "bed.vtkhdf") << "x";
  lpbf::cli::Tool tool("demo", "demo");
  EXPECT_THROW(tool.check_outputs({dir / "bed.vtkhdf"}, {dir / "." / "bed.vtkhdf"}), lpbf::UsageError);
  EXPECT_NO_THROW(tool.check_outputs({dir / "bed.vtkhdf"}, {dir / "out.vtkhdf"}));
}

TEST(CliTool, HelpAndVersionExitZero) {
  lpbf::cli::Tool tool("demo", "demo");
  char name[] = "lpbf-demo";
  char version[] = "--version";
  char* argv[] = {name, version};
  testing::internal::CaptureStdout();
  EXPECT_EQ(tool.run(2, argv, [](lpbf::cli::Tool&) { FAIL() << "body ran on --version"; }), 0);
  EXPECT_NE(testing::internal::GetCapturedStdout().find("lpbf-demo 0."), std::string::npos);
}

TEST(CliConfig, OwnSectionOverridesTopLevelAndOtherSectionsAreIgnored) {
  lpbf::test::TempDir dir;
  std::ofstream(dir / "print.toml") << "power = \"100W\"\nspot = \"3\"\n[demo]\npower = \"0.3kW\"\n[other]\npower = \"1W\"\n";
  const auto r = run_power_tool({"--config", (dir / "print.toml").string()});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_DOUBLE_EQ(r.power, 300.0);
}

TEST(CliConfig, CommandLineWinsOverConfig) {
  lpbf::test::TempDir dir;
  std::ofstream(dir / "print.toml") << "[demo]\npower = \"0.3kW\"\n";
  const auto r = run_power_tool({"--config", (dir / "print.toml").string(), "--power", "45W"});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_DOUBLE_EQ(r.power, 45.0);
}

TEST(CliConfig, UnknownKeyInOwnSectionIsAUsageError) {
  lpbf::test::TempDir dir;
  std::ofstream(dir / "print.toml") << "[demo]\npowr = \"0.3kW\"\n";
  const auto r = run_power_tool({"--config", (dir / "print.toml").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("powr"), std::string::npos) << r.err;
}

TEST(CliConfig, MissingConfigFileIsAUsageError) {
  const auto r = run_power_tool({"--config", "/nonexistent/print.toml"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("print.toml"), std::string::npos) << r.err;
}
