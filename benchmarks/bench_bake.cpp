// Baking against MeshLab: does the baked LOD look like the original, and how fast is the bake?
//
// For each scan and ratio: the LOD comes from meshlod's simplifier; MeshLab ("Parametrization:
// Trivial Per-Triangle" + "Transfer: Vertex Attributes to Texture", object-space normals, run
// by meshlabserver under xvfb) and meshlod bake that same LOD at the same texture size in the
// same run. An Embree ray caster renders the original and every LOD from the 6 axis directions
// and compares per pixel the shading normal of each LOD variant with the original's:
//   unbaked          the LOD's interpolated vertex normals;
//   meshlab          MeshLab's object-space map (8-bit) through its UVs;
//   meshlod object   meshlod's object-space map (8-bit PNG, read back) through its atlas;
//   meshlod tangent  meshlod's tangent-space map (8-bit PNG), decoded in the LOD's MikkTSpace
//                    frame as a glTF renderer does (b = w cross(n, t) per pixel).
// Both sides use area-weighted vertex normals of the original, as MeshLab computes them.
// The speed row bakes the largest scan onto its 1% LOD at 2048^2 with 2x2 samples.
//
// Usage: bench_bake REPORT.md [--quick]   (skips with exit 0 when ../shared/data is absent)
#include "angle_stats.h"
#include "machine_info.h"
#include "meshlod/closest_point.h"
#include "meshlod/io.h"
#include "meshlod/simplify.h"
#include "meshlod/transfer.h"

#include <fmt/format.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <thread>

namespace {

using namespace meshlod;
namespace fs = std::filesystem;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

using bench::angle_degrees;
using bench::AngleStats;
using bench::interpolate;
using bench::summarize;

// How an LOD variant shades a surface point.
struct Shaded {
  std::string name;
  const Mesh* mesh;
  std::function<Vec3f(const SurfacePoint&)> normal;
};

Vec3f decode(const Vec4f& texel) {
  return 2 * texel.head<3>().array() - 1;
}

// Renders 6 axis views of `resolution`^2 orthographic pixels; per variant, the angle between
// its shading normal and the original's at every pixel where both surfaces are hit. Pixels
// where the LOD's hit lies farther than `match_distance` from the original's (a silhouette that
// moved, a part hidden by a different occluder) compare two different places of the object,
// which no map can fix: they count in `all`, not in `matched`.
struct RenderStats {
  std::vector<AngleStats> all, matched;
};

RenderStats render_compare(const Mesh& original, const std::vector<Shaded>& variants, int resolution,
                           float match_distance) {
  const SurfaceQuery original_query(original);
  std::vector<std::unique_ptr<SurfaceQuery>> queries;
  for (const Shaded& v : variants) queries.push_back(std::make_unique<SurfaceQuery>(*v.mesh));
  const BoundingBox box = bounding_box(original);
  const Vec3f center = 0.5f * (box.min + box.max);
  const float extent = box.diagonal();
  const size_t count = variants.size();
  std::vector<std::vector<float>> all(count), matched(count);
  for (int view = 0; view < 6; ++view) {
    const int axis = view / 2;
    const float sign = view % 2 ? -1.0f : 1.0f;
    Vec3f direction = Vec3f::Zero();
    direction[axis] = sign;  // looking along it
    const Vec3f right = Vec3f::Unit((axis + 1) % 3), up = Vec3f::Unit((axis + 2) % 3);
    // Per row and variant, so that the threads never share a vector.
    std::vector<std::vector<float>> row_all(size_t(resolution) * count), row_matched(size_t(resolution) * count);
    tbb::parallel_for(0, resolution, [&](int y) {
      for (int x = 0; x < resolution; ++x) {
        const Vec3f origin = center - direction * extent + right * ((x + 0.5f) / resolution - 0.5f) * extent +
                             up * ((y + 0.5f) / resolution - 0.5f) * extent;
        const SurfacePoint o = original_query.raycast(origin, direction, 0, 2 * extent);
        if (!o.valid()) continue;
        const Vec3f reference = interpolate(original, original.normals, o).normalized();
        for (size_t v = 0; v < count; ++v) {
          const SurfacePoint l = queries[v]->raycast(origin, direction, 0, 2 * extent);
          if (!l.valid()) continue;
          const float angle = angle_degrees(variants[v].normal(l), reference);
          row_all[y * count + v].push_back(angle);
          if ((l.point - o.point).norm() <= match_distance) row_matched[y * count + v].push_back(angle);
        }
      }
    });
    for (size_t i = 0; i < row_all.size(); ++i) {
      all[i % count].insert(all[i % count].end(), row_all[i].begin(), row_all[i].end());
      matched[i % count].insert(matched[i % count].end(), row_matched[i].begin(), row_matched[i].end());
    }
  }
  RenderStats result;
  for (auto& a : all) result.all.push_back(summarize(std::move(a)));
  for (auto& a : matched) result.matched.push_back(summarize(std::move(a)));
  return result;
}

// MeshLab's bake of `lod_path` from `original_path`; returns its mesh (with its per-triangle
// UVs) and the seconds of the whole meshlabserver run, or nothing when it failed.
struct MeshlabBake {
  Mesh lod;
  BakedMap normal_map;
  double seconds = 0;
};

std::optional<MeshlabBake> run_meshlab(const std::string& original_path, const std::string& lod_path,
                                       const std::string& dir, int size, double max_distance, bool transfer) {
  const std::string script = dir + (transfer ? "/bake.mlx" : "/param.mlx");
  std::ofstream mlx(script);
  // meshlabserver 2020.09 drops a parameter whose description or range attributes are missing.
  mlx << "<!DOCTYPE FilterScript>\n<FilterScript>\n"
      << " <filter name=\"Parametrization: Trivial Per-Triangle\">\n"
      << "  <Param name=\"sidedim\" value=\"0\" type=\"RichInt\" description=\"Quads per line\"/>\n"
      << "  <Param name=\"textdim\" value=\"" << size
      << "\" type=\"RichInt\" description=\"Texture Dimension (px)\"/>\n"
      << "  <Param name=\"border\" value=\"2\" type=\"RichInt\" description=\"Inter-Triangle border (px)\"/>\n"
      << "  <Param name=\"method\" value=\"0\" type=\"RichEnum\" description=\"Method\" enum_val0=\"Basic\" "
         "enum_val1=\"Space-optimizing\" enum_cardinality=\"2\"/>\n"
      << " </filter>\n";
  if (transfer)
    mlx << " <filter name=\"Transfer: Vertex Attributes to Texture (1 or 2 meshes)\">\n"
        << "  <Param name=\"sourceMesh\" value=\"0\" type=\"RichMesh\" description=\"Source Mesh\"/>\n"
        << "  <Param name=\"targetMesh\" value=\"1\" type=\"RichMesh\" description=\"Target Mesh\"/>\n"
        << "  <Param name=\"AttributeEnum\" value=\"1\" type=\"RichEnum\" description=\"Color Data Source\" "
           "enum_val0=\"Vertex Color\" enum_val1=\"Vertex Normal\" enum_val2=\"Vertex Quality\" "
           "enum_val3=\"Texture Color\" enum_cardinality=\"4\"/>\n"
        << "  <Param name=\"upperBound\" value=\"" << max_distance << "\" type=\"RichAbsPerc\" "
        << "description=\"Max Dist Search\" min=\"0\" max=\"" << 100 * max_distance << "\"/>\n"
        << "  <Param name=\"textName\" value=\"meshlab_normal.png\" type=\"RichString\" description=\"Texture "
           "file\"/>\n"
        << "  <Param name=\"textW\" value=\"" << size << "\" type=\"RichInt\" description=\"Texture width (px)\"/>\n"
        << "  <Param name=\"textH\" value=\"" << size << "\" type=\"RichInt\" description=\"Texture height (px)\"/>\n"
        << "  <Param name=\"overwrite\" value=\"false\" type=\"RichBool\" description=\"Overwrite Target Mesh "
           "Texture\"/>\n"
        << "  <Param name=\"assign\" value=\"true\" type=\"RichBool\" description=\"Assign Texture\"/>\n"
        << "  <Param name=\"pullpush\" value=\"true\" type=\"RichBool\" description=\"Fill texture\"/>\n"
        << " </filter>\n";
  mlx << "</FilterScript>\n";
  mlx.close();
  const std::string out = dir + "/meshlab_lod.obj";
  fs::remove(dir + "/meshlab_normal.png");
  const std::string command =
      fmt::format("cd {} && xvfb-run -a meshlabserver -i {} {} -o {} -m wt -s {} > {}/meshlab.log 2>&1", dir,
                  original_path, lod_path, out, script, dir);
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(command.c_str());
  MeshlabBake result;
  result.seconds = seconds_since(start);
  if (status != 0 || !fs::exists(out)) return std::nullopt;
  if (!transfer) return result;
  if (!fs::exists(dir + "/meshlab_normal.png")) return std::nullopt;
  LoadOptions load;
  load.check_textures = false;
  result.lod = load_mesh(out, load);
  if (!result.lod.has_uvs(0)) return std::nullopt;
  result.normal_map = read_map(dir + "/meshlab_normal.png");
  return result;
}

struct Row {
  std::string model;
  double ratio;
  size_t lod_triangles;
  int size;
  // Per variant: unbaked, MeshLab, meshlod triangles object / tangent, charts object / tangent.
  RenderStats stats;
  double meshlab_seconds = 0;
  BakeStats bake_stats;
};

// Bakes `lod` the meshlod way in one normal space; the map goes through an 8-bit PNG.
BakedMap meshlod_map(const Mesh& original, const Mesh& lod, int size, NormalSpace space, const std::string& path,
                     BakeStats* stats) {
  BakeOptions options;
  options.size = size;
  options.bake_color = false;
  options.normal_space = space;
  const BakeResult result = bake(original, lod, options);
  if (stats) *stats = result.stats;
  write_map(result.maps[0], path, ImageBits::uint8);
  return read_map(path);
}

// meshlod's bake of one LOD in one atlas, in both normal spaces, kept for the renderer.
struct MeshlodBake {
  std::string atlas;
  Mesh lod;
  BakedMap object_map, tangent_map;
  BakeStats stats;
};

std::unique_ptr<MeshlodBake> bake_meshlod(const Mesh& original, const Mesh& lod, int size, const std::string& atlas,
                                          const std::string& dir) {
  auto result = std::make_unique<MeshlodBake>();
  result->atlas = atlas;
  result->lod = lod;
  if (atlas == "charts")
    pack_charts(result->lod, size);
  else
    pack_triangles(result->lod, size);
  compute_tangents(result->lod);
  result->tangent_map = meshlod_map(original, result->lod, size, NormalSpace::tangent,
                                    dir + "/" + atlas + "_tangent.png", &result->stats);
  result->object_map =
      meshlod_map(original, result->lod, size, NormalSpace::object, dir + "/" + atlas + "_object.png", nullptr);
  return result;
}

Row compare_on(const std::string& model, const Mesh& original, const std::string& original_path, double ratio, int size,
               int resolution, const std::string& dir) {
  Row row{model, ratio, 0, size, {}, 0, 0, {}};
  SimplifyOptions simplify_options;
  simplify_options.target_triangles = static_cast<size_t>(std::llround(ratio * original.triangles.size()));
  Mesh lod = simplify(original, simplify_options).mesh;
  lod.normals.clear();
  lod.uvs = {};
  lod.colors.clear();
  lod.materials.clear();
  lod.triangle_material.clear();
  row.lod_triangles = lod.triangles.size();
  const std::string lod_path = dir + "/lod.ply";
  save_mesh(lod, lod_path);
  compute_smooth_normals(lod);

  std::vector<std::unique_ptr<MeshlodBake>> bakes;
  bakes.push_back(bake_meshlod(original, lod, size, "triangles", dir));
  bakes.push_back(bake_meshlod(original, lod, size, "charts", dir));
  row.bake_stats = bakes[0]->stats;

  const double meshlab_reach = std::max(0.02 * bounding_box(original).diagonal(), row.bake_stats.max_distance);
  auto meshlab = run_meshlab(original_path, lod_path, dir, size, meshlab_reach, true);
  if (meshlab && meshlab->lod.triangles.size() != lod.triangles.size()) {
    fmt::print("bench_bake: MeshLab's output has {} triangles, not the LOD's {}: ignored\n",
               meshlab->lod.triangles.size(), lod.triangles.size());
    meshlab.reset();
  }
  if (meshlab) row.meshlab_seconds = meshlab->seconds;

  std::vector<Shaded> variants;
  variants.push_back({"unbaked", &lod, [&](const SurfacePoint& s) { return interpolate(lod, lod.normals, s); }});
  if (meshlab)
    variants.push_back({"meshlab", &meshlab->lod, [&](const SurfacePoint& s) {
                          return decode(
                              sample_map(meshlab->normal_map, interpolate(meshlab->lod, meshlab->lod.uvs[0], s)));
                        }});
  for (const auto& bake : bakes) {
    const MeshlodBake& m = *bake;
    variants.push_back({m.atlas + " object", &m.lod, [&m](const SurfacePoint& s) {
                          return decode(sample_map(m.object_map, interpolate(m.lod, m.lod.uvs[0], s)));
                        }});
    variants.push_back({m.atlas + " tangent", &m.lod, [&m](const SurfacePoint& s) {
                          const Vec3f x = decode(sample_map(m.tangent_map, interpolate(m.lod, m.lod.uvs[0], s)));
                          const Vec3f n = interpolate(m.lod, m.lod.normals, s).normalized();
                          const Vec4f t4 = interpolate(m.lod, m.lod.tangents, s);
                          const Vec3f t = t4.head<3>().normalized();
                          const Vec3f b = (t4.w() < 0 ? -1.0f : 1.0f) * n.cross(t);
                          return Vec3f(x.x() * t + x.y() * b + x.z() * n);
                        }});
  }
  // Half the bake's reach is the Hausdorff distance: two hits of one pixel farther apart than
  // that show different places.
  RenderStats stats = render_compare(original, variants, resolution, 0.5f * float(row.bake_stats.max_distance));
  if (!meshlab) {
    stats.all.insert(stats.all.begin() + 1, AngleStats{});
    stats.matched.insert(stats.matched.begin() + 1, AngleStats{});
  }
  row.stats = stats;
  return row;
}

std::string verdict(bool ok) {
  return ok ? "pass" : "**FAIL**";
}

// Seconds of meshlod's whole preparation and bake of the LOD in `lod_path` (smooth normals,
// per-triangle atlas, tangents, reach estimate, tangent-space normal map) with `threads`.
struct Timing {
  double seconds = 0;
  size_t samples = 0;
};

Timing time_meshlod(const Mesh& original, const std::string& lod_path, int size, int supersample, int threads) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  Mesh lod = load_mesh(lod_path);
  const auto start = std::chrono::steady_clock::now();
  compute_smooth_normals(lod);
  pack_triangles(lod, size);
  compute_tangents(lod);
  BakeOptions options;
  options.size = size;
  options.supersample = supersample;
  options.bake_color = false;
  const BakeResult result = bake(original, lod, options);
  return {seconds_since(start), result.stats.samples};
}

}  // namespace

int main(int argc, char** argv) {
  const std::string report_path = argc > 1 ? argv[1] : "benchmarks/results/bake.md";
  const bool quick = argc > 2 && std::string(argv[2]) == "--quick";
  const std::string data = MESHLOD_SHARED_DATA_DIR;
  if (!fs::exists(data)) {
    fmt::print("bench_bake: {} not found: skipped\n", data);
    return 0;
  }
  if (std::system("command -v meshlabserver > /dev/null && command -v xvfb-run > /dev/null") != 0)
    fmt::print(
        "bench_bake: meshlabserver or xvfb-run missing (scripts/install-deps.sh --bench): MeshLab columns empty\n");
  const std::string dir = (fs::temp_directory_path() / fmt::format("meshlod-bench-bake-{}", getpid())).string();
  fs::create_directories(dir);

  struct Model {
    std::string name, path;
  };
  std::vector<Model> models = {{"bunny", data + "/stanford_bunny/bun_zipper.ply"},
                               {"armadillo", data + "/stanford_armadillo_libigl/armadillo.obj"}};
  const int size = 1024, resolution = quick ? 256 : 512;
  std::vector<Row> rows;
  for (const Model& model : models) {
    LoadOptions load;
    load.drop_degenerate = true;
    Mesh original = load_mesh(model.path, load);
    compute_smooth_normals(original);
    // MeshLab reads the same welded, normal-less surface.
    Mesh plain = original;
    plain.normals.clear();
    const std::string original_path = dir + "/" + model.name + ".ply";
    save_mesh(plain, original_path);
    for (double ratio : {0.1, 0.01}) {
      fmt::print("bench_bake: {} at {}\n", model.name, ratio);
      rows.push_back(compare_on(model.name, original, original_path, ratio, size, resolution, dir));
    }
  }

  // Speed: the largest scan onto its 1% LOD, 2048^2, 2x2 samples, every core.
  const std::string dragon_path = data + "/stanford_dragon/dragon_vrip.ply";
  LoadOptions load;
  load.drop_degenerate = true;
  Mesh dragon = load_mesh(dragon_path, load);
  compute_smooth_normals(dragon);
  Mesh dragon_plain = dragon;
  dragon_plain.normals.clear();
  save_mesh(dragon_plain, dir + "/dragon.ply");
  fmt::print("bench_bake: dragon at 0.01, 2048^2\n");
  const Row dragon_row = compare_on("dragon", dragon, dir + "/dragon.ply", 0.01, 2048, resolution, dir);
  const auto meshlab_param_only = run_meshlab(dir + "/dragon.ply", dir + "/lod.ply", dir, 2048, 0.01, false);
  const double meshlab_overhead = meshlab_param_only ? meshlab_param_only->seconds : 0;
  const int cores = static_cast<int>(std::thread::hardware_concurrency());
  const Timing all_cores = time_meshlod(dragon, dir + "/lod.ply", 2048, 2, cores);
  const Timing one_sample = time_meshlod(dragon, dir + "/lod.ply", 2048, 1, cores);
  const Timing one_thread = time_meshlod(dragon, dir + "/lod.ply", 2048, 2, 1);

  std::string md = "# Baking: meshlod against MeshLab\n\n";
  md += fmt::format(
      "Generated by `bench_bake` (benchmarks/bench_bake.cpp) on {}, {} ({} hardware threads; "
      "1-minute load average at the end {}).\n\n",
      bench::today(), bench::cpu_model(), std::thread::hardware_concurrency(), bench::load_average());
  md +=
      "Each LOD is meshlod's simplification of the scan; MeshLab 2020.09 (`meshlabserver`: Trivial Per-Triangle "
      "parametrization + Transfer: Vertex Attributes to Texture, vertex normals, pull-push fill) and meshlod "
      "bake that same LOD at the same size into 8-bit maps. Errors: angle in degrees between each LOD's "
      "shading normal and the original's, over every pixel of 6 axis views (" +
      std::to_string(resolution) +
      "² each) where both are hit, as mean / p95, with the ratio to MeshLab's. meshlod bakes twice: into the "
      "same kind of per-triangle atlas as MeshLab (`--atlas triangles`) and into its chart atlas (`--atlas "
      "charts`, the default for an LOD without UVs), each in object and tangent space. Target: meshlod's mean "
      "and p95 at most 0.7× MeshLab's, in object and in tangent space.\n\n";
  std::vector<Row> all = rows;
  all.push_back(dragon_row);
  // One cell per variant: mean / p95, and its ratio to MeshLab's.
  auto add_table = [&](const char* title, bool matched) {
    md += fmt::format("## {}\n\n", title);
    md +=
        "| model | ratio | LOD tris | size | pixels | unbaked | MeshLab | triangles object | triangles tangent | "
        "charts object | charts tangent | verdict (triangles, charts) |\n";
    md += "|---|---:|---:|---:|---:|---|---|---|---|---|---|---|\n";
    for (const Row& r : all) {
      const std::vector<AngleStats>& s = matched ? r.stats.matched : r.stats.all;
      const AngleStats& ml = s[1];
      const bool have_meshlab = ml.pixels > 0;
      auto cell = [&](const AngleStats& a) {
        std::string text = fmt::format("{:.2f} / {:.2f}", a.mean, a.p95);
        if (have_meshlab) text += fmt::format(" ({:.2f}× / {:.2f}×)", a.mean / ml.mean, a.p95 / ml.p95);
        return text;
      };
      auto within = [&](const AngleStats& a) { return a.mean <= 0.7 * ml.mean && a.p95 <= 0.7 * ml.p95; };
      const std::string verdicts =
          have_meshlab ? verdict(within(s[2]) && within(s[3])) + ", " + verdict(within(s[4]) && within(s[5]))
                       : "no peer";
      md += fmt::format("| {} | {} | {} | {} | {} | {:.2f} / {:.2f} | {} | {} | {} | {} | {} | {} |\n", r.model,
                        r.ratio, r.lod_triangles, r.size, s[2].pixels, s[0].mean, s[0].p95,
                        have_meshlab ? fmt::format("{:.2f} / {:.2f}", ml.mean, ml.p95) : "failed", cell(s[2]),
                        cell(s[3]), cell(s[4]), cell(s[5]), verdicts);
    }
    md += "\n";
  };
  add_table("Every pixel where both surfaces are hit", false);
  add_table("Matched pixels: the LOD's hit within the Hausdorff distance of the original's", true);
  md +=
      "## Correspondence\n\n| model | ratio | samples | ray hits | closest-point fallbacks | misses | reach (model "
      "units) |\n"
      "|---|---:|---:|---:|---:|---:|---:|\n";
  for (const Row& r : all) {
    const double n = std::max<double>(1, r.bake_stats.samples);
    md += fmt::format("| {} | {} | {} | {:.2f}% | {:.2f}% | {:.3f}% | {:.4g} |\n", r.model, r.ratio,
                      r.bake_stats.samples, 100 * r.bake_stats.ray_hits / n, 100 * r.bake_stats.fallbacks / n,
                      100 * r.bake_stats.misses / n, r.bake_stats.max_distance);
  }
  const double meshlab_net = dragon_row.meshlab_seconds - meshlab_overhead;
  const double speedup = meshlab_net / all_cores.seconds;
  md += fmt::format(
      "\n## Speed\n\nThe dragon ({} triangles) onto its 1% LOD ({} triangles), 2048², tangent-space normal map "
      "(the dragon has no colour to bake). meshlod's times cover smooth normals, the per-triangle atlas, tangents, "
      "the reach estimate and the bake, in process; MeshLab's transfer time is its whole meshlabserver run minus "
      "the same run with the parametrization alone (load, parametrize, save: {:.2f} s). MeshLab takes one "
      "closest-point sample per texel, single-threaded.\n\n"
      "| run | seconds | samples | samples/s |\n|---|---:|---:|---:|\n"
      "| MeshLab transfer filter (net; whole run {:.2f} s) | {:.2f} | {} | {:.3g} |\n"
      "| meshlod 2×2, {} threads | {:.2f} | {} | {:.3g} |\n"
      "| meshlod 2×2, 1 thread | {:.2f} | {} | {:.3g} |\n"
      "| meshlod 1×1, {} threads | {:.2f} | {} | {:.3g} |\n\n"
      "Speed-up at 2×2 on every core: {:.1f}× (target ≥ 5×): {}. At MeshLab's one sample per texel: {:.1f}×.\n",
      dragon.triangles.size(), dragon_row.lod_triangles, meshlab_overhead, dragon_row.meshlab_seconds, meshlab_net,
      size_t(2048) * 2048, size_t(2048) * 2048 / std::max(1e-9, meshlab_net), cores, all_cores.seconds,
      all_cores.samples, all_cores.samples / all_cores.seconds, one_thread.seconds, one_thread.samples,
      one_thread.samples / one_thread.seconds, cores, one_sample.seconds, one_sample.samples,
      one_sample.samples / one_sample.seconds, speedup, verdict(speedup >= 5), meshlab_net / one_sample.seconds);
  std::ofstream(report_path) << md;
  fmt::print("{}", md);
  fs::remove_all(dir);
  return 0;
}
