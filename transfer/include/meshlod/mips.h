// meshlod transfer: mip chains for baked maps, and how far down a chain stays clean.
//
// What an engine samples at a distance is a coarser mip level, so the levels are filtered in
// the space the map means: colour in linear light (sRGB decoded, averaged, encoded again),
// tangent-space normals as vectors (decoded, averaged, renormalized at every level: a plain
// average of encoded normals shortens and bends them, and surfaces darken far away), other
// maps linearly. Each level halves both sizes (rounded down, at least 1) by a 2x2 box over
// the finer level, down to 1 x 1; odd sizes drop their last row or column.
#pragma once

#include "meshlod/transfer.h"

#include <cstdint>
#include <vector>

namespace meshlod {

enum class MapEncoding {
  srgb_color,     // RGB(A) in sRGB, alpha linear (glTF baseColorTexture)
  normal_vector,  // 0.5 * n + 0.5 in RGB (glTF normalTexture)
  linear,         // anything else (displacement)
};

// The encoding a baked map's name implies: "color" sRGB, "normal" vectors, others linear.
MapEncoding encoding_of(const BakedMap& map);

enum class MipFilter {
  by_encoding,  // as described above (what meshlod writes)
  box,          // every channel averaged as stored: the naive chain, for comparison only
};

// Level 0 (a copy of `base`) to 1 x 1. Deterministic for any thread count.
std::vector<BakedMap> build_mip_chain(const BakedMap& base, MapEncoding encoding,
                                      MipFilter filter = MipFilter::by_encoding);

// Which level-0 texels a level-k texel covers: a texel of level k+1 is covered when any of its
// 2x2 children is. One mask per level, level 0 first; the sizes follow build_mip_chain.
std::vector<std::vector<uint8_t>> coverage_chain(const TexelCharts& charts);

// A level is clean when, at every covered texel's centre, the four level texels a bilinear
// lookup reads average only texels of that texel's own chart (covered, or gutter filled from
// that chart alone): no background and no other chart blends into the surface.
struct MipCleanliness {
  std::vector<double> clean_share;  // per level: share of covered texels whose lookup is clean
  int deepest_clean_level = -1;     // every level down to this one has clean_share 1; -1: none
};

MipCleanliness measure_mip_cleanliness(const TexelCharts& charts);

}  // namespace meshlod
