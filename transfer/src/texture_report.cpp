// The JSON of engine-ready textures: mip cleanliness and the error of each compressed level.
#include "meshlod/texture_report.h"

#include <algorithm>
#include <cmath>

namespace meshlod {

nlohmann::ordered_json mip_cleanliness_json(const MipCleanliness& clean, int size) {
  nlohmann::ordered_json shares = nlohmann::ordered_json::array();
  for (double share : clean.clean_share) shares.push_back(share);
  const int level = clean.deepest_clean_level;
  return {{"clean_down_to_level", level},
          {"clean_down_to_size", level >= 0 ? std::max(1, size >> level) : 0},
          {"clean_share", shares}};
}

nlohmann::ordered_json engine_textures_json(const std::vector<EngineTexture>& textures) {
  nlohmann::ordered_json doc = nlohmann::ordered_json::object();
  for (const EngineTexture& texture : textures) {
    const CompressedTexture& c = texture.compressed;
    nlohmann::ordered_json levels = nlohmann::ordered_json::array();
    for (const LevelError& e : texture.errors) {
      nlohmann::ordered_json level = {{"size", std::max(e.width, e.height)}, {"texels", e.texels}};
      if (c.format == BlockFormat::bc5) {
        level["mean_angle_degrees"] = e.mean_angle_degrees;
        level["p99_angle_degrees"] = e.p99_angle_degrees;
      } else {
        // JSON has no infinity: an exact level is reported as null.
        level["psnr_db"] = std::isfinite(e.psnr_db) ? nlohmann::ordered_json(e.psnr_db) : nlohmann::ordered_json();
      }
      levels.push_back(level);
    }
    doc[texture.name] = {{"format", block_format_name(c.format)},
                         {"bytes", c.dds.size()},
                         {"rgba8_bytes", c.rgba8_bytes},
                         {"ratio", double(c.rgba8_bytes) / double(std::max<size_t>(1, c.dds.size()))},
                         {"levels", levels}};
  }
  return doc;
}

}  // namespace meshlod
