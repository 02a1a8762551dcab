// SPDX-License-Identifier: GPL-3.0-or-later
#include "test_paths.h"

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace bwthumb::test {

std::optional<std::filesystem::path> corpusDir() {
  std::filesystem::path dir;
  if (const char* env = std::getenv("BWTHUMB_CORPUS"); env && *env) {
    dir = env;
  } else {
    dir = BWTHUMB_DEFAULT_CORPUS;
  }
  std::error_code ec;
  if (!std::filesystem::is_directory(dir / "valid", ec)) return std::nullopt;
  return std::filesystem::weakly_canonical(dir, ec);
}

std::vector<uint8_t> readFileBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

void writeFileBytes(const std::filesystem::path& path, const std::vector<uint8_t>& bytes) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

std::filesystem::path outputDir(const std::string& name) {
  std::filesystem::path root = BWTHUMB_TEST_OUTPUT_DIR;
  if (const char* env = std::getenv("BWTHUMB_TEST_OUTPUT"); env && *env) root = env;
  auto dir = root / name;
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace bwthumb::test
