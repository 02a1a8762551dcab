// SPDX-License-Identifier: GPL-3.0-or-later
// Stage `masses` (size policy, docs/decisions/quality.md D-quality-20): clusters of patches
// narrower than Width become one patch, in the spirit of §6.3 ("patches narrower than Width are
// merged with their neighbours"), at the level of components.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "bwthumb/core/render.h"
#include "bwthumb/core/result.h"
#include "bwthumb/styles/bw/patches.h"

namespace bwthumb::engine {

struct MassOptions {
  double width_px = 5.0;  // Width, analysis pixels (§6.3)
  // Members: free patches with D(P) < member_max_d * Width. At 0.5 (2 D(P) < Width) Eq. 3 and
  // Eq. 7 give a member neither contrast nor halo with any neighbour: the layout can only merge it.
  double member_max_d = 0.5;
  // A cluster becomes a mass when its own D is at least mass_min_d * Width (at 0.5 the mass can
  // contrast with its neighbours, Eq. 3) and it holds at least min_members member patches (a
  // city, a grille: with 2 the masses also took pairs of bolts and rods apart from their twins,
  // D-quality-20).
  double mass_min_d = 0.5;
  uint32_t min_members = 8;
};

struct Masses {
  PatchGraph graph;        // the regrouped graph (Patch::mass marks the masses)
  uint32_t count = 0;      // masses formed
  uint32_t members = 0;    // member patches absorbed
  uint64_t gap_px = 0;     // pixels of other patches absorbed (gaps narrower than Width)
};

// Members (free patches, i.e. whose component is not in `fixed_component` (indexed by component;
// shorter vectors mean free), narrower than Width) are closed by a disk of diameter Width within the
// foreground: gaps narrower than Width between them, of any patch, join them; the background never
// does. Each 4-connected piece of the closing with at least min_members members and a distance
// transform maximum >= mass_min_d * Width becomes one patch (Patch::mass, component
// first_mass_component + k); patches that lost gap pixels keep the rest (tiny remnants merge into
// a neighbour, D-patch-2); every other patch keeps its pixels and measures. Returns nullopt when
// no mass forms (the graph is then used as it is). With `component_class` (congruence class per
// component; empty: none), a class of which fewer visible members would lie mostly in masses
// than mostly outside is taken out of the members and the masses are formed once more, so that
// congruent parts look alike (more rounds cascade: VC's city lost its mass at 64 px). Deterministic; pure.
Result<std::optional<Masses>> formMasses(const PatchGraph& graph, const RenderBuffers& buffers,
                                         const std::vector<uint8_t>& fixed_component,
                                         const std::vector<uint32_t>& component_class,
                                         uint32_t first_mass_component, const MassOptions& options,
                                         const PatchOptions& patch_options,
                                         const Deadline& deadline);

}  // namespace bwthumb::engine
