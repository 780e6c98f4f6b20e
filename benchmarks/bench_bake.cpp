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
// Two diagnostics evaluate each pixel's correspondence directly (no map), by MeshLab's rule and
// by meshlod's. The speed row bakes the largest scan onto its 1% LOD at 2048^2 with 2x2 samples.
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

#include <sys/resource.h>
#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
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

// CPU seconds of this process (all its threads) and of its finished children (meshlabserver):
// unlike wall seconds, these do not grow when other jobs share the machine's cores.
double process_cpu_seconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

double children_cpu_seconds() {
  rusage usage;
  getrusage(RUSAGE_CHILDREN, &usage);
  return usage.ru_utime.tv_sec + usage.ru_stime.tv_sec + 1e-6 * (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

// How an LOD variant shades a surface point.
struct Shaded {
  std::string name;
  const Mesh* mesh;
  std::function<Vec3f(const SurfacePoint&)> normal;
  bool point_sampled_only = false;  // too slow for 4x4 rays per pixel: no supersampled entry
};

Vec3f decode(const Vec4f& texel) {
  return 2 * texel.head<3>().array() - 1;
}

// Renders 6 axis views of `resolution`^2 orthographic pixels; per variant, the angle between
// its shading normal and the original's at every pixel where both surfaces are hit. Pixels
// where the LOD's hit lies farther than `match_distance` from the original's (a silhouette that
// moved, a part hidden by a different occluder) compare two different places of the object,
// which no map can fix: they count in `all`, not in `matched`.
// `antialiased`: each pixel as a renderer with supersampling shows it, the mean of the unit
// shading normals of k x k rays spread over the pixel, for the original and for the variant,
// at every pixel that all rays of both hit (silhouette pixels, partly covered, are left out).
struct RenderStats {
  std::vector<AngleStats> all, matched, antialiased;
};

RenderStats render_compare(const Mesh& original, const std::vector<Shaded>& variants, int resolution,
                           float match_distance, int k) {
  const SurfaceQuery original_query(original);
  std::vector<std::unique_ptr<SurfaceQuery>> queries;
  for (const Shaded& v : variants) queries.push_back(std::make_unique<SurfaceQuery>(*v.mesh));
  const BoundingBox box = bounding_box(original);
  const Vec3f center = 0.5f * (box.min + box.max);
  const float extent = box.diagonal();
  const size_t count = variants.size();
  std::vector<std::vector<float>> all(count), matched(count), antialiased(count);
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
    // Supersampled: the same pixels, k x k rays each.
    std::vector<std::vector<float>> row_aa(size_t(resolution) * count);
    tbb::parallel_for(0, resolution, [&](int y) {
      std::vector<Vec3f> sums(count);
      std::vector<int> hits(count);
      for (int x = 0; x < resolution; ++x) {
        Vec3f reference = Vec3f::Zero();
        int reference_hits = 0;
        std::fill(sums.begin(), sums.end(), Vec3f::Zero());
        std::fill(hits.begin(), hits.end(), 0);
        for (int sy = 0; sy < k; ++sy)
          for (int sx = 0; sx < k; ++sx) {
            const Vec3f origin = center - direction * extent +
                                 right * ((x + (sx + 0.5f) / k) / resolution - 0.5f) * extent +
                                 up * ((y + (sy + 0.5f) / k) / resolution - 0.5f) * extent;
            const SurfacePoint o = original_query.raycast(origin, direction, 0, 2 * extent);
            if (!o.valid()) continue;
            reference += interpolate(original, original.normals, o).normalized();
            ++reference_hits;
            for (size_t v = 0; v < count; ++v) {
              if (variants[v].point_sampled_only) continue;
              const SurfacePoint l = queries[v]->raycast(origin, direction, 0, 2 * extent);
              if (!l.valid()) continue;
              sums[v] += variants[v].normal(l).normalized();
              ++hits[v];
            }
          }
        if (reference_hits < k * k) continue;
        for (size_t v = 0; v < count; ++v)
          if (hits[v] == k * k) row_aa[y * count + v].push_back(angle_degrees(sums[v], reference));
      }
    });
    for (size_t i = 0; i < row_all.size(); ++i) {
      all[i % count].insert(all[i % count].end(), row_all[i].begin(), row_all[i].end());
      matched[i % count].insert(matched[i % count].end(), row_matched[i].begin(), row_matched[i].end());
      antialiased[i % count].insert(antialiased[i % count].end(), row_aa[i].begin(), row_aa[i].end());
    }
  }
  RenderStats result;
  for (auto& a : all) result.all.push_back(summarize(std::move(a)));
  for (auto& a : matched) result.matched.push_back(summarize(std::move(a)));
  for (auto& a : antialiased) result.antialiased.push_back(summarize(std::move(a)));
  return result;
}

// Rays per pixel side of the supersampled comparison.
constexpr int kAntialiasRays = 4;

// MeshLab's bake of `lod_path` from `original_path`; returns its mesh (with its per-triangle
// UVs) and the seconds of the whole meshlabserver run, or nothing when it failed.
struct MeshlabBake {
  Mesh lod;
  BakedMap normal_map;
  double seconds = 0, cpu_seconds = 0;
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
  const double cpu_start = children_cpu_seconds();
  const int status = std::system(command.c_str());
  MeshlabBake result;
  result.seconds = seconds_since(start);
  result.cpu_seconds = children_cpu_seconds() - cpu_start;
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
  // Per variant: unbaked, MeshLab, meshlod triangles object / tangent, charts object / tangent,
  // then the per-pixel correspondences: closest point, normal ray.
  RenderStats stats;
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
  Row row{model, ratio, 0, size, {}, {}};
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
  // Diagnostics, not bakes: the original's normal at each pixel's own corresponding point, what
  // an infinitely fine map, perfectly filtered, would show. Against the maps above they tell
  // how much of the error is the map (texels, filtering) and how much the correspondence.
  const SurfaceQuery original_query(original);
  variants.push_back({"closest point per pixel", &lod, [&](const SurfacePoint& s) {
                        return interpolate(original, original.normals, original_query.closest_point(s.point));
                      }});
  const float reach = static_cast<float>(row.bake_stats.max_distance);
  const float min_hit_cos = static_cast<float>(std::cos(BakeOptions().max_hit_angle_degrees * M_PI / 180.0));
  variants.push_back({"normal ray per pixel", &lod, [&, reach, min_hit_cos](const SurfacePoint& s) {
                        // The baker's rule (transfer/src/bake.cpp): the nearer first hit along
                        // +-normal within the reach that faces the LOD's way, else the closest point.
                        const Vec3f n = interpolate(lod, lod.normals, s).normalized();
                        SurfacePoint hits[2] = {original_query.raycast(s.point, -n, 0, reach),
                                                original_query.raycast(s.point, n, 0, reach)};
                        if (hits[1].distance < hits[0].distance) std::swap(hits[0], hits[1]);
                        for (const SurfacePoint& hit : hits) {
                          if (!hit.valid()) break;
                          const Vec3f normal = interpolate(original, original.normals, hit).normalized();
                          if (normal.dot(n) >= min_hit_cos) return normal;
                        }
                        return interpolate(original, original.normals, original_query.closest_point(s.point));
                      }});
  // Not a map either, and not one a baker could make: at each LOD point, the value that serves
  // best the axis views of this very benchmark that see the point (the geometric median of the
  // original's normals they see there, each view weighted by the pixels it gives the point,
  // |cos| of the face). A lower bound, for the point-sampled tables, on what any map on this
  // LOD can score; a map that does not know the views cannot reach it.
  const SurfaceQuery lod_query(lod);
  const BoundingBox box = bounding_box(original);
  const float extent = box.diagonal();
  variants.push_back(
      {"map knowing the 6 views", &lod,
       [&, extent](const SurfacePoint& s) {
         const Triangle p = lod.position_triangle(s.triangle);
         const Vec3f face =
             (lod.positions[p[1]] - lod.positions[p[0]]).cross(lod.positions[p[2]] - lod.positions[p[0]]).normalized();
         std::vector<Vec3f> seen;
         std::vector<float> weight;
         for (int view = 0; view < 6; ++view) {
           Vec3f direction = Vec3f::Zero();
           direction[view / 2] = view % 2 ? -1.0f : 1.0f;
           const Vec3f origin = s.point - extent * direction;
           const SurfacePoint on_lod = lod_query.raycast(origin, direction, 0, 2 * extent);
           if (!on_lod.valid() || (on_lod.point - s.point).norm() > 1e-4f * extent) continue;
           const SurfacePoint on_original = original_query.raycast(origin, direction, 0, 2 * extent);
           if (!on_original.valid()) continue;
           seen.push_back(interpolate(original, original.normals, on_original).normalized());
           weight.push_back(std::fabs(face.dot(direction)));
         }
         if (seen.empty()) return interpolate(lod, lod.normals, s);
         Vec3f median = Vec3f::Zero();
         for (size_t i = 0; i < seen.size(); ++i) median += weight[i] * seen[i];
         if (!(median.norm() > 0)) median = seen[0];
         median.normalize();
         for (int step = 0; step < 30; ++step) {  // Weiszfeld, projected onto the sphere
           Vec3f sum = Vec3f::Zero();
           float weights = 0;
           for (size_t i = 0; i < seen.size(); ++i) {
             const float w = weight[i] / std::max(1e-6f, (median - seen[i]).norm());
             sum += w * seen[i];
             weights += w;
           }
           if (!(sum.norm() > 0)) break;
           median = (sum / weights).normalized();
         }
         return median;
       },
       true});
  // Half the bake's reach is the Hausdorff distance: two hits of one pixel farther apart than
  // that show different places.
  RenderStats stats =
      render_compare(original, variants, resolution, 0.5f * float(row.bake_stats.max_distance), kAntialiasRays);
  if (!meshlab)
    for (auto* list : {&stats.all, &stats.matched, &stats.antialiased}) list->insert(list->begin() + 1, AngleStats{});
  row.stats = stats;
  return row;
}

std::string verdict(bool ok) {
  return ok ? "pass" : "**FAIL**";
}

// Seconds of meshlod's whole preparation and bake of the LOD in `lod_path` (smooth normals,
// per-triangle atlas, tangents, reach estimate, tangent-space normal map) with `threads`.
struct Timing {
  double seconds = 0, cpu_seconds = 0;
  size_t samples = 0;
};

Timing time_meshlod(const Mesh& original, const std::string& lod_path, int size, int supersample, int threads) {
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  Mesh lod = load_mesh(lod_path);
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = process_cpu_seconds();
  compute_smooth_normals(lod);
  pack_triangles(lod, size);
  compute_tangents(lod);
  BakeOptions options;
  options.size = size;
  options.supersample = supersample;
  options.bake_color = false;
  const BakeResult result = bake(original, lod, options);
  return {seconds_since(start), process_cpu_seconds() - cpu_start, result.stats.samples};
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
  // Side by side: rounds of MeshLab's whole run, its run with the parametrization alone and
  // meshlod's bake, one after the other, so that a change in the machine's load hits both; the
  // medians count.
  const int cores = static_cast<int>(std::thread::hardware_concurrency());
  const double dragon_meshlab_reach =
      std::max(0.02 * bounding_box(dragon).diagonal(), dragon_row.bake_stats.max_distance);
  std::vector<double> meshlab_whole, meshlab_overheads, meshlab_cpu_whole, meshlab_cpu_overheads;
  std::vector<Timing> meshlod_rounds;
  constexpr int speed_rounds = 3;
  for (int round = 0; round < speed_rounds; ++round) {
    fmt::print("bench_bake: speed, round {} of {}\n", round + 1, speed_rounds);
    const auto whole = run_meshlab(dir + "/dragon.ply", dir + "/lod.ply", dir, 2048, dragon_meshlab_reach, true);
    const auto param_only = run_meshlab(dir + "/dragon.ply", dir + "/lod.ply", dir, 2048, 0.01, false);
    if (whole && param_only) {
      meshlab_whole.push_back(whole->seconds);
      meshlab_cpu_whole.push_back(whole->cpu_seconds);
      meshlab_overheads.push_back(param_only->seconds);
      meshlab_cpu_overheads.push_back(param_only->cpu_seconds);
    }
    meshlod_rounds.push_back(time_meshlod(dragon, dir + "/lod.ply", 2048, 2, cores));
  }
  auto median = [](std::vector<double> values) {
    if (values.empty()) return 0.0;
    std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
    return values[values.size() / 2];
  };
  std::sort(meshlod_rounds.begin(), meshlod_rounds.end(),
            [](const Timing& a, const Timing& b) { return a.seconds < b.seconds; });
  const Timing all_cores = meshlod_rounds[meshlod_rounds.size() / 2];
  const double meshlab_overhead = median(meshlab_overheads), meshlab_cpu_overhead = median(meshlab_cpu_overheads);
  const double meshlab_whole_seconds = median(meshlab_whole), meshlab_cpu_whole_seconds = median(meshlab_cpu_whole);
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
  enum class Pixels { all, matched, antialiased };
  auto add_table = [&](const std::string& title, Pixels pixels) {
    md += fmt::format("## {}\n\n", title);
    md +=
        "| model | ratio | LOD tris | size | pixels | unbaked | MeshLab | triangles object | triangles tangent | "
        "charts object | charts tangent | verdict (triangles, charts) |\n";
    md += "|---|---:|---:|---:|---:|---|---|---|---|---|---|---|\n";
    for (const Row& r : all) {
      const std::vector<AngleStats>& s = pixels == Pixels::matched       ? r.stats.matched
                                         : pixels == Pixels::antialiased ? r.stats.antialiased
                                                                         : r.stats.all;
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
  add_table("Every pixel where both surfaces are hit", Pixels::all);
  add_table("Matched pixels: the LOD's hit within the Hausdorff distance of the original's", Pixels::matched);
  add_table(fmt::format("Supersampled pixels: {0}×{0} rays per pixel, box filter", kAntialiasRays),
            Pixels::antialiased);
  md += fmt::format(
      "A renderer that supersamples (or resolves MSAA, or accumulates jittered frames) shows each pixel as "
      "the mean over its area. Here each side's pixel is the mean unit shading normal of {0}×{0} rays spread "
      "over it, compared at every pixel that all rays of both surfaces hit. The same maps, LODs and views "
      "as above; the one-ray tables compare point samples, which an anti-aliased renderer never shows.\n\n",
      kAntialiasRays);
  md +=
      "## Where the error comes from\n\nThe maps against the original's normal taken at each pixel's own "
      "corresponding point, with no map in between (what an infinitely fine, perfectly filtered map would "
      "show): by MeshLab's rule (the closest point) and by meshlod's (the nearer trusted hit along the LOD "
      "normal, else the closest point). Where a map is close to its rule's per-pixel value, neither texture "
      "resolution nor filtering limits it, the correspondence does: the LOD's surface lies up to the Hausdorff "
      "distance off the original, so one map cannot show every view the original's normal at the point that "
      "view sees. The last column is not a map a baker could make: at each LOD point, the value that serves best "
      "the axis views of this benchmark that see it (the geometric median of the original's normals they see "
      "there, weighted by the pixels each view gives the point). It bounds what any map on this LOD can score "
      "here; a map that does not know the cameras cannot reach it. Mean / p95 degrees, every pixel where both "
      "surfaces are hit, then matched pixels.\n\n"
      "| model | ratio | MeshLab map | meshlod map (triangles, tangent) | closest point per pixel | normal ray per "
      "pixel | matched: MeshLab map | meshlod map | closest point | normal ray | map knowing the 6 views (all "
      "pixels; ratio to MeshLab) | the same, matched pixels |\n"
      "|---|---:|---|---|---|---|---|---|---|---|---|---|\n";
  for (const Row& r : all) {
    auto pair = [](const AngleStats& a) { return fmt::format("{:.2f} / {:.2f}", a.mean, a.p95); };
    const auto& a = r.stats.all;
    const auto& m = r.stats.matched;
    auto bound = [&](const std::vector<AngleStats>& s) {
      return s[1].mean > 0
                 ? fmt::format("{} ({:.2f}× / {:.2f}×)", pair(s[8]), s[8].mean / s[1].mean, s[8].p95 / s[1].p95)
                 : pair(s[8]);
    };
    md += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n", r.model, r.ratio, pair(a[1]),
                      pair(a[3]), pair(a[6]), pair(a[7]), pair(m[1]), pair(m[3]), pair(m[6]), pair(m[7]), bound(a),
                      bound(m));
  }
  md += "\n";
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
  const double meshlab_net = meshlab_whole_seconds - meshlab_overhead;
  const double meshlab_cpu_net = meshlab_cpu_whole_seconds - meshlab_cpu_overhead;
  const double speedup = meshlab_net / all_cores.seconds;
  auto timing_row = [](const std::string& run, double seconds, double cpu_seconds, size_t samples) {
    return fmt::format("| {} | {:.2f} | {:.2f} | {} | {:.3g} |\n", run, seconds, cpu_seconds, samples,
                       samples / std::max(1e-9, seconds));
  };
  md += fmt::format(
      "\n## Speed\n\nThe dragon ({} triangles) onto its 1% LOD ({} triangles), 2048², tangent-space normal map "
      "(the dragon has no colour to bake). meshlod's times cover smooth normals, the per-triangle atlas, tangents, "
      "the reach estimate and the bake, in process; MeshLab's transfer time is its whole meshlabserver run minus "
      "the same run with the parametrization alone (load, parametrize, save: {:.2f} s, {:.2f} CPU s). MeshLab "
      "takes one closest-point sample per texel, single-threaded. MeshLab's runs and meshlod's 2×2 bake on every "
      "core alternate for {} rounds; the medians are shown. CPU seconds are summed over all threads (for "
      "MeshLab: its process and xvfb-run's); unlike wall seconds they barely grow when other jobs share the "
      "cores, and CPU over wall seconds is how many cores a run got.\n\n"
      "| run | seconds | CPU seconds | samples | samples/s |\n|---|---:|---:|---:|---:|\n",
      dragon.triangles.size(), dragon_row.lod_triangles, meshlab_overhead, meshlab_cpu_overhead, speed_rounds);
  md += timing_row(fmt::format("MeshLab transfer filter (net; whole run {:.2f} s)", meshlab_whole_seconds), meshlab_net,
                   meshlab_cpu_net, size_t(2048) * 2048);
  md += timing_row(fmt::format("meshlod 2×2, {} threads", cores), all_cores.seconds, all_cores.cpu_seconds,
                   all_cores.samples);
  md += timing_row("meshlod 2×2, 1 thread", one_thread.seconds, one_thread.cpu_seconds, one_thread.samples);
  md += timing_row(fmt::format("meshlod 1×1, {} threads", cores), one_sample.seconds, one_sample.cpu_seconds,
                   one_sample.samples);
  md += fmt::format(
      "\nSpeed-up at 2×2 on every core: {:.1f}× (target ≥ 5×): {}. At MeshLab's one sample per texel: {:.1f}×. "
      "In CPU seconds, 2×2 against MeshLab's one sample: {:.1f}× less; per sample: {:.1f}× less.\n",
      speedup, verdict(speedup >= 5), meshlab_net / one_sample.seconds, meshlab_cpu_net / all_cores.cpu_seconds,
      (meshlab_cpu_net / (size_t(2048) * 2048)) / (all_cores.cpu_seconds / all_cores.samples));
  std::ofstream(report_path) << md;
  fmt::print("{}", md);
  fs::remove_all(dir);
  return 0;
}
