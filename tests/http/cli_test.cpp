// SPDX-License-Identifier: GPL-3.0-or-later
// The bwthumb command line as a user runs it: real processes on synthetic models.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "scenes.h"
#include "synthetic_gltf.h"
#include "test_paths.h"

namespace bwthumb {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int exit_code = -1;
  std::string err;
};

// Runs the CLI with `args` (already shell-quoted), capturing stderr.
CliRun runCli(const std::string& args, const fs::path& dir) {
  const fs::path err = dir / "stderr.txt";
  const std::string cmd = std::string("'") + BWTHUMB_CLI_BIN + "' " + args + " >/dev/null 2>'" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  CliRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(err);
  r.err.assign(std::istreambuf_iterator<char>(in), {});
  return r;
}

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::outputDir("cli") / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "a");
    fs::create_directories(dir_ / "b");
    const auto glb = test::writeGltf(test::table(), {});
    test::writeFileBytes(dir_ / "a" / "model.glb", glb.model);
    test::writeFileBytes(dir_ / "b" / "model.glb", glb.model);
    std::ofstream(dir_ / "list.txt") << (dir_ / "a" / "model.glb").string() << "\n"
                                     << (dir_ / "b" / "model.glb").string() << "\n";
  }
  fs::path dir_;
};

TEST_F(Cli, BatchListRefusesTwoModelsThatWouldShareOutputs) {
  const CliRun r = runCli("batch --list " + q(dir_ / "list.txt") + " " + q(dir_ / "out") + " --sizes 32", dir_);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("would write the same outputs"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one line: " << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out" / "model-32.png"));
}

TEST_F(Cli, BatchListWithRootMirrorsThePaths) {
  const CliRun r = runCli("batch --list " + q(dir_ / "list.txt") + " --root " + q(dir_) + " " + q(dir_ / "out") +
                           " --sizes 32",
                       dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::is_regular_file(dir_ / "out" / "a" / "model-32.png"));
  EXPECT_TRUE(fs::is_regular_file(dir_ / "out" / "b" / "model-32.png"));
  // Resumable: a second run finds both complete and renders nothing.
  const CliRun again = runCli("batch --list " + q(dir_ / "list.txt") + " --root " + q(dir_) + " " +
                               q(dir_ / "out") + " --sizes 32",
                           dir_);
  EXPECT_EQ(again.exit_code, 0) << again.err;
}

TEST_F(Cli, BatchListRefusesAModelOutsideTheRoot) {
  const CliRun r = runCli("batch --list " + q(dir_ / "list.txt") + " --root " + q(dir_ / "a") + " " +
                           q(dir_ / "out") + " --sizes 32",
                       dir_);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("is not under --root"), std::string::npos) << r.err;
}

TEST_F(Cli, RenderOfAMissingFileFailsWithOneLine) {
  const CliRun r = runCli("render " + q(dir_ / "nope.glb") + " -o " + q(dir_ / "x.png"), dir_);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "x.png"));
}

TEST_F(Cli, RenderWritesEveryRequestedSize) {
  const CliRun r = runCli("render " + q(dir_ / "a" / "model.glb") + " -o " + q(dir_ / "t.png") + " --size 32,64", dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  int found = 0;
  for (const auto& e : fs::directory_iterator(dir_))
    found += e.path().extension() == ".png" && e.path().filename().string().rfind("t", 0) == 0;
  EXPECT_EQ(found, 2);
}

}  // namespace
}  // namespace bwthumb
