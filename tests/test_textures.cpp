// transfer/ mips and block compression: normal chains stay unit length, colour filters in
// linear light, gutters keep levels clean, BC5/BC1 decode (through OpenImageIO) within their
// bounds, sizes, determinism.
#include "fixtures.h"
#include "meshlod/bake_files.h"
#include "meshlod/compress.h"
#include "meshlod/mips.h"
#include "meshlod/transfer.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <random>

namespace meshlod {
namespace {

float quantized(float v) {
  return std::round(std::clamp(v, 0.0f, 1.0f) * 255.0f) / 255.0f;
}

// Random unit normals over the upper hemisphere, encoded 0.5 n + 0.5.
BakedMap random_normal_map(int size, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> gauss;
  BakedMap map{"normal", size, size, 3, {}};
  for (int i = 0; i < size * size; ++i) {
    Vec3f n(gauss(rng), gauss(rng), gauss(rng));
    n = n.normalized();
    n.z() = std::fabs(n.z());
    for (int k = 0; k < 3; ++k) map.texels.push_back(0.5f * n[k] + 0.5f);
  }
  return map;
}

// A bumpy sphere (the original) baked onto a coarse one packed into charts; `jitter` moves the
// LOD's vertices radially at random by up to that fraction, for many small charts.
BakeResult bumpy_sphere_bake(int size, float jitter = 0) {
  Mesh original = test::make_icosphere(5);
  for (Vec3f& p : original.positions) {
    const Vec3f u = p.normalized();
    p = u * (1 + 0.04f * std::sin(9 * u.x()) * std::sin(7 * u.y()) * std::sin(8 * u.z()));
  }
  original.normals.clear();
  compute_smooth_normals(original);
  Mesh lod = test::make_icosphere(jitter > 0 ? 3 : 2);
  if (jitter > 0) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> radial(1 - jitter, 1 + jitter);
    for (Vec3f& p : lod.positions) p *= radial(rng);
    lod.normals.clear();
  }
  prepare_for_bake(lod, AtlasChoice::charts, size, "lod");
  BakeOptions options;
  options.size = size;
  options.bake_color = false;
  return bake(original, lod, options);
}

TEST(Mips, RenormalizedNormalsStayUnitLengthAtEveryLevel) {
  const std::vector<BakedMap> chain = build_mip_chain(random_normal_map(64, 7), MapEncoding::normal_vector);
  ASSERT_EQ(chain.size(), 7u) << "64, 32, 16, 8, 4, 2, 1";
  for (size_t level = 0; level < chain.size(); ++level) {
    EXPECT_EQ(chain[level].width, 64 >> level);
    float worst = 0;
    for (size_t i = 0; i < chain[level].texels.size(); i += 3) {
      const Vec3f n(2 * quantized(chain[level].texels[i]) - 1, 2 * quantized(chain[level].texels[i + 1]) - 1,
                    2 * quantized(chain[level].texels[i + 2]) - 1);
      worst = std::max(worst, std::fabs(n.norm() - 1));
    }
    EXPECT_LT(worst, 0.01f) << "level " << level << ": the 8-bit normal's length is off by more than 1%";
  }
  // The naive chain shortens random normals: what the renormalization is for.
  const std::vector<BakedMap> box =
      build_mip_chain(random_normal_map(64, 7), MapEncoding::normal_vector, MipFilter::box);
  double length = 0;
  for (size_t i = 0; i < box[2].texels.size(); i += 3)
    length += (2 * Vec3f(box[2].texels[i], box[2].texels[i + 1], box[2].texels[i + 2]).array() - 1).matrix().norm();
  EXPECT_LT(length / (box[2].texels.size() / 3), 0.9) << "box-filtered level 2 should be visibly short";
}

// Black and white texels side by side average to half the light: sRGB 0.7354, not 0.5.
TEST(Mips, ColorFiltersInLinearLight) {
  BakedMap checker{"color", 4, 4, 4, {}};
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      const float v = (x + y) % 2 ? 1.0f : 0.0f;
      checker.texels.insert(checker.texels.end(), {v, v, 0.2f, v});
    }
  const std::vector<BakedMap> chain = build_mip_chain(checker, encoding_of(checker));
  ASSERT_EQ(chain.size(), 3u);
  const float half_light = 1.055f * std::pow(0.5f, 1 / 2.4f) - 0.055f;
  for (size_t level = 1; level < chain.size(); ++level)
    for (size_t i = 0; i < chain[level].texels.size(); i += 4) {
      EXPECT_NEAR(chain[level].texels[i], half_light, 1e-5f) << "level " << level;
      EXPECT_NEAR(chain[level].texels[i + 1], half_light, 1e-5f);
      EXPECT_NEAR(chain[level].texels[i + 2], 0.2f, 1e-5f) << "a constant stays itself";
      EXPECT_NEAR(chain[level].texels[i + 3], 0.5f, 1e-6f) << "alpha is linear";
    }
  const std::vector<BakedMap> box = build_mip_chain(checker, MapEncoding::srgb_color, MipFilter::box);
  EXPECT_NEAR(box[1].texels[0], 0.5f, 1e-6f);
}

// Two charts in a 64 x 64 map: x < 24 and x >= 40, a 16-texel gutter between them.
TEST(Mips, DilatedGuttersKeepLevelsClean) {
  auto make_charts = [] {
    TexelCharts charts;
    charts.width = charts.height = 64;
    charts.covered.assign(64 * 64, 0);
    charts.chart.assign(64 * 64, TexelCharts::mixed_chart);
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x)
        if (x < 24 || x >= 40) {
          charts.covered[y * 64 + x] = 1;
          charts.chart[y * 64 + x] = x < 24 ? 0 : 1;
        }
    return charts;
  };
  TexelCharts charts = make_charts();
  BakedMap map{"displacement", 64, 64, 1, std::vector<float>(64 * 64, 0.0f)};
  for (int y = 0; y < 64; ++y)
    for (int x = 40; x < 64; ++x) map.texels[y * 64 + x] = 1;
  std::vector<uint8_t> filled = charts.covered;
  dilate_charts({&map}, charts, filled, 8);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      ASSERT_TRUE(filled[y * 64 + x]) << x << "," << y;
      ASSERT_EQ(charts.chart[y * 64 + x], x < 32 ? 0 : 1) << x << "," << y;
      ASSERT_EQ(map.texels[y * 64 + x], x < 32 ? 0.0f : 1.0f) << "each side grows from its own chart";
    }
  // Lookups from x = 23 read level texels whose blocks end at x = 32 down to level 4 (blocks
  // of 16); at level 5 the second block belongs to the other chart.
  const MipCleanliness clean = measure_mip_cleanliness(charts);
  ASSERT_EQ(clean.clean_share.size(), 7u);
  EXPECT_EQ(clean.deepest_clean_level, 4);
  EXPECT_LT(clean.clean_share[5], 1.0);
  // Without the dilation the gutter is background from level 0 on.
  const MipCleanliness undilated = measure_mip_cleanliness(make_charts());
  EXPECT_EQ(undilated.deepest_clean_level, -1);
  EXPECT_LT(undilated.clean_share[0], 1.0);
}

// The chart atlas's gutters and the bake's dilation: clean down to a quarter of the size.
TEST(Mips, ChartAtlasBakeIsCleanDownToLevelTwo) {
  const BakeResult result = bumpy_sphere_bake(256);
  const MipCleanliness clean = measure_mip_cleanliness(result.texel_charts);
  EXPECT_GE(clean.deepest_clean_level, 2) << "share clean at level 2: " << clean.clean_share[2];
  const BakedMap& normal = result.maps[0];
  for (size_t i = 0; i < normal.texels.size(); i += 3) {
    const float length =
        (2 * Vec3f(normal.texels[i], normal.texels[i + 1], normal.texels[i + 2]).array() - 1).matrix().norm();
    ASSERT_NEAR(length, 1.0f, 1e-4f) << "texel " << i / 3 << ", gutters included";
  }
}

// The chart atlas places its boxes on 4x4-texel blocks: no compression block holds covered
// texels of two charts, also when many charts leave only 2 texels of padding (the finer LOD).
TEST(Mips, NoCompressionBlockHoldsTwoCharts) {
  for (const auto& [size, jitter] : {std::pair{256, 0.0f}, std::pair{128, 0.15f}}) {
    const BakeResult result = bumpy_sphere_bake(size, jitter);
    const TexelCharts& charts = result.texel_charts;
    size_t blocks_with_charts = 0;
    for (int by = 0; by + 4 <= charts.height; by += 4)
      for (int bx = 0; bx + 4 <= charts.width; bx += 4) {
        int32_t block_chart = TexelCharts::mixed_chart;
        for (int y = by; y < by + 4; ++y)
          for (int x = bx; x < bx + 4; ++x) {
            const size_t i = size_t(y) * charts.width + x;
            if (!charts.covered[i]) continue;
            if (block_chart == TexelCharts::mixed_chart) block_chart = charts.chart[i];
            ASSERT_EQ(charts.chart[i], block_chart) << size << "²: block at " << bx << ", " << by;
          }
        blocks_with_charts += block_chart != TexelCharts::mixed_chart;
      }
    EXPECT_GT(blocks_with_charts, size_t(size * size / 16 / 8)) << "charts in more than an eighth of the blocks";
  }
}

TEST(Compress, Bc5NormalMapDecodesWithinTheAngularBounds) {
  const BakeResult result = bumpy_sphere_bake(256);
  const std::vector<BakedMap> chain = build_mip_chain(result.maps[0], MapEncoding::normal_vector);
  const CompressedTexture bc5 = compress_mip_chain(chain, choose_block_format(chain[0], MapEncoding::normal_vector));
  EXPECT_EQ(bc5.format, BlockFormat::bc5);
  EXPECT_LE(bc5.dds.size() * 4, bc5.rgba8_bytes + 4 * 128 + 4 * 2 * 16)
      << "BC5 is 1 byte per texel against 4, "
         "but for the header and the 2x2 and 1x1 blocks";
  const std::vector<BakedMap> decoded = decode_dds(bc5.dds, "bc5");
  ASSERT_EQ(decoded.size(), chain.size()) << "OpenImageIO reads every level";
  const std::vector<LevelError> errors =
      compare_chains(chain, decoded, MapEncoding::normal_vector, coverage_chain(result.texel_charts));
  ASSERT_EQ(errors.size(), chain.size());
  for (size_t level = 0; level < 4; ++level) {
    EXPECT_GT(errors[level].texels, 0u);
    EXPECT_LT(errors[level].mean_angle_degrees, 2.0) << "level " << level;
    EXPECT_LT(errors[level].p99_angle_degrees, 6.0) << "level " << level;
  }
  // A decoded map that ignores the data would be far off: the comparison can fail.
  std::vector<BakedMap> flat = decoded;
  for (BakedMap& level : flat)
    for (size_t i = 0; i < level.texels.size(); i += 3)
      level.texels[i] = level.texels[i + 1] = 0.5f, level.texels[i + 2] = 1;
  EXPECT_GT(compare_chains(chain, flat, MapEncoding::normal_vector, coverage_chain(result.texel_charts))[0]
                .mean_angle_degrees,
            2.0);
}

TEST(Compress, OpaqueColorIsBc1EightTimesSmallerAndBytesAreStable) {
  BakedMap color{"color", 128, 128, 4, {}};
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x)
      color.texels.insert(color.texels.end(), {0.9f - 0.6f * (x + y) / 254.0f, 0.2f + 0.5f * (x + y) / 254.0f,
                                               0.1f + 0.05f * x / 127.0f, 1.0f});
  const std::vector<BakedMap> chain = build_mip_chain(color, MapEncoding::srgb_color);
  ASSERT_EQ(choose_block_format(color, MapEncoding::srgb_color), BlockFormat::bc1);
  const CompressedTexture bc1 = compress_mip_chain(chain, BlockFormat::bc1);
  const size_t header = 128, tiny_levels = 2 * 8;  // 2x2 and 1x1 still take a whole block each
  EXPECT_EQ((bc1.dds.size() - header - tiny_levels) * 8, bc1.rgba8_bytes - 4 * (4 + 1));
  const std::vector<BakedMap> decoded = decode_dds(bc1.dds, "bc1");
  ASSERT_EQ(decoded.size(), chain.size());
  TexelCharts all;
  all.width = all.height = 128;
  all.covered.assign(128 * 128, 1);
  const std::vector<LevelError> errors = compare_chains(chain, decoded, MapEncoding::srgb_color, coverage_chain(all));
  EXPECT_GT(errors[0].psnr_db, 35.0) << "a gradient between two colours is what BC1 blocks hold well";
  // Red stays red: NVTT's input order (BGRA) and OpenImageIO's output order (RGBA) agree.
  EXPECT_NEAR(decoded[0].texels[0], quantized(chain[0].texels[0]), 4 / 255.0f);
  EXPECT_NEAR(decoded[0].texels[2], quantized(chain[0].texels[2]), 4 / 255.0f);
  EXPECT_EQ(compress_mip_chain(chain, BlockFormat::bc1).dds, bc1.dds) << "compression is deterministic";

  BakedMap translucent = color;
  translucent.texels[3] = 0.5f;
  EXPECT_EQ(choose_block_format(translucent, MapEncoding::srgb_color), BlockFormat::bc3);
}

TEST(Compress, BakedChainsAreTheSameForAnyThreadCount) {
  std::vector<std::vector<uint8_t>> dds;
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    const BakeResult result = bumpy_sphere_bake(128);
    dds.push_back(
        compress_mip_chain(build_mip_chain(result.maps[0], MapEncoding::normal_vector), BlockFormat::bc5).dds);
  }
  EXPECT_EQ(dds[0], dds[1]);
}

TEST(Compress, CorruptDdsNamesTheTexture) {
  std::vector<uint8_t> bytes = {'D', 'D', 'S', ' ', 1, 2, 3};
  try {
    decode_dds(bytes, "broken.dds");
    FAIL() << "a truncated DDS must not decode";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("broken.dds"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace meshlod
