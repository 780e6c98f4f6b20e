#include "meshlod/reports.h"

#include <fmt/format.h>

#include <cmath>
#include <vector>

namespace meshlod {

namespace {

nlohmann::ordered_json stats_json(const DistanceStats& stats, const SurfaceDistance& distance) {
  return {{"max", stats.max},
          {"mean", stats.mean},
          {"rms", stats.rms},
          {"max_pct", distance.percent(stats.max)},
          {"mean_pct", distance.percent(stats.mean)},
          {"rms_pct", distance.percent(stats.rms)}};
}

nlohmann::ordered_json texture_json(const Texture& texture) {
  if (texture.empty()) return nullptr;
  if (!texture.encoded.empty()) return {{"embedded_bytes", texture.encoded.size()}, {"mime_type", texture.mime_type}};
  return {{"path", texture.path}};
}

}  // namespace

nlohmann::ordered_json info_json(const std::string& path, const Mesh& mesh, const LoadReport& load,
                                 const TopologyInfo& topology) {
  const BoundingBox box = bounding_box(mesh);
  nlohmann::ordered_json attributes = nlohmann::ordered_json::array();
  if (mesh.has_normals()) attributes.push_back("normal");
  if (mesh.has_uvs(0)) attributes.push_back("uv0");
  if (mesh.has_uvs(1)) attributes.push_back("uv1");
  if (mesh.has_colors()) attributes.push_back("color");
  nlohmann::ordered_json materials = nlohmann::ordered_json::array();
  for (const Material& m : mesh.materials)
    materials.push_back({{"name", m.name},
                         {"base_color_texture", texture_json(m.base_color_texture)},
                         {"normal_texture", texture_json(m.normal_texture)}});
  nlohmann::ordered_json doc;
  doc["file"] = path;
  doc["format"] = load.format;
  doc["triangles"] = mesh.triangles.size();
  doc["vertices"] = topology.referenced_positions;
  doc["wedges"] = mesh.wedge_count();
  doc["attributes"] = attributes;
  doc["materials"] = materials;
  doc["bounding_box"] = {{"min", {box.min.x(), box.min.y(), box.min.z()}},
                         {"max", {box.max.x(), box.max.y(), box.max.z()}},
                         {"diagonal", box.diagonal()}};
  doc["topology"] = {{"edges", topology.edges},
                     {"connected_components", topology.connected_components},
                     {"boundary_edges", topology.boundary_edges},
                     {"boundary_loops", topology.boundary_loops},
                     {"non_manifold_edges", topology.non_manifold_edges},
                     {"non_manifold_vertices", topology.non_manifold_vertices},
                     {"inconsistently_oriented_edges", topology.inconsistently_oriented_edges},
                     {"degenerate_faces", topology.degenerate_faces},
                     {"duplicate_faces", topology.duplicate_faces},
                     {"closed_manifold", topology.is_closed_manifold()},
                     {"genus", topology.genus ? nlohmann::ordered_json(*topology.genus) : nlohmann::ordered_json()}};
  doc["load"] = {{"source_vertices", load.source_vertices},
                 {"source_faces", load.source_faces},
                 {"triangulated_polygons", load.triangulated_polygons},
                 {"welded_positions", load.welded_positions},
                 {"welded_wedges", load.welded_wedges},
                 {"unreferenced_positions", load.unreferenced_positions},
                 {"dropped_degenerate", load.dropped_degenerate},
                 {"warnings", load.warnings}};
  return doc;
}

nlohmann::ordered_json measure_json(const SurfaceDistance& distance) {
  nlohmann::ordered_json doc;
  doc["hausdorff"] = distance.symmetric.max;
  doc["hausdorff_pct"] = distance.percent(distance.symmetric.max);
  doc["diagonal"] = distance.diagonal;
  doc["symmetric"] = stats_json(distance.symmetric, distance);
  doc["a_to_b"] = stats_json(distance.a_to_b.stats, distance);
  doc["a_to_b"]["samples"] = distance.a_to_b.sample_count;
  doc["b_to_a"] = stats_json(distance.b_to_a.stats, distance);
  doc["b_to_a"]["samples"] = distance.b_to_a.sample_count;
  return doc;
}

SwitchThreshold switch_threshold(double error, double diagonal, double viewport_height_pixels,
                                 double vertical_fov_degrees) {
  SwitchThreshold t;
  if (!(error > 0)) return t;  // no error: usable at any size (coverage 0, distance 0)
  t.screen_coverage = diagonal / (error * viewport_height_pixels);
  t.distance = error * viewport_height_pixels / (2.0 * std::tan(0.5 * vertical_fov_degrees * M_PI / 180.0));
  return t;
}

bool stopped_above_target(const SimplifyResult& level) {
  const size_t target = level.target_triangles;
  return target > 0 && 100 * level.mesh.triangles.size() > 101 * target;
}

std::optional<Shortfall> find_shortfall(const SimplifyResult& level) {
  if (!stopped_above_target(level)) return std::nullopt;
  return Shortfall{level.mesh.triangles.size(), level.target_triangles, level.seam_corners,
                   analyze_topology(level.mesh)};
}

std::string shortfall_line(const Shortfall& s, const SimplifyOptions& options) {
  auto count = [](size_t n, const char* one, const char* many) { return fmt::format("{} {}", n, n == 1 ? one : many); };
  const TopologyInfo& t = s.topology;
  std::vector<std::string> held;
  if (s.seam_corners > 0)
    held.push_back(
        count(s.seam_corners, "seam corner", "seam corners") +
        (s.seam_corners == 1 ? " (a position with three or more wedges)" : " (positions with three or more wedges)"));
  if (t.genus && *t.genus > 0) held.push_back(fmt::format("genus {}", *t.genus));
  if (t.boundary_loops > 0) held.push_back(count(t.boundary_loops, "border loop", "border loops"));
  if (t.connected_components > 1) held.push_back(count(t.connected_components, "component", "components"));
  if (t.non_manifold_vertices > 0)
    held.push_back(count(t.non_manifold_vertices, "non-manifold position", "non-manifold positions") +
                   (t.non_manifold_vertices == 1 ? " (which never moves)" : " (which never move)"));
  std::string line = fmt::format(
      "stopped at {} triangles, above the target of {}: no edge left may collapse within "
      "the limits",
      s.triangles, s.target);
  for (size_t i = 0; i < held.size(); ++i) line += (i == 0 ? "; what may hold it: " : ", ") + held[i];
  const bool topology_holds =
      (t.genus && *t.genus > 0) || t.connected_components > 1 || (t.boundary_loops > 0 && !options.lock_border);
  if (topology_holds && !options.allow_topology_change) line += "; --allow-topology-change may let it go further";
  if (s.seam_corners > 0 && options.lock_seam_corners) line += "; without --lock-seam-corners it may go further";
  return line;
}

nlohmann::ordered_json level_json(const SimplifyResult& level, double accumulated_error, double seconds,
                                  const SurfaceDistance& measured, const std::optional<Shortfall>& shortfall) {
  const SwitchThreshold threshold = switch_threshold(measured.symmetric.max, measured.diagonal);
  nlohmann::ordered_json doc;
  doc["triangles"] = level.mesh.triangles.size();
  doc["vertices"] = level.mesh.positions.size();
  doc["wedges"] = level.mesh.wedge_count();
  doc["reached_error"] = level.error;
  doc["reached_error_pct"] = measured.percent(level.error);
  doc["accumulated_error"] = accumulated_error;
  doc["hausdorff"] = measure_json(measured);
  doc["switch"] = {{"screen_coverage", threshold.screen_coverage}, {"distance_at_1080p_60deg", threshold.distance}};
  doc["collapses"] = level.collapses;
  doc["passes"] = level.passes;
  doc["handles_cut"] = level.handles_cut;
  doc["tips_flattened"] = level.tips_flattened;
  doc["target_triangles"] = level.target_triangles > 0 ? nlohmann::ordered_json(level.target_triangles) : nullptr;
  doc["target_reached"] = level.target_triangles > 0 ? nlohmann::ordered_json(!shortfall) : nullptr;
  if (shortfall) {
    const TopologyInfo& t = shortfall->topology;
    doc["held_by"] = {{"seam_corners", shortfall->seam_corners},
                      {"genus", t.genus ? nlohmann::ordered_json(*t.genus) : nlohmann::ordered_json()},
                      {"boundary_loops", t.boundary_loops},
                      {"connected_components", t.connected_components},
                      {"non_manifold_vertices", t.non_manifold_vertices}};
  }
  doc["simplify_seconds"] = seconds;
  return doc;
}

}  // namespace meshlod
