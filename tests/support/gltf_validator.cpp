// SPDX-License-Identifier: GPL-3.0-or-later
#include "gltf_validator.h"

#include <sys/wait.h>

#include <cstdio>

namespace bwthumb::test {

ValidatorRun runGltfValidator(const std::vector<std::filesystem::path>& paths) {
  std::string command = "node '" + std::string(BWTHUMB_SOURCE_DIR) + "/tests/fill/validate_glb.js'";
  for (const auto& p : paths) command += " '" + p.string() + "'";
  command += " 2>&1";
  ValidatorRun run;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) {
    run.output = "popen failed: " + command;
    return run;
  }
  char buf[512];
  while (fgets(buf, sizeof buf, pipe)) run.output += buf;
  const int status = pclose(pipe);
  run.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

}  // namespace bwthumb::test
