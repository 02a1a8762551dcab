// SPDX-License-Identifier: GPL-3.0-or-later
// The one main() of bwthumb_bench (all tests/bench/*.cpp are linked into it).
#include <benchmark/benchmark.h>

BENCHMARK_MAIN();
