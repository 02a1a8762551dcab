// SPDX-License-Identifier: GPL-3.0-or-later Stage `encode`: encoders of a realised layout into
// bytes. All functions are pure (OpenCV and potracelib keep no shared state per call) and safe to
// call concurrently.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bwthumb/styles/bw/realise.h"
#include "bwthumb/core/result.h"
#include "bwthumb/output.h"

namespace bwthumb::engine {

enum class Background { kWhite, kTransparent };

struct EncodeOptions {
  int width = 256, height = 256;   // output box in pixels; the layout is scaled to fit, centred
  Background background = Background::kWhite;
  bool invert = false;             // swap black and white (background stays as chosen)
  double width_px = 5.0;           // Width used for this layout (ties Potrace options, §6.3)
  // D-quality-9 (1-bit PNG on a white background only): after thresholding, every black and white
  // stroke is made at least this many output pixels wide where the ink allows (cleanStrokes);
  // 0: off (the paper's plain 50% threshold).
  double clean_stroke_px = 0;
  // D-quality-12 (with clean_stroke_px): the cleaning keeps parts. Black pixels without a disk
  // are widened where completing costs at most one pixel of evidence more than removing them, and
  // otherwise left, never removed; then the pixels of large parts (>= 1% of the foreground) whose
  // black share the cleaning changed by more than half or whose boundary no longer shows a colour
  // change (as scripts/quality.py's "not distinct"), and of the members (>= 4 output px) of a
  // class whose black shares it spread by more than `alike_tolerance` and more than before, keep
  // their thresholded colour in a new run (at most four more). `member` gives per layout pixel
  // (row-major, the layout's size) the component it shows, -1 on the background; `member_class`
  // the congruence class per component (both required for the second part).
  bool clean_keep_parts = false;
  const std::vector<int32_t>* member = nullptr;
  const std::vector<uint32_t>* member_class = nullptr;
  double alike_tolerance = 0.2;
  // D-quality-13 (1-bit PNG on a white background, with `member`, `member_class` and
  // `member_color`, the colour per component, 1 = black): after the cleaning and the outline, for
  // each congruence class whose members' black shares (over each member's output mask, >= 4 px)
  // differ by more than `alike_tolerance`, the strokes of the other colour inside the outlying
  // members (connected pieces within the member, smallest first) take the class's colour until
  // the shares lie within it. Black pixels on the silhouette's boundary stay (the outline), and
  // pieces whose change leaves a large part (>= 1% of the foreground) without a visible boundary
  // are put back.
  bool equalise_classes = false;
  const std::vector<uint8_t>* member_color = nullptr;
};

// Output sizes accepted by every encoder (each side); outside this range: kInvalidParameter.
constexpr int kMinOutputSide = 1;
constexpr int kMaxOutputSide = 16384;

// Where the layout lands in the output box: scaled uniformly by min(out_w / w, out_h / h), each
// fitted side rounded to whole pixels (at least 1), centred (left/top get the smaller half of the
// slack). Shared by the raster encoders and the SVG so both formats place the drawing identically.
struct FitRect {
  int x = 0, y = 0, width = 0, height = 0;
};
FitRect fitLayout(int layout_width, int layout_height, int out_width, int out_height);

// Down-samples the layout to the output box. Returns 8-bit coverage of "ink" (black) per output
// pixel (0 = no ink, 255 = full ink) and 8-bit foreground coverage (for transparency).
struct Downsampled {
  int width = 0, height = 0;
  std::vector<uint8_t> ink;        // fraction of black in the footprint, 0..255
  std::vector<uint8_t> cover;      // fraction of non-background in the footprint, 0..255
};
// Area-averaged (cv::resize INTER_AREA) into the FitRect; pixels outside it have ink = cover = 0.
// `cover` is left empty unless `with_cover` (the ink does not depend on it). Returns an empty
// Downsampled (width 0) for an empty layout or an output side outside
// [kMinOutputSide, kMaxOutputSide].
Downsampled downsampleLayout(const LayoutImage& layout, int out_width, int out_height,
                             bool with_cover = true);

// D-quality-9: strokes of at least `diameter` output pixels in a 1-bit picture. `black` (1 =
// black, row-major width x height) is changed so that, where possible, every pixel of either
// colour lies in a digital disk of that diameter (the pixels of an n x n block, n =
// floor(diameter), whose centres lie within diameter / 2 of its centre) of its own colour; outside
// the picture counts as white. A pixel without such a disk either changes colour or has the
// cheapest disk through it completed, whichever costs less ink evidence (|share - 127.5| / 127.5
// per changed pixel, `share` the black share 0..255 per pixel); completing is preferred up to one
// pixel of evidence, so thin features widen rather than vanish; white strokes (halos, lines, gaps
// between parts) are always widened when a disk through them can be completed inside the picture.
// At most `max_passes` passes; returns the pixels changed. diameter < 2 or > 64: nothing changes.
// Pixels where `fixed` (same size as `black`, may be null) is non-zero keep their colour; with
// `drop_black` false a black pixel is widened or left, never removed (D-quality-12).
uint64_t cleanStrokes(int width, int height, double diameter, const std::vector<uint8_t>& share,
                      std::vector<uint8_t>* black, int max_passes = 2,
                      const std::vector<uint8_t>* fixed = nullptr, bool drop_black = true);

// All encoders fail with kInvalidParameter for an output side outside [kMinOutputSide,
// kMaxOutputSide] or an empty layout, and with kInternal when the codec fails.
//
// png: 1-bit bilevel PNG, ink thresholded at 50% of the output pixel. With a transparent
// background (a 1-bit PNG has no alpha) it is an 8-bit RGBA PNG holding only opaque black, opaque
// white and fully transparent pixels (alpha thresholded at 50% cover, colour by the ink share of
// the covered part); decision D-encode-1. Written by libpng (engine/core/png_io.h).
Result<std::vector<uint8_t>> encodePng(const LayoutImage& layout, const EncodeOptions& options);
// gray: 8-bit anti-aliased grayscale PNG at maximum compression (the smallest over the zlib
// strategies). With a transparent background: RGBA with R = G = B = grey (un-premultiplied) and
// alpha = cover (D-encode-1).
Result<std::vector<uint8_t>> encodeGray(const LayoutImage& layout, const EncodeOptions& options);
// svg: Potrace over the full-resolution layout, scaled to the output box; turdsize and alphamax
// derived from Width (potraceParams, D-encode-3). White background: a white <rect> and one black
// even-odd <path>. Transparent: no rect, a white even-odd <path> of the silhouette under the black
// one. Coordinates are rounded to 2 decimals and written relative (exact: deltas of rounded
// absolute points).
struct SvgStats {
  uint64_t paths = 0;    // closed Potrace curves written (all <path> elements)
  uint64_t anchors = 0;  // on-curve nodes: 1 per Bezier segment, 2 per Potrace corner segment
};
Result<std::string> encodeSvg(const LayoutImage& layout, const EncodeOptions& options);
Result<std::string> encodeSvg(const LayoutImage& layout, const EncodeOptions& options,
                              SvgStats* stats);

// The Potrace parameters encodeSvg uses for a layout traced at Width `width_px` and drawn at
// `scale` output pixels per layout pixel.
struct PotraceParams {
  int turdsize = 2;           // paths of at most this area (layout px^2) are dropped
  double alphamax = 1.2;      // corner threshold
  double opttolerance = 0.2;  // curve-merging tolerance, layout px
};
PotraceParams potraceParams(double width_px, double scale);

}  // namespace bwthumb::engine
