#include "meshlod/pipeline.h"

#include "meshlod/reports.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <filesystem>

namespace meshlod {

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

BuiltAsset build_asset(const std::string& input, const BuildOptions& options, const Progress& progress) {
  auto report = [&](const std::string& stage, double done) {
    if (progress) progress(stage, done);
  };
  std::vector<LevelTarget> targets = options.levels.empty() ? halving_levels(0.01) : options.levels;
  check_levels(targets);
  BuiltAsset asset;
  asset.input = input;
  report("load", 0.0);
  auto start = std::chrono::steady_clock::now();
  asset.original = load_mesh(input, {}, &asset.load);
  asset.repair = repair_mesh(asset.original);
  asset.load_seconds = seconds_since(start);
  if (asset.original.triangles.empty()) throw InputError(input, "the mesh has no faces left after repair");

  const double diagonal = bounding_box(asset.original).diagonal();
  const size_t input_triangles = asset.original.triangles.size();
  // Levels are simplified from the previous one; a level already at or below its target is a
  // copy of the previous one (a tiny input), so the chain always has the requested length.
  const Mesh* previous = &asset.original;
  double accumulated = 0;
  for (size_t i = 0; i < targets.size(); ++i) {
    const double share = 0.1 + 0.8 * double(i) / targets.size();
    report(fmt::format("simplify LOD{}", i + 1), share);
    SimplifyOptions o = options.simplify;
    if (targets[i].ratio > 0) {
      o.target_triangles = std::max<size_t>(1, size_t(std::llround(targets[i].ratio * input_triangles)));
    } else {
      o.target_triangles = 0;
      o.max_error = std::max(0.0, targets[i].relative_error * diagonal - accumulated);
    }
    BuiltLevel level;
    start = std::chrono::steady_clock::now();
    level.result = simplify(*previous, o);
    level.simplify_seconds = seconds_since(start);
    accumulated += level.result.error;
    level.accumulated_error = accumulated;
    report(fmt::format("measure LOD{}", i + 1), share + 0.4 / targets.size());
    start = std::chrono::steady_clock::now();
    level.measured = measure_distance(asset.original, level.result.mesh);
    level.measure_seconds = seconds_since(start);
    asset.levels.push_back(std::move(level));
    previous = &asset.levels.back().result.mesh;
  }
  // Errors grow down the chain, so the coverages fall; above 1 means "fine even at full
  // screen", which engines read as 1.
  double previous_coverage = 1;
  for (size_t k = 0; k <= asset.levels.size(); ++k) {
    double coverage = 0;
    if (k < asset.levels.size())
      coverage = switch_threshold(asset.levels[k].measured.symmetric.max, diagonal, options.viewport_height_pixels)
                     .screen_coverage;
    previous_coverage = std::min(previous_coverage, std::clamp(coverage, 0.0, 1.0));
    asset.screen_coverage.push_back(previous_coverage);
  }
  report("done", 1.0);
  return asset;
}

std::vector<std::string> asset_outputs(const BuiltAsset& asset, const std::string& output, bool split) {
  if (!split) return {output};
  const std::filesystem::path path(output);
  std::vector<std::string> outputs;
  for (size_t i = 0; i <= asset.levels.size(); ++i)
    outputs.push_back((path.parent_path() / fmt::format("{}_LOD{}{}", path.stem().string(), i, path.extension().string()))
                          .string());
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
  levels.push_back({{"level", 0}, {"triangles", asset.original.triangles.size()},
                    {"vertices", asset.original.positions.size()},
                    {"screen_coverage", asset.screen_coverage[0]}});
  for (size_t i = 0; i < asset.levels.size(); ++i) {
    const BuiltLevel& level = asset.levels[i];
    nlohmann::ordered_json entry = level_json(level.result, level.accumulated_error, level.simplify_seconds, level.measured);
    entry.erase("simplify_seconds");
    entry.erase("switch");
    nlohmann::ordered_json out;
    out["level"] = i + 1;
    out.update(entry);
    out["screen_coverage"] = asset.screen_coverage[i + 1];
    if (options.timings) out["seconds"] = {{"simplify", level.simplify_seconds}, {"measure", level.measure_seconds}};
    levels.push_back(out);
  }
  doc["levels"] = levels;
  if (options.timings) doc["seconds"] = {{"load_and_repair", asset.load_seconds}};
  return doc;
}

}  // namespace meshlod
