// SPDX-License-Identifier: GPL-3.0-or-later
#include "png_io.h"

#include <png.h>

#include <csetjmp>

namespace bwthumb::engine {
namespace {

void appendBytes(png_structp png, png_bytep data, png_size_t length) {
  auto* out = static_cast<std::vector<uint8_t>*>(png_get_io_ptr(png));
  out->insert(out->end(), data, data + length);
}
void noFlush(png_structp) {}

struct PngJob {
  png_bytep* rows;
  png_uint_32 width, height;
  int depth, color, level, strategy;
  bool bilevel, bgr;
  std::vector<uint8_t>* out;
};

// Everything libpng may longjmp out of, with only trivially destructible locals (setjmp rules).
bool writePng(png_structp png, png_infop info, const PngJob* job) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_write_fn(png, job->out, appendBytes, noFlush);
  png_set_compression_level(png, job->level);
  png_set_compression_strategy(png, job->strategy);
  png_set_IHDR(png, info, job->width, job->height, job->depth, job->color, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (job->bilevel) png_set_packing(png);
  if (job->bgr) png_set_bgr(png);
  png_write_image(png, job->rows);
  png_write_end(png, info);
  return true;
}

}  // namespace

bool encodePngMat(const cv::Mat& image, int level, int strategy, bool bilevel, std::vector<uint8_t>* out) {
  if (image.empty() || image.depth() != CV_8U) return false;
  const int channels = image.channels();
  if (channels != 1 && channels != 3 && channels != 4) return false;
  if (bilevel && channels != 1) return false;
  out->clear();
  std::vector<png_bytep> rows(static_cast<size_t>(image.rows));
  for (int y = 0; y < image.rows; ++y) rows[y] = const_cast<png_bytep>(image.ptr<uint8_t>(y));
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return false;
  }
  const PngJob job{rows.data(),
                   static_cast<png_uint_32>(image.cols),
                   static_cast<png_uint_32>(image.rows),
                   bilevel ? 1 : 8,
                   channels == 1 ? PNG_COLOR_TYPE_GRAY : channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_RGBA,
                   level,
                   strategy,
                   bilevel,
                   channels > 1,
                   out};
  const bool ok = writePng(png, info, &job);
  png_destroy_write_struct(&png, &info);
  if (!ok) out->clear();
  return ok;
}

}  // namespace bwthumb::engine
