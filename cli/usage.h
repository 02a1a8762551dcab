// SPDX-License-Identifier: GPL-3.0-or-later
// Usage text of each bwthumb command (`bwthumb COMMAND --help`; all of them for `bwthumb --help`).
#pragma once

#include <string>

#include "bwthumb/api/param_table.h"

namespace bwthumb::cli {

inline constexpr const char* kInspectUsage =
    "usage: bwthumb inspect MODEL [--scene N] [--view fixed|auto] [--up format|y|z|auto] [--azimuth D]\n"
    "  [--elevation D]: the load report, the welded model and the view a render would use\n";

inline constexpr const char* kRenderUsageHead =
    "usage: bwthumb render MODEL [-o OUT] [-f FORMAT] [render options] [--debug-buffers DIR] [--timings]\n"
    "  -f FORMAT is --format; --style fill -f glb writes the stylized model (also from -o NAME.glb).\n"
    "  Render options (the query parameters of the HTTP API, same names with '-' for '_'):\n";

// The render usage: the head above and one line per row of the parameter table.
inline std::string renderUsage() { return kRenderUsageHead + api::cliOptionsUsage(); }

inline constexpr const char* kBatchUsage =
    "usage: bwthumb batch INDIR OUTDIR [--sizes 64,256] [--formats png,svg] [-j N] [render options]\n"
    "       bwthumb batch --list FILE [--root DIR] [--shard I/N] OUTDIR [...]\n"
    "       bwthumb batch --queue redis://HOST:PORT/KEY --root DIR OUTDIR [--worker-id ID] [--lease-seconds S] [...]\n"
    "  Outputs: OUTDIR/<path under INDIR or --root, or the file name>-<size>.<ext>, and beside them\n"
    "  <name>.manifest.json (input SHA-256, options, engine version, output SHA-256s, or the failure).\n"
    "  A model whose manifest matches is skipped; anything missing or changed is rendered again.\n"
    "  --shard I/N: only the models k (0-based, in list order) with k % N == I; output names are checked\n"
    "  for clashes over the whole list first. --queue: take model paths from a Redis list until it and\n"
    "  every live worker's list are empty (bwthumb queue push fills it).\n"
    "  Progress on stderr: on a terminal one updating line; otherwise a line every --progress-every N\n"
    "  models (100) and every --progress-seconds S (30). Exit 0 done (queue: also when models failed;\n"
    "  they are recorded), 1 some models failed, 2 bad arguments, 3 the queue is unreachable.\n";

inline constexpr const char* kQueueUsage =
    "usage: bwthumb queue push redis://HOST:PORT/KEY --list FILE [--root DIR] [--once ID]\n"
    "       bwthumb queue status redis://HOST:PORT/KEY\n"
    "  push: appends the list's model paths to KEY after checking that no two would write the same\n"
    "  outputs under --root (--once ID: replace KEY by the list, once per ID however many pods race);\n"
    "  status: pending, held by each worker, and every failure with its reason.\n";

inline constexpr const char* kGalleryUsage = "usage: bwthumb gallery CORPUS OUTDIR [--sizes 64,128,256] [view options]\n";

}  // namespace bwthumb::cli
