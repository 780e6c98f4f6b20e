// Mip chains: a 2x2 box per level in the space the map means (sRGB decoded to linear light,
// normals as vectors renormalized), and the check that the gutters keep levels clean.
#include "meshlod/mips.h"

#include <tbb/parallel_for.h>

#include <cmath>

namespace meshlod {

namespace {

// The sRGB transfer functions (IEC 61966-2-1).
float srgb_to_linear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

float linear_to_srgb(float v) {
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1 / 2.4f) - 0.055f;
}

// Level `fine` halved: each texel the mean of its 2x2 children, in the encoding's space.
BakedMap halve(const BakedMap& fine, MapEncoding encoding, MipFilter filter) {
  BakedMap coarse{fine.name, std::max(1, fine.width / 2), std::max(1, fine.height / 2), fine.channels, {}};
  const int c = fine.channels;
  coarse.texels.resize(size_t(coarse.width) * coarse.height * c);
  const bool as_stored = filter == MipFilter::box || encoding == MapEncoding::linear;
  tbb::parallel_for(0, coarse.height, [&](int y) {
    for (int x = 0; x < coarse.width; ++x) {
      float sum[4] = {0, 0, 0, 0};
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          const int fx = std::min(2 * x + dx, fine.width - 1), fy = std::min(2 * y + dy, fine.height - 1);
          const float* p = &fine.texels[(size_t(fy) * fine.width + fx) * c];
          for (int k = 0; k < c; ++k) {
            // sRGB colour channels average in linear light; alpha is linear already.
            const bool srgb = !as_stored && encoding == MapEncoding::srgb_color && k < 3;
            // Normals average as vectors: decoded to [-1, 1].
            const bool vector = !as_stored && encoding == MapEncoding::normal_vector && k < 3;
            sum[k] += srgb ? srgb_to_linear(p[k]) : vector ? 2 * p[k] - 1 : p[k];
          }
        }
      float* out = &coarse.texels[(size_t(y) * coarse.width + x) * c];
      for (int k = 0; k < c; ++k) out[k] = sum[k] / 4;
      if (as_stored) continue;
      if (encoding == MapEncoding::srgb_color) {
        for (int k = 0; k < std::min(c, 3); ++k) out[k] = linear_to_srgb(out[k]);
      } else if (c >= 3) {
        Vec3f n(out[0], out[1], out[2]);
        n = n.squaredNorm() > 0 ? n.normalized() : Vec3f(0, 0, 1);
        for (int k = 0; k < 3; ++k) out[k] = 0.5f * n[k] + 0.5f;
      }
    }
  });
  return coarse;
}

}  // namespace

MapEncoding encoding_of(const BakedMap& map) {
  if (map.name == "color") return MapEncoding::srgb_color;
  if (map.name == "normal") return MapEncoding::normal_vector;
  return MapEncoding::linear;
}

std::vector<BakedMap> build_mip_chain(const BakedMap& base, MapEncoding encoding, MipFilter filter) {
  std::vector<BakedMap> chain{base};
  while (chain.back().width > 1 || chain.back().height > 1) chain.push_back(halve(chain.back(), encoding, filter));
  return chain;
}

std::vector<std::vector<uint8_t>> coverage_chain(const TexelCharts& charts) {
  std::vector<std::vector<uint8_t>> masks{charts.covered};
  int width = charts.width, height = charts.height;
  while (width > 1 || height > 1) {
    const int w = std::max(1, width / 2), h = std::max(1, height / 2);
    const std::vector<uint8_t>& fine = masks.back();
    std::vector<uint8_t> coarse(size_t(w) * h, 0);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx)
            coarse[size_t(y) * w + x] |=
                fine[size_t(std::min(2 * y + dy, height - 1)) * width + std::min(2 * x + dx, width - 1)];
    masks.push_back(std::move(coarse));
    width = w;
    height = h;
  }
  return masks;
}

MipCleanliness measure_mip_cleanliness(const TexelCharts& charts) {
  MipCleanliness result;
  // Per level, the one chart every level-0 texel under a level texel comes from, or mixed.
  std::vector<int32_t> pure = charts.chart;
  int width = charts.width, height = charts.height;
  size_t covered = 0;
  for (uint8_t c : charts.covered) covered += c;
  for (int level = 0;; ++level) {
    // A bilinear lookup at the centre of level-0 texel (x, y) reads the level texels around
    // (x + 0.5) / 2^level - 0.5 on each axis, clamped at the borders.
    const float scale = 1.0f / float(1 << level);
    std::vector<size_t> clean_rows(charts.height, 0);
    tbb::parallel_for(0, charts.height, [&](int y) {
      for (int x = 0; x < charts.width; ++x) {
        const size_t i = size_t(y) * charts.width + x;
        if (!charts.covered[i]) continue;
        const float u = (x + 0.5f) * scale - 0.5f, v = (y + 0.5f) * scale - 0.5f;
        const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
        bool clean = true;
        for (int dy = 0; dy < 2 && clean; ++dy)
          for (int dx = 0; dx < 2 && clean; ++dx) {
            const int lx = std::clamp(x0 + dx, 0, width - 1), ly = std::clamp(y0 + dy, 0, height - 1);
            clean = pure[size_t(ly) * width + lx] == charts.chart[i];
          }
        clean_rows[y] += clean;
      }
    });
    size_t clean = 0;
    for (size_t n : clean_rows) clean += n;
    result.clean_share.push_back(covered ? double(clean) / covered : 1.0);
    if (clean == covered && result.deepest_clean_level == level - 1) result.deepest_clean_level = level;
    if (width == 1 && height == 1) break;
    const int w = std::max(1, width / 2), h = std::max(1, height / 2);
    std::vector<int32_t> coarse(size_t(w) * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        int32_t chart = pure[size_t(2 * y) * width + 2 * x];
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx)
            if (pure[size_t(std::min(2 * y + dy, height - 1)) * width + std::min(2 * x + dx, width - 1)] != chart)
              chart = TexelCharts::mixed_chart;
        coarse[size_t(y) * w + x] = chart;
      }
    pure = std::move(coarse);
    width = w;
    height = h;
  }
  return result;
}

}  // namespace meshlod
