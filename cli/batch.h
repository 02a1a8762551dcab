// SPDX-License-Identifier: GPL-3.0-or-later
// `bwthumb batch` (a folder, a list, a shard of a list, or a Redis work queue) and `bwthumb queue`.
#pragma once

namespace bwthumb::cli {

// Both return the process exit code (see kBatchUsage / kQueueUsage in usage.h).
int cmdBatch(int argc, char** argv);
int cmdQueue(int argc, char** argv);

}  // namespace bwthumb::cli
