// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once

#include <filesystem>
#include <vector>

#include "bwthumb/api/params.h"

namespace bwthumb::cli {

// Renders one variant of every model under `corpus` at `sizes` (png, plus svg) beside a shaded
// render; writes OUT/index.html, OUT/montage.png and OUT/img/*. Returns the process exit code.
int runGallery(const std::filesystem::path& corpus, const std::filesystem::path& out_dir,
               const std::vector<int>& sizes, const api::RenderParams& params);

}  // namespace bwthumb::cli
