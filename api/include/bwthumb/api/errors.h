// SPDX-License-Identifier: GPL-3.0-or-later
// The HTTP status and title of each engine error code. The stable problem code is the engine's own
// name (engine::errorCodeName, the one table of names).
#pragma once

#include <string>

#include "bwthumb/core/result.h"

namespace bwthumb::api {

struct ErrorMapping {
  engine::ErrorCode code;
  int http_status;
  const char* problem_code;  // engine::errorCodeName(code): stable, machine-readable (the
                             // RFC 9457 extension member "code")
  const char* title;         // short human title
};

const ErrorMapping& mapError(engine::ErrorCode code);

// Process exit code for the CLI: 2 for bad input/parameters, 3 for limits, 4 for deadline, 1 other.
int exitCodeFor(engine::ErrorCode code);

}  // namespace bwthumb::api
