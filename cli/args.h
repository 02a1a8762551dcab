// SPDX-License-Identifier: GPL-3.0-or-later
// Command-line parsing shared by the bwthumb commands.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "bwthumb/api/params.h"
#include "bwthumb/engine.h"

namespace bwthumb::cli {

struct Args {
  std::vector<std::string> positional;
  api::KeyValues params;       // render parameters (same names as the HTTP query)
  std::string output;          // -o
  std::string debug_dir;       // --debug-buffers
  std::string list_file;       // --list (batch, queue push)
  std::string root;            // --root (batch, queue push): outputs mirror the model paths under it
  std::string shard;           // --shard I/N (batch --list): the models k (0-based) with k % N == I
  std::string queue;           // --queue redis://HOST:PORT/KEY (batch): take models from a Redis list
  std::string worker_id;       // --worker-id (batch --queue): default $HOSTNAME-PID
  std::string once;            // --once ID (queue push): fill the queue once per ID (e.g. the Job's uid)
  int lease_seconds = 30;      // --lease-seconds (batch --queue): a silent worker's models go back after it
  int progress_every = 100;    // --progress-every N: a progress line every N models (not on a terminal)
  int progress_seconds = 30;   // --progress-seconds S: ... and at least every S seconds
  int jobs = 1;                // -j (batch)
  bool timings = false;        // --timings (render): one JSON line of stage times on stderr
  bool help = false;           // --help / -h anywhere: print the command's usage, exit 0
};

// Maps --kebab-case options to the parameter names of api/params.h; the options above are taken
// out. Fails (kInvalidParameter, message naming the option) on a missing or out-of-range value.
engine::Result<Args> parseArgs(int argc, char** argv, int first);

// True (after printing `usage` on stdout) when the arguments parsed and asked for --help.
bool wantsHelp(const engine::Result<Args>& args, const char* usage);

// Prints "bwthumb: MESSAGE" on stderr (one line) and returns `code`.
int fail(const std::string& message, int code = 2);
int fail(const engine::Error& e);

// png/gray/svg/json from a file name (.gray.png before .png); nullopt for anything else.
std::optional<engine::Format> formatFromPath(const std::string& path);

}  // namespace bwthumb::cli
