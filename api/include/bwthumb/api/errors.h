// SPDX-License-Identifier: GPL-3.0-or-later
// The one table that maps engine error codes to HTTP statuses and stable problem codes.
#pragma once

#include <string>

#include "bwthumb/core/result.h"

namespace bwthumb::api {

struct ErrorMapping {
  engine::ErrorCode code;
  int http_status;
  const char* problem_code;  // stable, machine-readable (RFC 9457 extension member "code")
  const char* title;         // short human title
};

const ErrorMapping& mapError(engine::ErrorCode code);

// Process exit code for the CLI: 2 for bad input/parameters, 3 for limits, 4 for deadline, 1 other.
int exitCodeFor(engine::ErrorCode code);

}  // namespace bwthumb::api
