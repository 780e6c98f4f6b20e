// meshlod transfer: the JSON that `meshlod bake --compress` and `meshlod build --compress` write
// about engine-ready textures. Keys are stable; build scripts read them.
#pragma once

#include "meshlod/compress.h"

#include <nlohmann/json.hpp>

namespace meshlod {

// How far down the baked maps' mip chains stay clean: `clean_down_to_level` (-1: not even
// level 0), its size in texels, and `clean_share` per level (share of covered texels whose
// bilinear lookup reads only their own chart).
nlohmann::ordered_json mip_cleanliness_json(const MipCleanliness& clean, int size);

// Per compressed map: `format`, `bytes` (the DDS file), `rgba8_bytes`, `ratio`, and per mip
// level its `size` and errors against the uncompressed chain over the covered texels:
// `mean_angle_degrees` and `p99_angle_degrees` for normal maps, `psnr_db` for colour.
nlohmann::ordered_json engine_textures_json(const std::vector<EngineTexture>& textures);

}  // namespace meshlod
