// SPDX-License-Identifier: GPL-3.0-or-later
// libFuzzer target: loadModel's sniffing and every loader (no hint). See fuzz_formats.h.
#include "fuzz_formats.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return bwthumb::fuzz::fuzzFormat(data, size, bwthumb::engine::ModelFormat::kUnknown);
}
