// SPDX-License-Identifier: GPL-3.0-or-later
// Picture-quality subcommands of bwthumb_benchtool (issue #12; definitions in quality.cpp and
// docs/perf/quality.md).
#pragma once

namespace bwthumb::bench {

// quality PATH [--sizes 64,128,256,1024] [--only A,B] [--out DIR] [--paper] [key=value ...]: one JSON line
// per model and size. PATH is a corpus folder (Khronos layout) or one model file; key=value pairs
// are request parameters added to size=N&format=png; --out writes each PNG and a shaded render;
// --paper adds resolution=<policy resolution>, i.e. the paper's path before the size policy.
int cmdQuality(int argc, char** argv);
// why MODEL SIZE [TOP] [key=value ...]: for every boundary between components, the rule that
// enabled or prevented its halo (Eq. 6-11), counted, and the TOP longest listed.
int cmdWhy(int argc, char** argv);
// montage OUT.png CELL ROW...: ROW = "label|a.png|b.png|..."; a contact sheet of CELL-px cells.
int cmdMontage(int argc, char** argv);

}  // namespace bwthumb::bench
