// meshlod lod: the JSON documents the command line prints and writes. Keys are stable; they
// are the interface build scripts read.
#pragma once

#include "meshlod/io.h"
#include "meshlod/metrics.h"
#include "meshlod/simplify.h"
#include "meshlod/topology.h"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

namespace meshlod {

// `meshlod info`: counts, attributes, bounds, topology, and what loading changed.
nlohmann::ordered_json info_json(const std::string& path, const Mesh& mesh, const LoadReport& load,
                                 const TopologyInfo& topology);

// `meshlod measure`: symmetric Hausdorff (max) at the top level as `hausdorff` and
// `hausdorff_pct`, then each direction's max/mean/RMS in model units and % of A's diagonal.
nlohmann::ordered_json measure_json(const SurfaceDistance& distance);

// When an engine may switch to a level: the level's error e (model units) projects to at most
// one pixel once the object's bounding-box diagonal D covers at most D / (e * H) of a viewport
// H pixels high (screen coverage = projected height / viewport height), whatever the field of
// view. For a vertical field of view fov that happens beyond distance e * H / (2 tan(fov/2)).
struct SwitchThreshold {
  double screen_coverage = 0;
  double distance = 0;  // model units
};
SwitchThreshold switch_threshold(double error, double diagonal, double viewport_height_pixels = 1080,
                                 double vertical_fov_degrees = 60);

// A level that stopped more than 1% above its triangle target, and what may keep it from going
// lower: its seam corners (SimplifyResult::seam_corners, which move only along a seam, or not
// at all with SimplifyOptions::lock_seam_corners) and the topology a collapse may not change.
struct Shortfall {
  size_t triangles = 0, target = 0;
  size_t seam_corners = 0;
  TopologyInfo topology;
};
// Whether the level stopped more than 1% above its triangle target (false without one).
bool stopped_above_target(const SimplifyResult& level);
// Empty when the level reached its target within 1% (or had none). `level.mesh` may have been
// baked since: its positions and triangles are the simplifier's.
std::optional<Shortfall> find_shortfall(const SimplifyResult& level);
// One line for the terminal: "stopped at N triangles, above the target of T: ...".
std::string shortfall_line(const Shortfall& shortfall, const SimplifyOptions& options);

// One LOD level for the reports of `simplify`, `chain` and `build`: `target_triangles` and
// `target_reached` (null without a target; reached means at most 1% above it) and, when it
// was not reached, `held_by` (see Shortfall).
nlohmann::ordered_json level_json(const SimplifyResult& level, double accumulated_error, double seconds,
                                  const SurfaceDistance& measured, const std::optional<Shortfall>& shortfall);

// Exit codes of every meshlod command.
enum ExitCode : int { exit_success = 0, exit_bad_input = 1, exit_bad_usage = 2, exit_internal_error = 3 };

}  // namespace meshlod
