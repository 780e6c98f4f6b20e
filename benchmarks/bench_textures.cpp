// Engine-ready textures: what mip filtering and block compression do to baked maps.
//
// For each scan: meshlod's simplifier makes the LOD, which gets the chart atlas `meshlod build`
// gives an LOD without UVs, and meshlod bakes its tangent-space normal map (and colour map
// when the scan has colour) at 1024². Then, per map:
//  - the mip chain, and how far down it stays clean (no other chart or background read);
//  - BC5 (normals) or BC1/BC3 (colour) through NVTT, decoded again by OpenImageIO: mean and
//    99th-percentile angle per level for normals, PSNR for colour, and the size against RGBA8;
//  - the appearance at a distance: an Embree ray caster renders the original and the LOD from
//    the 6 axis views at a resolution where the GPU would sample mip level 2 to 3 (the level
//    is chosen per pixel from the UV footprint of neighbouring pixels, as trilinear filtering
//    does) and compares each variant's shading normal with the original's normal filtered
//    by a tent of radius one pixel (4×4 rays): level 0 alone (no mips), the renormalized chain, a plain box
//    chain, each also through BC5; and the same metric up close, where level 0 is sampled.
//
// Usage: bench_textures REPORT.md [--quick]   (skips with exit 0 when ../shared/data is absent)
#include "angle_stats.h"
#include "machine_info.h"
#include "meshlod/bake_files.h"
#include "meshlod/closest_point.h"
#include "meshlod/compress.h"
#include "meshlod/io.h"
#include "meshlod/mips.h"
#include "meshlod/simplify.h"
#include "meshlod/transfer.h"

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>

namespace {

using namespace meshlod;
namespace fs = std::filesystem;

using bench::angle_degrees;
using bench::AngleStats;
using bench::interpolate;
using bench::summarize;

// The UV where a ray meets the plane of LOD triangle `t` (extrapolated outside it): what a GPU
// interpolates for the neighbouring pixel.
Vec2f uv_on_plane(const Mesh& lod, size_t t, const Vec3f& origin, const Vec3f& direction) {
  const Vec3f a = lod.corner_position(t, 0), b = lod.corner_position(t, 1), c = lod.corner_position(t, 2);
  const Vec3f normal = (b - a).cross(c - a);
  const float distance = normal.dot(a - origin) / normal.dot(direction);
  const Vec3f p = origin + distance * direction;
  const float area = normal.squaredNorm();
  const float wb = normal.dot((p - a).cross(c - a)) / area, wc = normal.dot((b - a).cross(p - a)) / area;
  const Triangle& w = lod.triangles[t];
  return (1 - wb - wc) * lod.uvs[0][w[0]] + wb * lod.uvs[0][w[1]] + wc * lod.uvs[0][w[2]];
}

// Trilinear lookup: bilinear in the two levels around `level`, blended.
Vec4f sample_chain(const std::vector<BakedMap>& chain, const Vec2f& uv, float level) {
  level = std::clamp(level, 0.0f, float(chain.size() - 1));
  const int fine = static_cast<int>(std::floor(level));
  const int coarse = std::min<int>(fine + 1, static_cast<int>(chain.size()) - 1);
  const float blend = level - fine;
  return (1 - blend) * sample_map(chain[fine], uv) + blend * sample_map(chain[coarse], uv);
}

// How a variant turns a sampled texel into a shading normal: glTF's n = normalize(TBN (2 t - 1)).
// `normalize` false: a shader that lights with the filtered vector as it comes, shortened.
Vec3f shade_tangent(const Mesh& lod, const SurfacePoint& s, const Vec4f& texel, bool normalize = true) {
  const Vec3f x = 2 * texel.head<3>().array() - 1;
  const Vec3f n = interpolate(lod, lod.normals, s).normalized();
  const Vec4f t4 = interpolate(lod, lod.tangents, s);
  const Vec3f t = t4.head<3>().normalized();
  const Vec3f b = (t4.w() < 0 ? -1.0f : 1.0f) * n.cross(t);
  const Vec3f shading = x.x() * t + x.y() * b + x.z() * n;
  return normalize ? shading.normalized() : shading;
}

// The light of the Lambert comparison for a view looking along `direction`: from behind the
// viewer's left shoulder, so that every view has lit and grazing parts.
Vec3f light_for(const Vec3f& direction, const Vec3f& right, const Vec3f& up) {
  return (-direction + 0.6f * up - 0.4f * right).normalized();
}

struct Variant {
  std::string name;
  std::function<Vec3f(const SurfacePoint&, const Vec2f& uv, float level)> normal;
};

// Lambert shading max(0, n . l) against the anti-aliased reference's: the mean absolute
// difference and the mean signed one (negative: darker than the original).
struct LambertStats {
  double mean_absolute = 0, mean_signed = 0;
};

struct Render {
  int resolution = 0;
  double mean_level = 0;  // the mip level the pixels sample, averaged
  std::vector<AngleStats> variants;
  std::vector<LambertStats> lambert;
};

// 6 axis views of `resolution`² orthographic pixels. The reference is the original's normal
// under a tent of radius one pixel (4×4 rays); each variant is shaded at the pixel's centre ray, from the
// LOD hit, with the mip level of the pixel's UV footprint (log2 of the texels it spans). Pixels
// whose LOD hit lies farther than `match_distance` from the original's are left out (they show
// different places of the object, which no map can fix).
Render render(const Mesh& original, const SurfaceQuery& original_query, const Mesh& lod, const SurfaceQuery& lod_query,
              int map_size, const std::vector<Variant>& variants, int resolution, float match_distance) {
  const BoundingBox box = bounding_box(original);
  const Vec3f center = 0.5f * (box.min + box.max);
  const float extent = box.diagonal(), pixel = extent / resolution;
  const size_t count = variants.size();
  std::vector<std::vector<float>> angles(count);
  std::vector<double> lambert_absolute(count, 0), lambert_signed(count, 0);
  double level_sum = 0;
  size_t level_count = 0;
  for (int view = 0; view < 6; ++view) {
    const int axis = view / 2;
    Vec3f direction = Vec3f::Zero();
    direction[axis] = view % 2 ? -1.0f : 1.0f;
    const Vec3f right = Vec3f::Unit((axis + 1) % 3), up = Vec3f::Unit((axis + 2) % 3);
    const Vec3f light = light_for(direction, right, up);
    std::vector<std::vector<float>> rows(size_t(resolution) * count);
    std::vector<std::vector<double>> row_lambert(resolution, std::vector<double>(2 * count, 0));
    std::vector<double> row_level(resolution, 0);
    std::vector<size_t> row_pixels(resolution, 0);
    tbb::parallel_for(0, resolution, [&](int y) {
      for (int x = 0; x < resolution; ++x) {
        auto origin_at = [&](float px, float py) {
          return center - direction * extent + right * (px / resolution - 0.5f) * extent +
                 up * (py / resolution - 0.5f) * extent;
        };
        const Vec3f origin = origin_at(x + 0.5f, y + 0.5f);
        const SurfacePoint o = original_query.raycast(origin, direction, 0, 2 * extent);
        const SurfacePoint l = lod_query.raycast(origin, direction, 0, 2 * extent);
        if (!o.valid() || !l.valid() || (l.point - o.point).norm() > match_distance) continue;
        // The anti-aliased reference: the original's normals under a tent of radius one pixel
        // (the kernel a bilinear lookup applies at the level where a texel spans a pixel).
        Vec3f reference = Vec3f::Zero();
        float reference_lambert = 0, weights = 0;
        for (int sy = 0; sy < 4; ++sy)
          for (int sx = 0; sx < 4; ++sx) {
            const float dx = (sx - 1.5f) / 2, dy = (sy - 1.5f) / 2;
            const SurfacePoint s =
                original_query.raycast(origin_at(x + 0.5f + dx, y + 0.5f + dy), direction, 0, 2 * extent);
            const float weight = (1 - std::fabs(dx)) * (1 - std::fabs(dy));
            if (!s.valid()) continue;
            const Vec3f n = interpolate(original, original.normals, s).normalized();
            reference += weight * n;
            reference_lambert += weight * std::max(0.0f, n.dot(light));
            weights += weight;
          }
        if (weights == 0) continue;  // the tent's rays all missed: no reference here
        reference_lambert /= weights;
        const Vec2f uv = interpolate(lod, lod.uvs[0], l);
        const Vec2f du = uv_on_plane(lod, l.triangle, origin + right * pixel, direction) - uv;
        const Vec2f dv = uv_on_plane(lod, l.triangle, origin + up * pixel, direction) - uv;
        const float footprint = std::max(du.norm(), dv.norm()) * map_size;
        const float level = std::isfinite(footprint) ? std::max(0.0f, std::log2(std::max(footprint, 1e-6f))) : 0.0f;
        row_level[y] += level;
        row_pixels[y] += 1;
        for (size_t v = 0; v < count; ++v) {
          const Vec3f n = variants[v].normal(l, uv, level);
          rows[size_t(y) * count + v].push_back(angle_degrees(n, reference));
          const double lambert = std::max(0.0f, n.dot(light)) - reference_lambert;
          row_lambert[y][2 * v] += std::fabs(lambert);
          row_lambert[y][2 * v + 1] += lambert;
        }
      }
    });
    for (size_t i = 0; i < rows.size(); ++i)
      angles[i % count].insert(angles[i % count].end(), rows[i].begin(), rows[i].end());
    for (int y = 0; y < resolution; ++y) {
      level_sum += row_level[y];
      level_count += row_pixels[y];
      for (size_t v = 0; v < count; ++v) {
        lambert_absolute[v] += row_lambert[y][2 * v];
        lambert_signed[v] += row_lambert[y][2 * v + 1];
      }
    }
  }
  Render result;
  result.resolution = resolution;
  result.mean_level = level_count ? level_sum / level_count : 0;
  for (size_t v = 0; v < count; ++v) {
    const double pixels = std::max<double>(1, double(angles[v].size()));
    result.lambert.push_back({lambert_absolute[v] / pixels, lambert_signed[v] / pixels});
    result.variants.push_back(summarize(std::move(angles[v])));
  }
  return result;
}

// The chain quantized to 8 bits, as the PNG fallback or the RGBA8 levels an engine would upload.
std::vector<BakedMap> quantized(std::vector<BakedMap> chain) {
  for (BakedMap& level : chain)
    for (float& v : level.texels) v = std::round(std::clamp(v, 0.0f, 1.0f) * 255.0f) / 255.0f;
  return chain;
}

struct MapRow {
  std::string model, map;
  EngineTexture texture;
};

// Per level, over the covered texels: the renormalized chain's worst |length - 1| before
// quantization, and the box chain's mean and smallest length (what a shader that does not
// normalize would shade with).
struct LengthRow {
  std::vector<double> renormalized_worst, box_mean, box_min;
};

LengthRow measure_lengths(const std::vector<BakedMap>& renormalized, const std::vector<BakedMap>& box,
                          const std::vector<std::vector<uint8_t>>& coverage) {
  LengthRow row;
  for (size_t l = 0; l < renormalized.size() && l < coverage.size(); ++l) {
    double worst = 0, sum = 0, smallest = 1;
    size_t count = 0;
    for (size_t i = 0; i < coverage[l].size(); ++i) {
      if (!coverage[l][i]) continue;
      auto length = [i](const BakedMap& m) {
        return (2 * Vec3f(m.texels[i * m.channels], m.texels[i * m.channels + 1], m.texels[i * m.channels + 2])
                        .array() -
                1)
            .matrix()
            .norm();
      };
      worst = std::max<double>(worst, std::fabs(length(renormalized[l]) - 1));
      const double b = length(box[l]);
      sum += b;
      smallest = std::min(smallest, b);
      ++count;
    }
    row.renormalized_worst.push_back(worst);
    row.box_mean.push_back(count ? sum / count : 1);
    row.box_min.push_back(smallest);
  }
  return row;
}

struct ModelRow {
  std::string model;
  size_t original_triangles = 0, lod_triangles = 0;
  MipCleanliness clean;
  LengthRow lengths;
  Render near_view, far_view;
};

const std::vector<std::string> variant_names = {"unbaked (vertex normals)",
                                                "level 0 only (no mips)",
                                                "renormalized chain",
                                                "box chain",
                                                "renormalized chain, BC5",
                                                "box chain, BC5",
                                                "box chain, shader does not normalize"};

}  // namespace

int main(int argc, char** argv) {
  const std::string report_path = argc > 1 ? argv[1] : "benchmarks/results/textures.md";
  const bool quick = argc > 2 && std::string(argv[2]) == "--quick";
  const std::string data = MESHLOD_SHARED_DATA_DIR;
  if (!fs::exists(data)) {
    fmt::print("bench_textures: {} not found: skipped\n", data);
    return 0;
  }
  // The transfer issue's ratios. The coral's UV seams hold its LOD at about 23k triangles
  // whatever the target, so it runs once.
  struct Model {
    std::string name, path;
    std::vector<double> ratios;
  };
  std::vector<Model> models = {{"bunny", data + "/stanford_bunny/bun_zipper.ply", {0.1, 0.01}},
                               {"armadillo", data + "/stanford_armadillo_libigl/armadillo.obj", {0.1, 0.01}},
                               {"horse", data + "/cyberware_horse/horse.ply", {0.1, 0.01}},
                               {"coral (textured)", data + "/smithsonian_usnm1145291/usnm_1145291.glb", {0.1}}};
  if (quick) models.resize(1);
  const int size = 1024;
  std::vector<MapRow> map_rows;
  std::vector<ModelRow> model_rows;
  const auto start = std::chrono::steady_clock::now();
  for (const Model& model : models) {
    LoadOptions load;
    load.drop_degenerate = true;
    Mesh original = load_mesh(model.path, load);
    if (!original.has_normals()) compute_smooth_normals(original);
    for (const double ratio : model.ratios) {
      const std::string name = fmt::format("{} {:g}%", model.name, 100 * ratio);
      fmt::print("bench_textures: {}\n", name);
      SimplifyOptions simplify_options;
      simplify_options.target_triangles = static_cast<size_t>(std::llround(ratio * original.triangles.size()));
      Mesh lod = simplify(original, simplify_options).mesh;
      lod.normals.clear();
      lod.uvs = {};
      prepare_for_bake(lod, AtlasChoice::charts, size, name);
      BakeOptions options;
      options.size = size;
      options.bake_color =
          original.has_colors() || (!original.materials.empty() && !original.materials[0].base_color_texture.empty());
      const BakeResult baked = bake(original, lod, options, model.name, name + " LOD");
      ModelRow row{
          name, original.triangles.size(), lod.triangles.size(), measure_mip_cleanliness(baked.texel_charts), {}, {},
          {}};
      for (const BakedMap& map : baked.maps)
        map_rows.push_back({name, map.name, make_engine_texture(map, baked.texel_charts)});

      const BakedMap& normal_map = baked.maps[0];
      const std::vector<BakedMap> unquantized = build_mip_chain(normal_map, MapEncoding::normal_vector);
      const std::vector<BakedMap> renormalized = quantized(unquantized);
      const std::vector<BakedMap> box =
          quantized(build_mip_chain(normal_map, MapEncoding::normal_vector, MipFilter::box));
      const std::vector<std::vector<uint8_t>> coverage = coverage_chain(baked.texel_charts);
      row.lengths = measure_lengths(unquantized, box, coverage);
      const std::vector<BakedMap> renormalized_bc5 =
          decode_dds(compress_mip_chain(renormalized, BlockFormat::bc5, coverage).dds, "renormalized");
      const std::vector<BakedMap> box_bc5 = decode_dds(compress_mip_chain(box, BlockFormat::bc5, coverage).dds, "box");
      auto chain_variant = [&](const std::string& name, const std::vector<BakedMap>* chain, bool mips,
                               bool normalize = true) {
        return Variant{name, [&lod, chain, mips, normalize](const SurfacePoint& s, const Vec2f& uv, float level) {
                         return shade_tangent(lod, s, sample_chain(*chain, uv, mips ? level : 0.0f), normalize);
                       }};
      };
      std::vector<Variant> variants = {
          {variant_names[0], [&lod](const SurfacePoint& s, const Vec2f&,
                                    float) { return interpolate(lod, lod.normals, s).normalized(); }},
          chain_variant(variant_names[1], &renormalized, false),
          chain_variant(variant_names[2], &renormalized, true),
          chain_variant(variant_names[3], &box, true),
          chain_variant(variant_names[4], &renormalized_bc5, true),
          chain_variant(variant_names[5], &box_bc5, true),
          chain_variant(variant_names[6], &box, true, false)};
      const SurfaceQuery original_query(original), lod_query(lod);
      const float match = 0.5f * float(baked.stats.max_distance);
      // The far view: the resolution at which the pixels sample about level 2.5 on average. Each
      // halving of the resolution adds one level where pixels span more than a texel; the ones
      // that span less count as level 0, so the estimate is refined a few times.
      const Render probe = render(original, original_query, lod, lod_query, size, {variants[0]}, 256, match);
      int far = 256;
      double level = probe.mean_level;
      for (int step = 0; step < 4 && std::fabs(level - 2.5) > 0.1; ++step) {
        far = std::clamp(static_cast<int>(std::lround(far * std::exp2(level - 2.5))), 16, 4096);
        level = render(original, original_query, lod, lod_query, size, {variants[0]}, far, match).mean_level;
      }
      const int near =
          std::clamp(static_cast<int>(std::lround(256 * std::exp2(probe.mean_level))), 16, quick ? 512 : 1024);
      row.far_view = render(original, original_query, lod, lod_query, size, variants, far, match);
      row.near_view = render(original, original_query, lod, lod_query, size, variants, near, match);
      model_rows.push_back(std::move(row));
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  std::string md = "# Engine-ready textures: mip chains and block compression\n\n";
  md += fmt::format(
      "Generated by `bench_textures` (benchmarks/bench_textures.cpp) on {}, {} ({} hardware threads; 1-minute "
      "load average at the end {}; {:.0f} s in all).\n\n",
      bench::today(), bench::cpu_model(), std::thread::hardware_concurrency(), bench::load_average(), seconds);
  md += fmt::format(
      "Each laser scan is simplified to 10% and to 1% by meshlod (the coral to 10%: its UV seams hold the LOD at "
      "about 23k triangles whatever the target), given the chart atlas (`meshlod build`'s default for an LOD "
      "without UVs, boxes on a grid of 4×4-texel blocks) and baked at {}² (tangent-space normals; colour when the "
      "scan has it). Chains go down to 1×1; DDS files are written by NVIDIA Texture Tools 2.0.8 (production "
      "quality; BC1 at its fastest, the only BC1 mode that is reproducible) and decoded by OpenImageIO.\n\n",
      size);
  md +=
      "## Compression error per mip level\n\nOver the texels the bake covered (a level's texel counts when any "
      "texel under it was covered). Normal maps: angle between the decoded BC5 normal (Z rebuilt from X and Y) "
      "and the uncompressed level's, mean / p99, degrees. Colour: PSNR of the 8-bit RGB, dB. Target for BC5: "
      "mean < 2°, p99 < 6°.\n\n";
  md += "| model | map | format | size vs RGBA8 (mips included) | 1024 | 512 | 256 | 128 | 64 | 32 | verdict |\n";
  md += "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const MapRow& r : map_rows) {
    const CompressedTexture& c = r.texture.compressed;
    const double ratio_to_rgba8 = double(c.rgba8_bytes) / c.dds.size();
    const bool bc5 = c.format == BlockFormat::bc5;
    const double size_target = c.format == BlockFormat::bc1 ? 8 : 4;
    std::string cells;
    bool within = true;
    for (size_t l = 0; l < 6 && l < r.texture.errors.size(); ++l) {
      const LevelError& e = r.texture.errors[l];
      cells += bc5 ? fmt::format("| {:.2f} / {:.2f} ", e.mean_angle_degrees, e.p99_angle_degrees)
                   : fmt::format("| {:.1f} dB ", e.psnr_db);
      if (bc5) within = within && e.mean_angle_degrees < 2 && e.p99_angle_degrees < 6;
    }
    // The 128-byte header and the whole blocks that 2×2 and 1×1 levels take keep the ratio a
    // hair under the texel ratio; the verdict allows 0.1%.
    const bool small_enough = ratio_to_rgba8 >= 0.999 * size_target;
    md += fmt::format("| {} | {} | {} | {:.3f}× ({} of {} bytes) {}{}| {} |\n", r.model, r.map,
                      block_format_name(c.format), ratio_to_rgba8, c.dds.size(), c.rgba8_bytes, cells,
                      std::string(6 - std::min<size_t>(6, r.texture.errors.size()), ' '),
                      (bc5 ? (within ? "angles pass" : "angles **FAIL**") : std::string("PSNR only")) +
                          (small_enough ? ", size pass" : ", size **FAIL**"));
  }
  md +=
      "\n## Clean mip levels\n\nThe share of covered texels whose bilinear lookup at each level reads only "
      "texels of their own chart (covered, or gutter dilated from that chart alone). The chart atlas pads every "
      "chart by 8 texels (4, then 2, when the charts do not fit otherwise: the coral's 22k-triangle LOD needs "
      "that) and the bake grows each chart 16 texels into the gutter. The deepest level with a share of 1 is "
      "the clean size the build report gives.\n\n";
  md += "| model | LOD tris | level 0 | 1 | 2 | 3 | 4 | 5 | clean down to |\n|---|---:|---|---|---|---|---|---|---|\n";
  for (const ModelRow& r : model_rows) {
    std::string cells;
    for (size_t l = 0; l < 6; ++l) cells += fmt::format("| {:.4f} ", r.clean.clean_share[l]);
    const int level = r.clean.deepest_clean_level;
    md += fmt::format("| {} | {} {}| {} |\n", r.model, r.lod_triangles, cells,
                      level >= 0 ? fmt::format("level {} ({}²)", level, size >> level) : std::string("none"));
  }
  md +=
      "\n## Unit length\n\nPer level, over the covered texels: the renormalized chain's largest |length − 1| "
      "before compression and 8-bit quantization (target: within 1%), and the plain box chain's mean and smallest "
      "length, which is what a shader that does not normalize would light with.\n\n";
  md += "| model | chain | 1024 | 512 | 256 | 128 | 64 | 32 | verdict |\n|---|---|---|---|---|---|---|---|---|\n";
  for (const ModelRow& r : model_rows) {
    std::string renormalized_cells, box_cells;
    bool unit = true;
    for (size_t l = 0; l < 6 && l < r.lengths.renormalized_worst.size(); ++l) {
      renormalized_cells += fmt::format("| {:.5f} ", r.lengths.renormalized_worst[l]);
      box_cells += fmt::format("| {:.3f} / {:.3f} ", r.lengths.box_mean[l], r.lengths.box_min[l]);
    }
    for (double worst : r.lengths.renormalized_worst) unit = unit && worst <= 0.01;
    md += fmt::format("| {} | renormalized, largest deviation {}| {} (all {} levels) |\n", r.model, renormalized_cells,
                      unit ? "pass" : "**FAIL**", r.lengths.renormalized_worst.size());
    md += fmt::format("| {} | box, mean / smallest length {}| |\n", r.model, box_cells);
  }
  md +=
      "\n## Appearance at a distance\n\nAngle between each variant's shading normal and the original's normal "
      "filtered by a tent of radius one pixel (4×4 rays: the anti-aliased image), degrees, mean / p95, over the "
      "pixels of 6 axis views where the LOD's hit lies within the Hausdorff distance of the original's. *Far*: "
      "the resolution at which the pixels sample mip level 2 to 3 (mean level given; trilinear, the level from "
      "each pixel's UV footprint). *Near*: the resolution at which they sample about level 0. Every variant is "
      "shaded as glTF asks, n = normalize(TBN (2t − 1)); BC5 rebuilds Z from the decoded X and Y. Targets, at the "
      "far view: the renormalized chain no worse than the full-resolution map (level 0 only) sampled at that same "
      "distance, and visibly better than the plain box chain (here: at least 0.1° lower mean, uncompressed or "
      "BC5). The near row shows what the same metric gives up close.\n\n";
  const size_t angle_variants = 6;  // the last variant differs from the box chain in length only
  md += "| model | view | pixels | mean level |";
  for (size_t v = 0; v < angle_variants; ++v) md += " " + variant_names[v] + " |";
  md += " verdict |\n|---|---|---:|---:|---|---|---|---|---|---|---|\n";
  for (const ModelRow& r : model_rows) {
    for (const Render* view : {&r.near_view, &r.far_view}) {
      const bool far = view == &r.far_view;
      std::string cells;
      for (size_t v = 0; v < angle_variants; ++v)
        cells += fmt::format(" {:.2f} / {:.2f} |", view->variants[v].mean, view->variants[v].p95);
      std::string verdict = "";
      if (far) {
        const AngleStats &full = view->variants[1], &renorm = view->variants[2], &box = view->variants[3],
                         &renorm_bc5 = view->variants[4], &box_bc5 = view->variants[5];
        const double gain = box.mean - renorm.mean, gain_bc5 = box_bc5.mean - renorm_bc5.mean;
        verdict =
            fmt::format("no worse than level 0: {} (BC5: {:+.2f}°); box − renormalized: {:+.2f}°, BC5 {:+.2f}°: {}",
                        renorm.mean <= full.mean ? "pass" : "**FAIL**", renorm_bc5.mean - full.mean, gain, gain_bc5,
                        std::max(gain, gain_bc5) >= 0.1 ? "visibly better" : "**not visibly better**");
      }
      md += fmt::format("| {} | {} ({}²) | {} | {:.2f} |{} {} |\n", r.model, far ? "far" : "near", view->resolution,
                        view->variants[1].pixels, view->mean_level, cells, verdict);
    }
  }
  md +=
      "\n### Lambert shading at the far view\n\nThe same pixels lit by one directional light (from behind the "
      "viewer's left shoulder): max(0, n · l) against the anti-aliased original's, which averages max(0, n · l) "
      "over the same tent of 4×4 rays. Mean |difference| and mean signed difference (negative: darker than the "
      "original), in units of full light. The last column lights with the box chain's filtered vector as it "
      "comes, without normalizing: the darkening the plain chain is known for.\n\n";
  md +=
      "| model | level 0 only | renormalized chain | box chain | renormalized chain, BC5 | box chain, shader does "
      "not normalize | verdict |\n|---|---|---|---|---|---|---|\n";
  for (const ModelRow& r : model_rows) {
    std::string cells;
    for (size_t v : {1, 2, 3, 4, 6})
      cells +=
          fmt::format(" {:.4f} / {:+.4f} |", r.far_view.lambert[v].mean_absolute, r.far_view.lambert[v].mean_signed);
    // The darkening counts when the unnormalized box chain's bias exceeds the renormalized
    // chain's by half a percent of full light.
    const double box_bias = std::fabs(r.far_view.lambert[6].mean_signed),
                 renormalized_bias = std::fabs(r.far_view.lambert[2].mean_signed);
    md += fmt::format("| {} |{} {} |\n", r.model, cells,
                      box_bias > renormalized_bias + 0.005 ? "renormalized removes the box chain's darkening"
                                                           : "no darkening to remove");
  }
  double shortest_mean = 1;  // the box chain's smallest mean length at levels 2 and 3
  for (const ModelRow& r : model_rows)
    for (size_t l = 2; l < 4 && l < r.lengths.box_mean.size(); ++l)
      shortest_mean = std::min(shortest_mean, r.lengths.box_mean[l]);
  md += fmt::format(
      "\nWhy the two chains shade alike in direction: a shader that normalizes sees only where the filtered "
      "vector points, and the plain average of unit vectors points where their renormalized average does (they "
      "differ only in how bilinear and trilinear weights mix vectors of different lengths). BC5 is where a short "
      "vector could bend: Z rebuilt as sqrt(1 − x² − y²) from a vector of length L tilted by θ gives a tilt of "
      "asin(L sin θ), and with the mean lengths of the table above ({:.2f} or more at levels 2 and 3) that stays "
      "far under a degree. What the plain chain does change is brightness in a shader that lights with the "
      "filtered vector as it comes: it darkens where normals vary (the signed column), while its mean "
      "|difference| is no larger, so pixel by pixel neither chain is closer to the original.\n",
      shortest_mean);
  std::ofstream(report_path) << md;
  fmt::print("{}", md);
  return 0;
}
