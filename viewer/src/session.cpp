// Opening what the viewer shows: the chain's files, the meshes, the error maps and their range.
#include "meshlod/io.h"
#include "meshlod/viewer.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

namespace meshlod {

namespace fs = std::filesystem;

namespace {

// The first of `candidates` that exists, or "".
std::string first_existing(const std::vector<fs::path>& candidates) {
  for (const fs::path& p : candidates)
    if (!p.empty() && fs::is_regular_file(p)) return p.string();
  return "";
}

std::string recorded_string(const nlohmann::json& value, const std::string& report, const std::string& key) {
  if (!value.is_string()) throw InputError(report, "'" + key + "' is missing or not a string");
  return value.get<std::string>();
}

// {"max", "mean", "rms"} of one direction in a level's "hausdorff" entry, if all are numbers.
bool read_stats(const nlohmann::json& direction, DistanceStats& stats) {
  if (!direction.is_object()) return false;
  for (const char* key : {"max", "mean", "rms"})
    if (!direction.contains(key) || !direction[key].is_number()) return false;
  stats = {direction["max"].get<double>(), direction["mean"].get<double>(), direction["rms"].get<double>()};
  return true;
}

// The chain measured each level against the original as `measure ORIGINAL LEVEL`: a_to_b goes
// from the original to the level, b_to_a back.
bool read_recorded(const nlohmann::json& level, RecordedDistances& recorded) {
  const nlohmann::json& hausdorff = level.contains("hausdorff") ? level["hausdorff"] : nlohmann::json();
  return hausdorff.is_object() && read_stats(hausdorff.value("a_to_b", nlohmann::json()), recorded.original_to_level) &&
         read_stats(hausdorff.value("b_to_a", nlohmann::json()), recorded.level_to_original);
}

RecordedDistances measure_level(const Mesh& original, const Mesh& level, const std::string& path) {
  try {
    const SurfaceDistance measured = measure_distance(original, level);
    return {measured.a_to_b.stats, measured.b_to_a.stats};
  } catch (const InputError& e) {
    // measure_distance cannot know which file its mesh came from.
    if (!e.file().empty()) throw;
    throw InputError(path, e.what());
  }
}

}  // namespace

ViewerInputs read_chain_directory(const std::string& dir, const std::string& original) {
  const fs::path report_path = fs::path(dir) / "report.json";
  const std::string report = report_path.string();
  std::ifstream file(report_path);
  if (!file) throw InputError(report, "cannot be read (is " + dir + " a `meshlod chain` directory?)");
  nlohmann::json doc;
  try {
    file >> doc;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(report, std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object() || !doc["levels"].is_array() || doc["levels"].empty())
    throw InputError(report, "has no 'levels' list (is it a `meshlod chain` report?)");

  ViewerInputs inputs;
  for (size_t i = 0; i < doc["levels"].size(); ++i) {
    const fs::path recorded =
        recorded_string(doc["levels"][i]["file"], report, "levels[" + std::to_string(i) + "].file");
    inputs.levels.push_back(first_existing({fs::path(dir) / recorded.filename(), recorded}));
    if (inputs.levels.back().empty())
      throw InputError(report, "level file " + recorded.string() + " not found in " + dir + " nor as recorded");
  }
  inputs.recorded.resize(inputs.levels.size());
  for (size_t i = 0; i < inputs.levels.size(); ++i)
    if (!read_recorded(doc["levels"][i], inputs.recorded[i])) {
      inputs.recorded.clear();
      break;
    }
  if (!original.empty()) {
    // The recorded distances are to the recorded original, which this one may not be.
    inputs.original = original;
    inputs.recorded.clear();
    return inputs;
  }
  if (!doc["input"].is_object() || !doc["input"]["file"].is_string())
    throw InputError(report, "does not record the original ('input.file'); pass --original");
  const fs::path recorded = doc["input"]["file"].get<std::string>();
  inputs.original = first_existing({recorded, fs::path(dir).parent_path() / recorded.filename()});
  if (inputs.original.empty())
    throw InputError(report, "original " + recorded.string() + " not found; pass --original");
  return inputs;
}

ViewerSession open_session(const ViewerInputs& inputs, const SessionOptions& options) {
  if (inputs.levels.empty()) throw UsageError("", "no level to show: give at least one LOD file");
  if (!(options.range_max >= 0) || !std::isfinite(options.range_max))
    throw UsageError("", "--range must be a finite distance >= 0");
  ViewerSession session;
  session.original_path = inputs.original;
  session.original = load_mesh(inputs.original);
  session.diagonal = bounding_box(session.original).diagonal();
  session.direction = options.direction;

  // On the original, every level's map uses the same resampled points of the original, queried
  // against each level in turn; on the levels, each level is resampled and queried against one
  // structure built on the original.
  std::shared_ptr<const ResampledSurface> original_samples;
  std::unique_ptr<SurfaceQuery> original_query;
  if (options.direction == ErrorDirection::original)
    original_samples = std::make_shared<ResampledSurface>(resample_surface(session.original, options.resample));
  else
    original_query = std::make_unique<SurfaceQuery>(session.original);

  for (const std::string& path : inputs.levels) {
    ViewerLevel level;
    level.path = path;
    level.mesh = load_mesh(path);
    const RecordedDistances measured = inputs.recorded.size() == inputs.levels.size()
                                           ? inputs.recorded[session.levels.size()]
                                           : measure_level(session.original, level.mesh, path);
    if (options.direction == ErrorDirection::original) {
      level.error.surface = original_samples;
      level.error.distance = distances_to(original_samples->points, SurfaceQuery(level.mesh));
      level.measured = measured.original_to_level;
    } else {
      auto samples = std::make_shared<ResampledSurface>(resample_surface(level.mesh, options.resample));
      level.error.distance = distances_to(samples->points, *original_query);
      level.error.surface = std::move(samples);
      level.measured = measured.level_to_original;
    }
    session.levels.push_back(std::move(level));
  }

  session.range_max = options.range_max;
  if (session.range_max == 0)
    for (const ViewerLevel& level : session.levels)
      session.range_max = std::max(session.range_max, double(level.error.max_distance()));
  // A chain identical to its original still needs a non-empty range for the colour map.
  if (!(session.range_max > 0)) session.range_max = session.diagonal > 0 ? 1e-6 * session.diagonal : 1.0;
  return session;
}

ViewDirection parse_view_direction(const std::string& name) {
  static const std::pair<const char*, ViewDirection> names[] = {
      {"front", ViewDirection::front}, {"back", ViewDirection::back}, {"left", ViewDirection::left},
      {"right", ViewDirection::right}, {"top", ViewDirection::top},   {"bottom", ViewDirection::bottom},
      {"iso", ViewDirection::iso}};
  for (const auto& [text, view] : names)
    if (name == text) return view;
  throw UsageError("", "--view must be front, back, left, right, top, bottom or iso, not '" + name + "'");
}

}  // namespace meshlod
