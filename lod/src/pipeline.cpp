#include "meshlod/pipeline.h"

#include "meshlod/reports.h"
#include "meshlod/texture_report.h"
#include "meshlod/topology.h"

#include <fmt/format.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>

namespace meshlod {

namespace {

namespace fs = std::filesystem;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// PNG bytes of a baked map: written through OpenImageIO (write_map) into a private temporary
// directory, read back, removed.
std::vector<uint8_t> encode_png(const BakedMap& map) {
  static std::atomic<uint64_t> counter{0};
  const fs::path dir = fs::temp_directory_path() / fmt::format("meshlod-bake-{}-{}", getpid(), counter++);
  fs::create_directories(dir);
  const std::string path = (dir / (map.name + ".png")).string();
  std::vector<uint8_t> bytes;
  try {
    write_map(map, path, ImageBits::uint8);
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  } catch (...) {
    fs::remove_all(dir);
    throw;
  }
  fs::remove_all(dir);
  return bytes;
}

bool has_colour_texture(const Mesh& mesh) {
  return std::any_of(mesh.materials.begin(), mesh.materials.end(),
                     [](const Material& m) { return !m.base_color_texture.empty(); });
}

// Bakes the original onto `level` (its atlas, normals and tangents first) and gives it one
// material with the maps embedded.
void bake_level(const Mesh& original, BuiltLevel& level, const BuildOptions& options, const std::string& name) {
  Mesh& lod = level.result.mesh;
  level.atlas = prepare_for_bake(lod, options.atlas, options.bake.size, name);
  BakeOptions bake_options = options.bake;
  bake_options.bake_normal = options.bake_normal;
  bake_options.bake_color = options.bake_color && (original.has_colors() || has_colour_texture(original));
  bake_options.bake_displacement = false;
  bake_options.normal_space = NormalSpace::tangent;  // what glTF's normalTexture is
  const BakeResult baked = bake(original, lod, bake_options, "original", name);
  Material material;
  material.name = name;
  level.mip_cleanliness = measure_mip_cleanliness(baked.texel_charts);
  for (const BakedMap& map : baked.maps) {
    Texture texture{"", encode_png(map), "image/png", {}};
    if (options.compress) {
      level.textures.push_back(make_engine_texture(map, baked.texel_charts));
      texture.dds = level.textures.back().compressed.dds;
    }
    if (map.name == "color") material.base_color_texture = std::move(texture);
    if (map.name == "normal") material.normal_texture = std::move(texture);
  }
  // Without a baked colour map the level keeps the original's colour: its texture too when the
  // level kept the original's UVs.
  if (material.base_color_texture.empty() && !original.materials.empty()) {
    material.base_color_factor = original.materials[0].base_color_factor;
    if (level.atlas == "keep") material.base_color_texture = original.materials[0].base_color_texture;
  }
  lod.materials = {material};
  lod.triangle_material.clear();
  level.baked = true;
  level.bake_stats = baked.stats;
}

// Whether every position's wedges carry one normal (or there are none).
bool normals_are_smooth(const Mesh& mesh) {
  if (!mesh.has_normals()) return true;
  std::vector<uint32_t> first_wedge(mesh.positions.size(), UINT32_MAX);
  for (uint32_t w = 0; w < mesh.wedge_count(); ++w) {
    uint32_t& first = first_wedge[mesh.wedge_position[w]];
    if (first == UINT32_MAX)
      first = w;
    else if (mesh.normals[w] != mesh.normals[first])
      return false;
  }
  return true;
}

// The mesh without its UVs and the tangents that follow them, for a level baked into a new
// atlas. With `join_normals`, each position's wedges take one normal, the mean of theirs.
Mesh without_uvs_of(const Mesh& mesh, bool join_normals) {
  Mesh stripped = mesh;
  for (auto& set : stripped.uvs) set.clear();
  stripped.tangents.clear();
  if (join_normals && stripped.has_normals()) {
    std::vector<Vec3f> sum(stripped.positions.size(), Vec3f::Zero());
    for (uint32_t w = 0; w < stripped.wedge_count(); ++w) sum[stripped.wedge_position[w]] += stripped.normals[w];
    for (uint32_t w = 0; w < stripped.wedge_count(); ++w) {
      const Vec3f& n = sum[stripped.wedge_position[w]];
      if (n.squaredNorm() > 0) stripped.normals[w] = n.normalized();
    }
  }
  return stripped;
}

struct UvRetry {
  bool allowed = false;       // --atlas auto with a bake that loses nothing with the UVs
  bool join_normals = false;  // see without_uvs_of
};

// One level of the chain. Where `retry` allows it and the level has a triangle target, it
// keeps its seam corners in place: moved, they would stretch the texture of their charts,
// where a new atlas can do without them. A level that they hold above its target is
// simplified again without the UVs; that result is kept when it comes at least halfway to the
// target, and the next levels, simplified from it, have no UVs either. Otherwise the corners
// move, unless the options lock them.
SimplifyResult simplify_level(const Mesh& previous, const SimplifyOptions& options, const UvRetry& retry) {
  if (!retry.allowed || !previous.has_uvs(0) || options.target_triangles == 0) return simplify(previous, options);
  SimplifyOptions locked = options;
  locked.lock_seam_corners = true;
  SimplifyResult result = simplify(previous, locked);
  if (result.seam_corners == 0 || !stopped_above_target(result)) return result;
  SimplifyResult without_seams = simplify(without_uvs_of(previous, retry.join_normals), options);
  const size_t target = options.target_triangles;
  if (2 * (without_seams.mesh.triangles.size() - std::min(target, without_seams.mesh.triangles.size())) <=
      result.mesh.triangles.size() - target)
    return without_seams;
  return options.lock_seam_corners ? result : simplify(previous, options);
}

// Per level, LOD0 first, the coverage at which it is shown, from the errors of the coarser
// levels. Errors grow down the chain, so the coverages fall; above 1 means "fine even at full
// screen", which engines read as 1.
std::vector<double> screen_coverages(const std::vector<double>& level_errors, double diagonal, double viewport_height) {
  std::vector<double> coverages;
  double previous_coverage = 1;
  for (size_t k = 0; k <= level_errors.size(); ++k) {
    double coverage = 0;
    if (k < level_errors.size())
      coverage = switch_threshold(level_errors[k], diagonal, viewport_height).screen_coverage;
    previous_coverage = std::min(previous_coverage, std::clamp(coverage, 0.0, 1.0));
    coverages.push_back(previous_coverage);
  }
  return coverages;
}

// Every stage after loading and repairing asset.original: the chain, measuring, the integrity
// check, tangents, baking and the screen coverages.
void build_chain(BuiltAsset& asset, const BuildOptions& options, const Progress& progress) {
  auto report = [&](const std::string& stage, double done) {
    if (progress) progress(stage, done);
  };
  const std::string& input = asset.input;
  std::vector<LevelTarget> targets = options.levels.empty() ? halving_levels(0.01) : options.levels;
  if (asset.original.triangles.empty()) throw InputError(input, "the mesh has no faces left after repair");
  std::chrono::steady_clock::time_point start;

  const double diagonal = bounding_box(asset.original).diagonal();
  const size_t input_triangles = asset.original.triangles.size();
  // Levels are simplified from the previous one; a level already at or below its target is a
  // copy of the previous one (a tiny input), so the chain always has the requested length.
  const Mesh* previous = &asset.original;
  // A level baked into a new atlas gets its UVs from the packer: it is simplified without the
  // original's, whose seams would hold it or, where their corners move, stretch the texture it
  // no longer needs (the coral's locked chart corners stop it at 11,338 triangles for a 10%
  // target, with Hausdorff 6.3% where 3.1% is reached at 10,000 without them). The atlas
  // `charts` or `triangles` is always new, `automatic` where the original's UVs leave [0,1]^2
  // and from the first level they hold above its target on (see simplify_level), unless that
  // would lose a colour texture that no colour map replaces.
  const bool baked = options.bake_normal || options.bake_color;
  const bool has_uvs = asset.original.has_uvs(0) || asset.original.has_uvs(1);
  const bool automatic = options.atlas == AtlasChoice::automatic;
  const bool packed_throughout = options.atlas == AtlasChoice::charts || options.atlas == AtlasChoice::triangles ||
                                 (automatic && !uvs_inside_unit_square(asset.original));
  // The original's colour texture needs its UVs unless a colour map replaces it (bake_level).
  UvRetry retry;
  retry.allowed = baked && has_uvs && automatic && (options.bake_color || !has_colour_texture(asset.original));
  // A level's wedges at a position differ in their normals too, each taken at its own optimum:
  // when the original's normals are all smooth, they are joined again.
  retry.join_normals = retry.allowed && normals_are_smooth(asset.original);
  std::optional<Mesh> original_without_uvs;
  if (baked && has_uvs && packed_throughout) {
    original_without_uvs = without_uvs_of(asset.original, /*join_normals=*/false);
    previous = &*original_without_uvs;
  }
  double accumulated = 0;
  // As simplify_chain does: every level fits to the original, not to the level above.
  if (!(options.simplify.fit_iterations >= 0 && options.simplify.fit_iterations <= 100))
    throw UsageError("", "the fit iterations must be in [0, 100]");
  std::optional<SurfaceFitter> fitter;
  if (options.simplify.fit_iterations > 0) fitter.emplace(asset.original);
  for (size_t i = 0; i < targets.size(); ++i) {
    const double share = 0.1 + 0.7 * double(i) / targets.size();
    report(fmt::format("simplify LOD{}", i + 1), share);
    SimplifyOptions o = options.simplify;
    o.fit_iterations = 0;
    if (targets[i].ratio > 0) {
      o.target_triangles = std::max<size_t>(1, size_t(std::llround(targets[i].ratio * input_triangles)));
    } else {
      o.target_triangles = 0;
      o.max_error = std::max(0.0, targets[i].relative_error * diagonal - accumulated);
    }
    BuiltLevel level;
    start = std::chrono::steady_clock::now();
    level.result = simplify_level(*previous, o, retry);
    if (original_without_uvs) {  // only the first level is simplified from it
      previous = nullptr;
      original_without_uvs.reset();
    }
    if (fitter) fitter->fit(level.result.mesh, o.lock_border, options.simplify.fit_iterations);
    level.simplify_seconds = seconds_since(start);
    level.shortfall = find_shortfall(level.result);  // before any bake rewrites the wedges
    accumulated += level.result.error;
    level.accumulated_error = accumulated;
    report(fmt::format("measure LOD{}", i + 1), share + 0.4 / targets.size());
    start = std::chrono::steady_clock::now();
    level.measured = measure_distance(asset.original, level.result.mesh);
    level.measure_seconds = seconds_since(start);
    asset.levels.push_back(std::move(level));
    previous = &asset.levels.back().result.mesh;
  }
  // The fitter reads the original's triangles, which the tangents below rewrite; and the bake
  // needs its memory.
  fitter.reset();
  // Integrity: no level may have non-manifold elements the repaired input did not have (save_mesh
  // checks the rest: indices in range, finite values). A failure is an internal error, never a
  // silently broken file.
  const TopologyInfo input_topology = analyze_topology(asset.original);
  for (size_t i = 0; i < asset.levels.size(); ++i)
    check_no_new_non_manifold(input_topology, asset.levels[i].result.mesh, fmt::format("LOD{}", i + 1));
  // LOD0 with a normal map gets the MikkTSpace tangents its map was (most likely) baked in,
  // written as TANGENT so that no engine has to guess the basis.
  const bool lod0_normal_map = std::any_of(asset.original.materials.begin(), asset.original.materials.end(),
                                           [](const Material& m) { return !m.normal_texture.empty(); });
  if (lod0_normal_map && asset.original.has_uvs(0)) {
    if (!asset.original.has_normals()) compute_smooth_normals(asset.original);
    compute_tangents(asset.original, input);
  }
  // Baking changes a level's UVs and material, not its geometry: it runs after the whole chain,
  // since each level is simplified from the previous one as simplified.
  if (options.bake_normal || options.bake_color)
    for (size_t i = 0; i < asset.levels.size(); ++i) {
      report(fmt::format("bake LOD{}", i + 1), 0.9 + 0.1 * double(i) / asset.levels.size());
      bake_level(asset.original, asset.levels[i], options, fmt::format("{}#LOD{}", input, i + 1));
    }
  std::vector<double> errors;
  for (const BuiltLevel& level : asset.levels) errors.push_back(level.measured.symmetric.max);
  asset.screen_coverage = screen_coverages(errors, diagonal, options.viewport_height_pixels);
  report("done", 1.0);
}

}  // namespace

BuiltAsset build_asset(const std::string& input, const BuildOptions& options, const Progress& progress) {
  check_levels(options.levels.empty() ? halving_levels(0.01) : options.levels);
  BuiltAsset asset;
  asset.input = input;
  if (progress) progress("load", 0.0);
  const auto start = std::chrono::steady_clock::now();
  asset.original = load_mesh(input, {}, &asset.load);
  asset.repair = repair_mesh(asset.original);
  asset.load_seconds = seconds_since(start);
  build_chain(asset, options, progress);
  return asset;
}

std::vector<std::string> asset_outputs(const BuiltAsset& asset, const std::string& output, bool split) {
  if (!split) return {output};
  const std::filesystem::path path(output);
  std::vector<std::string> outputs;
  for (size_t i = 0; i <= asset.levels.size(); ++i)
    outputs.push_back(
        (path.parent_path() / fmt::format("{}_LOD{}{}", path.stem().string(), i, path.extension().string())).string());
  return outputs;
}

void write_asset(const BuiltAsset& asset, const std::vector<std::string>& outputs) {
  if (outputs.size() == 1) {
    std::vector<LodAssetLevel> levels{{&asset.original, asset.screen_coverage[0]}};
    for (size_t i = 0; i < asset.levels.size(); ++i)
      levels.push_back({&asset.levels[i].result.mesh, asset.screen_coverage[i + 1]});
    save_lod_glb(levels, outputs[0]);
    return;
  }
  save_mesh(asset.original, outputs[0]);
  for (size_t i = 0; i < asset.levels.size(); ++i) save_mesh(asset.levels[i].result.mesh, outputs[i + 1]);
}

nlohmann::ordered_json build_report(const BuiltAsset& asset, const BuildOptions& options,
                                    const std::vector<std::string>& outputs) {
  nlohmann::ordered_json doc;
  const double diagonal = bounding_box(asset.original).diagonal();
  doc["input"] = {{"file", asset.input},
                  {"triangles", asset.original.triangles.size()},
                  {"vertices", asset.original.positions.size()},
                  {"wedges", asset.original.wedge_count()},
                  {"diagonal", diagonal},
                  {"load_warnings", asset.load.warnings},
                  {"repairs", asset.repair.lines()}};
  doc["outputs"] = outputs;
  doc["viewport_height_pixels"] = options.viewport_height_pixels;
  nlohmann::ordered_json levels = nlohmann::ordered_json::array();
  levels.push_back({{"level", 0},
                    {"triangles", asset.original.triangles.size()},
                    {"vertices", asset.original.positions.size()},
                    {"screen_coverage", asset.screen_coverage[0]}});
  for (size_t i = 0; i < asset.levels.size(); ++i) {
    const BuiltLevel& level = asset.levels[i];
    nlohmann::ordered_json entry =
        level_json(level.result, level.accumulated_error, level.simplify_seconds, level.measured, level.shortfall);
    entry.erase("simplify_seconds");
    entry.erase("switch");
    nlohmann::ordered_json out;
    out["level"] = i + 1;
    out.update(entry);
    out["screen_coverage"] = asset.screen_coverage[i + 1];
    if (level.baked) {
      const double samples = std::max<double>(1.0, double(level.bake_stats.samples));
      out["bake"] = {{"atlas", level.atlas},
                     {"size", options.bake.size},
                     {"supersample", options.bake.supersample},
                     {"filter", options.bake.filter == SampleFilter::tent ? "tent" : "box"},
                     {"samples", level.bake_stats.samples},
                     {"ray_hit_rate", level.bake_stats.ray_hits / samples},
                     {"fallback_rate", level.bake_stats.fallbacks / samples},
                     {"miss_rate", level.bake_stats.misses / samples},
                     {"max_distance", level.bake_stats.max_distance},
                     {"mips", mip_cleanliness_json(level.mip_cleanliness, options.bake.size)}};
      if (!level.textures.empty()) out["bake"]["compressed"] = engine_textures_json(level.textures);
    }
    if (options.timings) {
      out["seconds"] = {{"simplify", level.simplify_seconds}, {"measure", level.measure_seconds}};
      if (level.baked) out["seconds"]["bake"] = level.bake_stats.seconds;
    }
    levels.push_back(out);
  }
  doc["levels"] = levels;
  if (options.timings) doc["seconds"] = {{"load_and_repair", asset.load_seconds}};
  return doc;
}

std::optional<BuiltScene> build_scene(const std::string& input, const BuildOptions& options, const Progress& progress) {
  const std::string format = file_extension(input);
  if (format != "gltf" && format != "glb") return std::nullopt;
  check_levels(options.levels.empty() ? halving_levels(0.01) : options.levels);
  BuiltScene built;
  built.input = input;
  if (progress) progress("load", 0.0);
  const auto start = std::chrono::steady_clock::now();
  built.scene = load_gltf_scene(input, {}, &built.load);
  built.load_seconds = seconds_since(start);
  const size_t primitive_count = built.scene.primitive_count();
  if (primitive_count < 2) return std::nullopt;

  size_t built_primitives = 0;
  for (SceneMesh& mesh : built.scene.meshes) {
    std::vector<BuiltAsset>& chains = built.primitives.emplace_back();
    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      BuiltAsset& chain = chains.emplace_back();
      chain.input = fmt::format("{}#{}/{}", input, mesh.name, p);
      const auto repair_start = std::chrono::steady_clock::now();
      chain.original = std::move(mesh.primitives[p]);
      chain.repair = repair_mesh(chain.original);
      chain.load_seconds = seconds_since(repair_start);
      Progress chain_progress;
      if (progress)
        chain_progress = [&](const std::string& stage, double done) {
          progress(fmt::format("{}/{} {}", mesh.name, p, stage), (built_primitives + done) / primitive_count);
        };
      build_chain(chain, options, chain_progress);
      ++built_primitives;
    }
    mesh.primitives.clear();
    // The nodes switch levels for the whole mesh: its diagonal, its worst primitive per level.
    BoundingBox box = bounding_box(chains[0].original);
    for (const BuiltAsset& chain : chains) {
      const BoundingBox b = bounding_box(chain.original);
      box.min = box.min.cwiseMin(b.min);
      box.max = box.max.cwiseMax(b.max);
    }
    std::vector<double> errors(chains[0].levels.size(), 0.0);
    for (const BuiltAsset& chain : chains)
      for (size_t k = 0; k < errors.size(); ++k)
        errors[k] = std::max(errors[k], chain.levels[k].measured.symmetric.max);
    built.screen_coverage.push_back(screen_coverages(errors, box.diagonal(), options.viewport_height_pixels));
  }
  if (progress) progress("done", 1.0);
  return built;
}

std::vector<std::string> scene_outputs(const BuiltScene& scene, const std::string& output, bool split) {
  return asset_outputs(scene.primitives[0][0], output, split);  // every chain has the same length
}

void write_scene(const BuiltScene& scene, const std::vector<std::string>& outputs) {
  const size_t level_count = scene.primitives[0][0].levels.size() + 1;
  auto level_mesh = [](const BuiltAsset& chain, size_t k) {
    return k == 0 ? &chain.original : &chain.levels[k - 1].result.mesh;
  };
  // One file with every level, or one file per level.
  for (size_t file = 0; file < outputs.size(); ++file) {
    std::vector<LodSceneMesh> meshes;
    for (size_t m = 0; m < scene.primitives.size(); ++m) {
      LodSceneMesh& mesh = meshes.emplace_back();
      mesh.name = scene.scene.meshes[m].name;
      for (size_t k = 0; k < level_count; ++k) {
        if (outputs.size() > 1 && k != file) continue;
        std::vector<const Mesh*>& primitives = mesh.levels.emplace_back();
        for (const BuiltAsset& chain : scene.primitives[m]) primitives.push_back(level_mesh(chain, k));
        mesh.min_screen_coverage.push_back(outputs.size() > 1 ? 0.0 : scene.screen_coverage[m][k]);
      }
    }
    save_lod_scene_glb(scene.scene.nodes, scene.scene.roots, meshes, outputs[file]);
  }
}

nlohmann::ordered_json build_scene_report(const BuiltScene& scene, const BuildOptions& options,
                                          const std::vector<std::string>& outputs) {
  size_t primitive_count = 0, triangles = 0, vertices = 0;
  nlohmann::ordered_json meshes = nlohmann::ordered_json::array();
  for (size_t m = 0; m < scene.primitives.size(); ++m) {
    nlohmann::ordered_json primitives = nlohmann::ordered_json::array();
    for (const BuiltAsset& chain : scene.primitives[m]) {
      ++primitive_count;
      triangles += chain.original.triangles.size();
      vertices += chain.original.positions.size();
      nlohmann::ordered_json entry = build_report(chain, options, outputs);
      entry.erase("outputs");
      entry.erase("viewport_height_pixels");
      entry["input"].erase("load_warnings");  // the scene's, below
      primitives.push_back(entry);
    }
    meshes.push_back({{"name", scene.scene.meshes[m].name},
                      {"screen_coverage", scene.screen_coverage[m]},
                      {"primitives", primitives}});
  }
  nlohmann::ordered_json doc;
  doc["input"] = {{"file", scene.input},
                  {"primitives", primitive_count},
                  {"triangles", triangles},
                  {"vertices", vertices},
                  {"load_warnings", scene.load.warnings}};
  doc["outputs"] = outputs;
  doc["viewport_height_pixels"] = options.viewport_height_pixels;
  doc["meshes"] = meshes;
  if (options.timings) doc["seconds"] = {{"load", scene.load_seconds}};
  return doc;
}

}  // namespace meshlod
