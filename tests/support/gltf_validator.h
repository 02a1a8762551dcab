// SPDX-License-Identifier: GPL-3.0-or-later
// The Khronos glTF-Validator (npm gltf-validator) over files, through tests/fill/validate_glb.js.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace bwthumb::test {

struct ValidatorRun {
  // The script's exit code: 0 every file valid, 77 the validator is not installed (callers then
  // GTEST_SKIP with `output`), -1 the process did not exit normally; anything else a failure.
  int code = -1;
  std::string output;  // stdout and stderr: one line per file ("errors=N ..."), or the reason
};

// Runs node on the validation script with `paths` as arguments. Blocking; paths are quoted for sh.
ValidatorRun runGltfValidator(const std::vector<std::filesystem::path>& paths);

}  // namespace bwthumb::test
