// Opening what the viewer shows: the files (of a chain, a build or given one by one), the meshes,
// the error maps and their range.
#include "meshlod/io.h"
#include "meshlod/viewer.h"

#include "lod_asset.h"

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

namespace {

nlohmann::json read_report(const std::string& report, const std::string& what_it_is) {
  std::ifstream file(report);
  if (!file) throw InputError(report, "cannot be read (" + what_it_is + ")");
  nlohmann::json doc;
  try {
    file >> doc;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(report, std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object() || !doc["levels"].is_array() || doc["levels"].empty())
    throw InputError(report, "has no 'levels' list (" + what_it_is + ")");
  return doc;
}

// A file a report names: beside the report first (the outputs may have moved with it), then as
// recorded.
std::string find_reported_file(const std::string& report, const fs::path& recorded) {
  const std::string found = first_existing({fs::path(report).parent_path() / recorded.filename(), recorded});
  if (found.empty())
    throw InputError(report, "file " + recorded.string() + " not found beside the report nor as recorded");
  return found;
}

// Every level's recorded distances, from levels[first] on; cleared when any level lacks them.
void read_recorded_levels(const nlohmann::json& levels, size_t first, ViewerInputs& inputs) {
  inputs.recorded.resize(levels.size() - first);
  for (size_t i = first; i < levels.size(); ++i)
    if (!read_recorded(levels[i], inputs.recorded[i - first])) {
      inputs.recorded.clear();
      return;
    }
}

// --original replaces the recorded original, whose distances the report holds.
void override_original(const std::string& original, ViewerInputs& inputs) {
  if (original.empty()) return;
  inputs.original = original;
  inputs.recorded.clear();
}

}  // namespace

ViewerInputs read_chain_directory(const std::string& dir, const std::string& original) {
  const std::string report = (fs::path(dir) / "report.json").string();
  const nlohmann::json doc = read_report(report, "is " + dir + " a `meshlod chain` directory?");
  ViewerInputs inputs;
  for (size_t i = 0; i < doc["levels"].size(); ++i)
    inputs.levels.push_back(find_reported_file(
        report, recorded_string(doc["levels"][i]["file"], report, "levels[" + std::to_string(i) + "].file")));
  read_recorded_levels(doc["levels"], 0, inputs);
  if (!original.empty()) {
    override_original(original, inputs);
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

ViewerInputs read_lod_asset(const std::string& glb) {
  const int count = detail::count_lod_levels(glb);
  if (count < 2) throw InputError(glb, "has no MSFT_lod levels: give the original and the LOD files");
  ViewerInputs inputs;
  inputs.original = detail::lod_level_name(glb, 0);
  for (int k = 1; k < count; ++k) inputs.levels.push_back(detail::lod_level_name(glb, k));
  return inputs;
}

ViewerInputs read_build_report(const std::string& report, const std::string& original) {
  const nlohmann::json doc = read_report(report, "is it a `meshlod build` report?");
  if (!doc["outputs"].is_array() || doc["outputs"].empty())
    throw InputError(report, "has no 'outputs' list (is it a `meshlod build` report?)");
  std::vector<std::string> outputs;
  for (size_t i = 0; i < doc["outputs"].size(); ++i)
    outputs.push_back(
        find_reported_file(report, recorded_string(doc["outputs"][i], report, "outputs[" + std::to_string(i) + "]")));
  // LOD0 is the original as the build repaired it, the surface every level was measured against.
  ViewerInputs inputs = outputs.size() == 1 ? read_lod_asset(outputs[0]) : ViewerInputs{};
  if (outputs.size() > 1) {
    inputs.original = outputs[0];
    inputs.levels.assign(outputs.begin() + 1, outputs.end());
  }
  if (doc["levels"].size() == inputs.levels.size() + 1) read_recorded_levels(doc["levels"], 1, inputs);
  override_original(original, inputs);
  return inputs;
}

ViewerInputs resolve_viewer_inputs(const std::vector<std::string>& arguments, const std::string& original) {
  if (arguments.empty()) throw UsageError("", "nothing to show: give files, a chain directory or a build report");
  const std::string& first = arguments[0];
  if (arguments.size() == 1) {
    if (fs::is_directory(first)) return read_chain_directory(first, original);
    if (file_extension(first) == "json") return read_build_report(first, original);
    if (original.empty() && file_extension(first) == "glb" && fs::is_regular_file(first)) return read_lod_asset(first);
  }
  ViewerInputs inputs;
  inputs.original = original.empty() ? first : original;
  inputs.levels.assign(arguments.begin() + (original.empty() ? 1 : 0), arguments.end());
  if (inputs.levels.empty())
    throw UsageError("",
                     "give an original and at least one LOD file, a `meshlod chain` directory, a `meshlod build` "
                     "report or GLB");
  return inputs;
}

ViewerSession open_session(const ViewerInputs& inputs, const SessionOptions& options) {
  if (inputs.levels.empty()) throw UsageError("", "no level to show: give at least one LOD file");
  if (!(options.range_max >= 0) || !std::isfinite(options.range_max))
    throw UsageError("", "--range must be a finite distance >= 0");
  ViewerSession session;
  session.original_path = inputs.original;
  session.original = detail::load_level_or_file(inputs.original);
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
    level.mesh = detail::load_level_or_file(path);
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
