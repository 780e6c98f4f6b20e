// meshlod lod: the JSON documents the command line prints and writes. Keys are stable; they
// are the interface build scripts read.
#pragma once

#include "meshlod/io.h"
#include "meshlod/metrics.h"
#include "meshlod/topology.h"

#include <nlohmann/json.hpp>

namespace meshlod {

// `meshlod info`: counts, attributes, bounds, topology, and what loading changed.
nlohmann::ordered_json info_json(const std::string& path, const Mesh& mesh, const LoadReport& load,
                                 const TopologyInfo& topology);

// `meshlod measure`: symmetric Hausdorff (max) at the top level as `hausdorff` and
// `hausdorff_pct`, then each direction's max/mean/RMS in model units and % of A's diagonal.
nlohmann::ordered_json measure_json(const SurfaceDistance& distance);

// Exit codes of every meshlod command.
enum ExitCode : int { exit_success = 0, exit_bad_input = 1, exit_bad_usage = 2, exit_internal_error = 3 };

}  // namespace meshlod
