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

#include <nlohmann/json.hpp>

#include "scenes.h"
#include "synthetic_gltf.h"
#include "test_paths.h"

namespace bwthumb {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int exit_code = -1;
  std::string out, err;
};

std::string readText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Runs the CLI with `args` (already shell-quoted), capturing stdout and stderr (files, so not a
// terminal: batch prints its non-terminal progress lines).
CliRun runCli(const std::string& args, const fs::path& dir) {
  const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string cmd = std::string("'") + BWTHUMB_CLI_BIN + "' " + args + " >'" + out.string() + "' 2>'" +
                          err.string() + "'";
  const int status = std::system(cmd.c_str());
  CliRun r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = readText(out);
  r.err = readText(err);
  return r;
}

size_t countLinesStartingWith(const std::string& text, const std::string& prefix) {
  size_t n = 0;
  for (size_t pos = 0; pos < text.size();) {
    const size_t end = std::min(text.find('\n', pos), text.size());
    n += text.compare(pos, prefix.size(), prefix) == 0;
    pos = end + 1;
  }
  return n;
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

// Shards see part of the list: the clash check covers the whole list, and with --root the two
// same-named models of different folders land in different shards without losing either.
TEST_F(Cli, BatchShardsCheckClashesOverTheWholeList) {
  for (const char* shard : {"0/2", "1/2"}) {
    const CliRun r = runCli("batch --list " + q(dir_ / "list.txt") + " --shard " + shard + " " + q(dir_ / "out") +
                                " --sizes 32",
                            dir_);
    EXPECT_EQ(r.exit_code, 2) << shard;
    EXPECT_NE(r.err.find("would write the same outputs"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(dir_ / "out"));
  for (const char* shard : {"0/2", "1/2"}) {
    const CliRun r = runCli("batch --list " + q(dir_ / "list.txt") + " --root " + q(dir_) + " --shard " + shard +
                                " " + q(dir_ / "out") + " --sizes 32",
                            dir_);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.err.find("batch: 1 done, 0 failed, 0 skipped"), std::string::npos) << shard << ": " << r.err;
  }
  EXPECT_TRUE(fs::is_regular_file(dir_ / "out" / "a" / "model-32.png"));
  EXPECT_TRUE(fs::is_regular_file(dir_ / "out" / "b" / "model-32.png"));
  const CliRun bad = runCli("batch --list " + q(dir_ / "list.txt") + " --shard 2/2 " + q(dir_ / "out"), dir_);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--shard must be I/N"), std::string::npos) << bad.err;
}

// Resume compares the manifest (input hash, options, engine, output hashes), not existence.
TEST_F(Cli, BatchResumeRedoesWhatIsMissingOrChanged) {
  std::ofstream(dir_ / "one.txt") << (dir_ / "a" / "model.glb").string() << "\n";
  const std::string base = "batch --list " + q(dir_ / "one.txt") + " --root " + q(dir_) + " " + q(dir_ / "out") + " --sizes 32";
  const fs::path png = dir_ / "out" / "a" / "model-32.png";
  auto summary = [&](const std::string& extra) {
    const CliRun r = runCli(base + extra, dir_);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    // The summary is the last line: "batch: D done, F failed, S skipped (already complete), T s".
    const auto at = r.err.rfind("batch: ");
    const auto cut = r.err.rfind(", ");
    return at == std::string::npos || cut < at ? r.err : r.err.substr(at, cut - at);
  };
  EXPECT_EQ(summary(""), "batch: 1 done, 0 failed, 0 skipped (already complete)");
  const auto manifest = nlohmann::json::parse(readText(dir_ / "out" / "a" / "model.manifest.json"));
  EXPECT_EQ(manifest["status"], "ok");
  EXPECT_EQ(manifest["input_sha256"].get<std::string>().size(), 64u);
  EXPECT_EQ(manifest["outputs"].size(), 1u);
  EXPECT_EQ(summary(""), "batch: 0 done, 0 failed, 1 skipped (already complete)");
  // A 0-byte output (what a node crash could leave) is not done.
  std::ofstream(png, std::ios::trunc).close();
  EXPECT_EQ(summary(""), "batch: 1 done, 0 failed, 0 skipped (already complete)");
  EXPECT_GT(fs::file_size(png), 0u);
  // Changed options.
  const std::string plain = readText(png);
  EXPECT_EQ(summary(" --invert"), "batch: 1 done, 0 failed, 0 skipped (already complete)");
  EXPECT_NE(readText(png), plain);
  EXPECT_EQ(summary(" --invert"), "batch: 0 done, 0 failed, 1 skipped (already complete)");
  // A replaced model.
  const auto other = test::writeGltf(test::wheels(3), {});
  test::writeFileBytes(dir_ / "a" / "model.glb", other.model);
  EXPECT_EQ(summary(" --invert"), "batch: 1 done, 0 failed, 0 skipped (already complete)");
  for (const auto& e : fs::recursive_directory_iterator(dir_ / "out"))
    EXPECT_EQ(e.path().string().find(".part"), std::string::npos) << e.path();
}

TEST_F(Cli, BatchFailureIsRecordedInTheManifest) {
  test::writeFileBytes(dir_ / "a" / "broken.glb", std::vector<uint8_t>{'g', 'l', 'T', 'F', 2, 0, 0, 0});
  std::ofstream(dir_ / "broken.txt") << (dir_ / "a" / "broken.glb").string() << "\n";
  const CliRun r = runCli("batch --list " + q(dir_ / "broken.txt") + " --root " + q(dir_) + " " + q(dir_ / "out") +
                              " --sizes 32",
                          dir_);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("failed: " + (dir_ / "a" / "broken.glb").string() + ": "), std::string::npos) << r.err;
  const auto manifest = nlohmann::json::parse(readText(dir_ / "out" / "a" / "broken.manifest.json"));
  EXPECT_EQ(manifest["status"], "failed");
  EXPECT_FALSE(manifest["error"].get<std::string>().empty());
}

TEST_F(Cli, BatchPrintsProgressLinesWhenNotATerminal) {
  const CliRun r = runCli("batch --list " + q(dir_ / "list.txt") + " --root " + q(dir_) + " " + q(dir_ / "out") +
                              " --sizes 32 --progress-every 1",
                          dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(countLinesStartingWith(r.err, "batch: 1/2 models (1 done, 0 failed, 0 skipped), "), 1u) << r.err;
  EXPECT_EQ(countLinesStartingWith(r.err, "batch: 2/2 models (2 done, 0 failed, 0 skipped), "), 1u) << r.err;
  EXPECT_NE(r.err.find("models/s, ETA "), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\r'), std::string::npos) << "no terminal redraws in a log";
}

// On a terminal (script(1) gives the CLI a pseudo-terminal): one line redrawn with counts, rate, ETA.
TEST_F(Cli, BatchRedrawsOneProgressLineOnATerminal) {
  if (!fs::exists("/usr/bin/script")) GTEST_SKIP() << "no /usr/bin/script (bsdutils) to provide a terminal";
  const std::string inner = std::string("'") + BWTHUMB_CLI_BIN + "' batch --list " + q(dir_ / "list.txt") + " --root " +
                            q(dir_) + " " + q(dir_ / "out") + " --sizes 32";
  std::string quoted;  // `inner` as one single-quoted argument of script -c
  for (char c : inner) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  const fs::path out = dir_ / "tty.txt";
  const std::string cmd = "/usr/bin/script -qec '" + quoted + "' /dev/null >" + q(out) + " 2>&1 </dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string text = readText(out);
  EXPECT_NE(text.find("\rbatch: 2/2 models (2 done, 0 failed, 0 skipped), "), std::string::npos) << text;
  EXPECT_NE(text.find("models/s, ETA "), std::string::npos) << text;
}

TEST_F(Cli, WarningsNameTheirModel) {
  auto gltf = test::writeGltf(test::table(), {.encoding = test::GltfEncoding::kSeparate});
  auto j = nlohmann::json::parse(std::string(gltf.model.begin(), gltf.model.end()));
  j.erase("scenes");  // the loader warns and draws every root node
  j.erase("scene");
  const std::string text = j.dump();
  test::writeFileBytes(dir_ / "a" / "noscene.gltf", std::vector<uint8_t>(text.begin(), text.end()));
  for (const auto& [name, bytes] : gltf.resources) test::writeFileBytes(dir_ / "a" / name, bytes);
  const fs::path model = dir_ / "a" / "noscene.gltf";
  const CliRun r = runCli("render " + q(model) + " -o " + q(dir_ / "n.png") + " --size 32", dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("bwthumb: warning: " + model.string() + ": file has no scenes"), std::string::npos) << r.err;
}

TEST_F(Cli, EveryCommandHasHelp) {
  for (const std::string cmd : {"inspect", "render", "batch", "queue", "gallery"}) {
    for (const char* flag : {"--help", "-h"}) {
      const CliRun r = runCli(cmd + " " + flag, dir_);
      EXPECT_EQ(r.exit_code, 0) << cmd << " " << flag << ": " << r.err;
      EXPECT_NE(r.out.find("usage: bwthumb " + cmd), std::string::npos) << cmd << ": " << r.out;
      EXPECT_EQ(r.err, "") << cmd;
    }
  }
  const CliRun all = runCli("--help", dir_);
  EXPECT_EQ(all.exit_code, 0);
  EXPECT_NE(all.out.find("bwthumb batch --queue"), std::string::npos) << all.out;
}

TEST_F(Cli, BatchQueueRefusesABadUrlWithOneLine) {
  const CliRun r = runCli("batch --queue http://x/y --root " + q(dir_) + " " + q(dir_ / "out"), dir_);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--queue must be redis://HOST[:PORT]/KEY"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  const CliRun no_root = runCli("batch --queue redis://127.0.0.1:1/k " + q(dir_ / "out"), dir_);
  EXPECT_EQ(no_root.exit_code, 2);
  EXPECT_NE(no_root.err.find("needs --root"), std::string::npos) << no_root.err;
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
