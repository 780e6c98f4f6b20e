// meshlod lod: `meshlod build`, one asset in, one engine-ready LOD asset and its report out.
//
// The stages, in order: load, repair, simplify the chain (each level from the previous one),
// measure every level against the original in both directions, bake the requested maps onto
// each level (its own material, PNGs embedded), derive each level's screen
// coverage from its measured error, write the GLB (MSFT_lod, or one file per level) and the
// report. Everything is computed before anything is written, and every file is written to a
// temporary name and renamed: a failed build leaves no output behind.
#pragma once

#include "meshlod/bake_files.h"
#include "meshlod/compress.h"
#include "meshlod/io.h"
#include "meshlod/metrics.h"
#include "meshlod/repair.h"
#include "meshlod/reports.h"
#include "meshlod/simplify.h"

#include <nlohmann/json.hpp>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace meshlod {

struct BuildOptions {
  std::vector<LevelTarget> levels;  // empty: halve down to 1%
  SimplifyOptions simplify;         // its stop conditions are set per level
  // The display the screen coverages are computed for (see switch_threshold).
  double viewport_height_pixels = 1080;
  bool timings = true;  // seconds per stage in the report (the one non-deterministic part)
  // Baking onto every level below LOD0 (meshlod::transfer): which maps, at what size, into
  // which atlas. The colour map is left out when the original has no colours or texture.
  bool bake_normal = false, bake_color = false;
  BakeOptions bake;
  AtlasChoice atlas = AtlasChoice::automatic;
  // --compress: each baked map also as a block-compressed DDS with its mip chain (BC5 normals,
  // BC1/BC3 colour), referenced through MSFT_texture_dds with the PNG as the fallback.
  bool compress = false;
};

struct BuiltLevel {
  SimplifyResult result;
  double accumulated_error = 0;
  SurfaceDistance measured;            // against the original, both directions
  std::optional<Shortfall> shortfall;  // when it stopped above its triangle target
  bool baked = false;                  // result.mesh then carries the baked maps as its material
  std::string atlas;
  BakeStats bake_stats;
  MipCleanliness mip_cleanliness;       // of the baked maps' mip chains
  std::vector<EngineTexture> textures;  // with `compress`: the DDS of each map and its errors
  double simplify_seconds = 0, measure_seconds = 0;
};

struct BuiltAsset {
  std::string input;
  Mesh original;  // as loaded and repaired
  LoadReport load;
  RepairReport repair;
  std::vector<BuiltLevel> levels;  // the coarser levels; LOD0 is the original
  // Per level, LOD0 first: the smallest screen coverage (projected height / viewport height)
  // at which it is shown, the coverage below which the next level's measured error projects
  // to at most one pixel; in [0, 1], decreasing, 0 for the coarsest level.
  std::vector<double> screen_coverage;
  double load_seconds = 0;
};

// Called with a stage name and the fraction of the whole build done, in [0, 1].
using Progress = std::function<void(const std::string& stage, double done)>;

// Runs every stage but the writing. Throws InputError / UsageError like the rest of meshlod.
BuiltAsset build_asset(const std::string& input, const BuildOptions& options, const Progress& progress = {});

// The report (schema in README.md, "meshlod build").
nlohmann::ordered_json build_report(const BuiltAsset& asset, const BuildOptions& options,
                                    const std::vector<std::string>& outputs);

// The files the asset is written to: OUT.glb, or with `split` OUT_LOD0.glb, OUT_LOD1.glb, ...
std::vector<std::string> asset_outputs(const BuiltAsset& asset, const std::string& output, bool split);

// Writes the outputs (atomically, each).
void write_asset(const BuiltAsset& asset, const std::vector<std::string>& outputs);

// A glTF input with several triangle primitives keeps its structure: each primitive gets its
// own chain (a BuiltAsset whose `original` is the primitive, repaired, in its mesh's space, and
// whose `input` names it FILE#MESH/PRIMITIVE), and the output has the input's nodes and meshes,
// MSFT_lod on every node with a mesh.
struct BuiltScene {
  std::string input;
  LoadReport load;
  GltfScene scene;                                  // the structure; its primitives moved below
  std::vector<std::vector<BuiltAsset>> primitives;  // [mesh][primitive]
  // [mesh][level], LOD0 first: the screen coverages of the nodes showing the mesh, as in
  // BuiltAsset but from the whole mesh's diagonal and, per level, its primitives' largest
  // measured error.
  std::vector<std::vector<double>> screen_coverage;
  double load_seconds = 0;
};

// Builds a glTF input that has more than one triangle primitive; returns nothing for any
// other input, which build_asset builds as one mesh (nodes' transforms applied).
std::optional<BuiltScene> build_scene(const std::string& input, const BuildOptions& options,
                                      const Progress& progress = {});

// The report of a scene: `input` (file, primitives, triangles, vertices, load_warnings),
// `outputs`, `viewport_height_pixels`, `meshes` (name, screen_coverage, and `primitives`, each
// a build_report of its chain without outputs and viewport) and `seconds.load`.
nlohmann::ordered_json build_scene_report(const BuiltScene& scene, const BuildOptions& options,
                                          const std::vector<std::string>& outputs);

// As asset_outputs and write_asset; with `split` each file holds the whole scene at one level.
std::vector<std::string> scene_outputs(const BuiltScene& scene, const std::string& output, bool split);
void write_scene(const BuiltScene& scene, const std::vector<std::string>& outputs);

}  // namespace meshlod
