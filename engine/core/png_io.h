// SPDX-License-Identifier: GPL-3.0-or-later
// PNG encoding with libpng directly. OpenCV's imgcodecs module would do the same, but it drags ~120
// shared libraries (GDAL, HDF5, ...) into every process: ~0.4 s of start-up and ~40 MB of RSS per
// `bwthumb render` and per server (docs/decisions/encode.md D-encode-7).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace bwthumb::engine {

// zlib strategies (the values of Z_* and of cv::IMWRITE_PNG_STRATEGY_*).
enum PngStrategy : int { kPngDefault = 0, kPngFiltered = 1, kPngHuffmanOnly = 2, kPngRle = 3, kPngFixed = 4 };

// Encodes a CV_8UC1 (grey), CV_8UC3 (BGR) or CV_8UC4 (BGRA) image at zlib `level` 0..9 with
// `strategy` and libpng's default row filters, exactly as cv::imencode(".png") does with
// IMWRITE_PNG_COMPRESSION = level and IMWRITE_PNG_STRATEGY. `bilevel` (grey only) writes a 1-bit
// image from the low bit of each value (0 and 255 are black and white). Returns false on failure.
bool encodePngMat(const cv::Mat& image, int level, int strategy, bool bilevel, std::vector<uint8_t>* out);

}  // namespace bwthumb::engine
