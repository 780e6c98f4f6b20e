// The meshlod command line: a table of subcommands over the library calls. Every failure is
// one line, "meshlod <command>: <file>: <problem>", and a documented exit code (reports.h).
#include "build_command.h"
#include "meshlod/bake_files.h"
#include "meshlod/repair.h"
#include "meshlod/reports.h"
#include "meshlod/topology.h"

#include <fmt/format.h>
#include <tbb/global_control.h>
#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <limits>
#include <memory>

namespace {

using namespace meshlod;

struct Command {
  const char* name;
  const char* help;
  std::function<void(CLI::App&)> add_options;  // registers options on the subcommand
  std::function<void()> run;
};

// Options that several subcommands share.
struct CommonOptions {
  bool json = false;
  int threads = 0;  // 0: all cores
};

void print_info_text(const nlohmann::ordered_json& info) {
  const auto& topo = info["topology"];
  const auto& box = info["bounding_box"];
  fmt::print("{}\n", info["file"].get<std::string>());
  fmt::print("  triangles {}  vertices {}  wedges {}\n", info["triangles"].get<size_t>(),
             info["vertices"].get<size_t>(), info["wedges"].get<size_t>());
  std::string attributes;
  for (const auto& a : info["attributes"]) attributes += " " + a.get<std::string>();
  fmt::print("  attributes:{}  materials {}\n", attributes.empty() ? " none" : attributes, info["materials"].size());
  fmt::print("  bounding box [{:.6g} {:.6g} {:.6g}] - [{:.6g} {:.6g} {:.6g}]  diagonal {:.6g}\n",
             box["min"][0].get<double>(), box["min"][1].get<double>(), box["min"][2].get<double>(),
             box["max"][0].get<double>(), box["max"][1].get<double>(), box["max"][2].get<double>(),
             box["diagonal"].get<double>());
  fmt::print("  components {}  boundary edges {} in {} loops  non-manifold edges {} vertices {}\n",
             topo["connected_components"].get<size_t>(), topo["boundary_edges"].get<size_t>(),
             topo["boundary_loops"].get<size_t>(), topo["non_manifold_edges"].get<size_t>(),
             topo["non_manifold_vertices"].get<size_t>());
  fmt::print("  degenerate faces {}  duplicate faces {}  inconsistently oriented edges {}  genus {}\n",
             topo["degenerate_faces"].get<size_t>(), topo["duplicate_faces"].get<size_t>(),
             topo["inconsistently_oriented_edges"].get<size_t>(),
             topo["genus"].is_null() ? std::string("undefined") : std::to_string(topo["genus"].get<long>()));
  const auto& load = info["load"];
  fmt::print("  loading welded {} positions and {} wedges, dropped {} unreferenced positions\n",
             load["welded_positions"].get<size_t>(), load["welded_wedges"].get<size_t>(),
             load["unreferenced_positions"].get<size_t>());
  for (const auto& w : load["warnings"]) fmt::print("  warning: {}\n", w.get<std::string>());
}

void print_measure_text(const nlohmann::ordered_json& m) {
  fmt::print("Hausdorff distance {:.6g} ({:.4f}% of the diagonal {:.6g})\n", m["hausdorff"].get<double>(),
             m["hausdorff_pct"].get<double>(), m["diagonal"].get<double>());
  for (const char* key : {"a_to_b", "b_to_a", "symmetric"}) {
    const auto& s = m[key];
    fmt::print("  {:<9}  max {:.6g} ({:.4f}%)  mean {:.6g} ({:.4f}%)  rms {:.6g} ({:.4f}%)\n", key,
               s["max"].get<double>(), s["max_pct"].get<double>(), s["mean"].get<double>(), s["mean_pct"].get<double>(),
               s["rms"].get<double>(), s["rms_pct"].get<double>());
  }
}

AtlasChoice atlas_choice(const std::string& name) {
  return name == "keep"        ? AtlasChoice::keep
         : name == "triangles" ? AtlasChoice::triangles
         : name == "charts"    ? AtlasChoice::charts
                               : AtlasChoice::automatic;
}

// A real-valued option within bounds, said in the message as `range` ("in (0, 1]"). CLI11's
// own Range lets NaN through and prints an open bound as 1.79e308 in full.
CLI::Validator number(double low, double high, bool low_included, const std::string& range) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        double value = 0;
        const bool parsed = CLI::detail::lexical_cast(text, value);
        const bool above = low_included ? value >= low : value > low;
        if (parsed && std::isfinite(value) && above && value <= high) return {};
        return "'" + text + "' must be a number " + range;
      },
      range);
}
constexpr double kUnbounded = std::numeric_limits<double>::max();

// --levels or --errors, at most one: the chain's levels.
void add_level_options(CLI::App& sub, std::vector<double>& ratios, std::vector<double>& errors) {
  auto* levels = sub.add_option_group("levels", "At most one level list (default: halve down to 1%)");
  levels->add_option("--levels", ratios, "Triangle ratios of the original, decreasing (0.5,0.25,...)")->delimiter(',');
  levels->add_option("--errors", errors, "Error bounds as fractions of the diagonal, increasing")->delimiter(',');
  levels->require_option(0, 1);
}

// "--weights normal=W,uv=W,color=W": every name known, every value finite and >= 0.
// Scans with duplicate faces or non-manifold spots are repaired before simplification (the
// simplifier would have to leave those spots as they are); what changed is said on stdout.
// The simplifier's switches that simplify, chain and build share.
void add_simplify_flags(CLI::App& sub, SimplifyOptions& options) {
  sub.add_flag("--lock-border", options.lock_border, "Open borders do not move");
  sub.add_flag("--lock-seam-corners", options.lock_seam_corners,
               "Positions where three or more UV charts or normal seams meet do not move (otherwise they move "
               "along a seam, their other charts' texture stretching over them)");
  sub.add_option("--fit", options.fit_iterations,
                 "Rounds of fitting the vertices to the input surface after simplifying (default 0)")
      ->check(CLI::Range(0, 100));
  sub.add_flag("--allow-topology-change", options.allow_topology_change,
               "Where collapses go no further: cut thin handles, flatten pinched tips, close holes shrunk to a "
               "triangle and remove small components");
}

RepairReport repair_and_tell(const std::string& file, Mesh& mesh) {
  const RepairReport repair = repair_mesh(mesh);
  for (const std::string& line : repair.lines()) fmt::print("{}: repaired: {}\n", file, line);
  return repair;
}

void apply_weights(const std::vector<std::string>& items, SimplifyOptions& options) {
  for (const std::string& item : items) {
    const size_t eq = item.find('=');
    const std::string name = item.substr(0, eq);
    double* target = name == "normal"  ? &options.normal_weight
                     : name == "uv"    ? &options.uv_weight
                     : name == "color" ? &options.color_weight
                                       : nullptr;
    if (!target || eq == std::string::npos) throw UsageError("", "--weights takes normal=W, uv=W and color=W");
    char* end = nullptr;
    const double value = std::strtod(item.c_str() + eq + 1, &end);
    if (*end != '\0' || end == item.c_str() + eq + 1 || !(value >= 0) || !std::isfinite(value))
      throw UsageError("", "--weights: '" + item + "' needs a finite value >= 0");
    *target = value;
  }
}

int run(int argc, char** argv) {
  CLI::App app{"meshlod: quadric simplification LOD chains with appearance-preserving attribute transfer"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "meshlod 0.1.0");
  CommonOptions common;

  std::string info_path;
  std::string simplify_in, simplify_out, report_path;
  double ratio = 0, error_relative = 0, error_absolute = 0;
  size_t target_triangles = 0;
  SimplifyOptions simplify_options;
  std::string chain_in, chain_out, chain_format;
  std::vector<double> chain_ratios, chain_errors;
  std::vector<std::string> attribute_weights;
  std::string measure_a, measure_b;
  MeasureOptions measure_options;
  BuildArguments build;
  build.options.bake.size = 1024;
  bool no_timings = false;
  std::vector<std::string> build_bake_maps;
  std::string build_atlas = "auto";
  BakeFilesOptions bake_options;
  std::vector<std::string> bake_maps;
  std::string bake_space = "tangent", bake_atlas = "auto", bake_format = "png", bake_filter = "box";
  int bake_bits = 8;

  const std::vector<Command> commands = {
      {"info", "Counts, attributes, bounds and topology of a mesh file",
       [&](CLI::App& sub) {
         sub.add_option("FILE", info_path, "Mesh file (OBJ, PLY, OFF, STL, glTF, GLB)")->required();
         sub.add_flag("--json", common.json, "Print JSON instead of text");
       },
       [&] {
         LoadReport load;
         LoadOptions options;
         const Mesh mesh = load_mesh(info_path, options, &load);
         const auto info = info_json(info_path, mesh, load, analyze_topology(mesh));
         if (common.json)
           std::cout << info.dump(2) << "\n";
         else
           print_info_text(info);
       }},
      {"measure", "Metro-style symmetric Hausdorff distance between two meshes",
       [&](CLI::App& sub) {
         sub.add_option("A", measure_a, "Reference mesh (its diagonal scales the percentages)")->required();
         sub.add_option("B", measure_b, "Mesh to compare")->required();
         sub.add_option("--samples-per-face", measure_options.samples_per_face,
                        "Area samples per surface, as a multiple of the larger face count (default 10)")
             ->check(number(0, 1000, true, "in [0, 1000]"));
         sub.add_option("--seed", measure_options.seed, "Sampling seed (default 1)");
         sub.add_option("--threads", common.threads, "Worker threads, 0 = all cores (default 0)")
             ->check(CLI::Range(0, 1024));
         sub.add_flag("--json", common.json, "Print JSON instead of text");
       },
       [&] {
         const Mesh a = load_mesh(measure_a);
         const Mesh b = load_mesh(measure_b);
         const auto result = measure_json(measure_distance(a, b, measure_options));
         if (common.json)
           std::cout << result.dump(2) << "\n";
         else
           print_measure_text(result);
       }},
      {"simplify", "Simplify a mesh to a triangle count, a ratio or an error bound",
       [&](CLI::App& sub) {
         sub.add_option("IN", simplify_in, "Input mesh")->required();
         sub.add_option("OUT", simplify_out, "Output mesh (.glb, .ply or .obj)")->required();
         auto* stop = sub.add_option_group("stop", "Exactly one stop condition");
         stop->add_option("--ratio", ratio, "Keep this fraction of the triangles, in (0, 1]")
             ->check(number(0, 1, false, "in (0, 1]"));
         stop->add_option("--triangles", target_triangles, "Stop at this many triangles (>= 1)")
             ->check(CLI::Range(size_t(1), size_t(UINT32_MAX)));
         stop->add_option("--error", error_relative,
                          "Stop before the error exceeds this fraction of the diagonal (e.g. 0.001)")
             ->check(number(0, kUnbounded, false, "above 0"));
         stop->add_option("--error-abs", error_absolute, "Stop before the error exceeds this distance, in model units")
             ->check(number(0, kUnbounded, false, "above 0"));
         stop->require_option(1);
         add_simplify_flags(sub, simplify_options);
         sub.add_option("--weights", attribute_weights,
                        "Attribute weights, e.g. normal=0.001,uv=0.01,color=0.001 (cost of one unit of change "
                        "relative to one bounding-box diagonal of geometric error)")
             ->delimiter(',');
         sub.add_option("--threads", common.threads, "Worker threads, 0 = all cores (default 0)")
             ->check(CLI::Range(0, 1024));
         sub.add_option("--report", report_path,
                        "Write a JSON report of the level (with measured Hausdorff distances)");
       },
       [&] {
         if (ratio == 0 && target_triangles == 0 && error_relative == 0 && error_absolute == 0)
           throw UsageError("", "--ratio must be above 0");
         Mesh mesh = load_mesh(simplify_in);
         const RepairReport repair = repair_and_tell(simplify_in, mesh);
         SimplifyOptions options = simplify_options;
         apply_weights(attribute_weights, options);
         const double diagonal = bounding_box(mesh).diagonal();
         if (ratio > 0)
           options.target_triangles = std::max<size_t>(1, size_t(std::llround(ratio * mesh.triangles.size())));
         if (target_triangles > 0) options.target_triangles = target_triangles;
         if (error_relative > 0) options.max_error = error_relative * diagonal;
         if (error_absolute > 0) options.max_error = error_absolute;
         const auto start = std::chrono::steady_clock::now();
         const SimplifyResult result = simplify(mesh, options);
         const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
         check_no_new_non_manifold(analyze_topology(mesh), result.mesh, simplify_out);
         const std::optional<Shortfall> shortfall = find_shortfall(result);
         save_mesh(result.mesh, simplify_out);
         if (!report_path.empty()) {
           nlohmann::ordered_json report;
           report["input"] = {{"file", simplify_in},
                              {"triangles", mesh.triangles.size()},
                              {"vertices", mesh.positions.size()},
                              {"diagonal", diagonal},
                              {"repairs", repair.lines()}};
           report["level"] = level_json(result, result.error, seconds, measure_distance(mesh, result.mesh), shortfall);
           write_file_atomically(report_path, report.dump(2) + "\n");
         }
         fmt::print("{} -> {}: {} -> {} triangles, error {:.4g} ({:.4f}% of the diagonal), {:.3f} s\n", simplify_in,
                    simplify_out, mesh.triangles.size(), result.mesh.triangles.size(), result.error,
                    100.0 * result.relative_error, seconds);
         std::fflush(stdout);  // the warning after the line it is about, also through a pipe
         if (shortfall) fmt::print(stderr, "{}: warning: {}\n", simplify_out, shortfall_line(*shortfall, options));
       }},
      {"chain", "Build an LOD chain, one file per level, and a JSON report",
       [&](CLI::App& sub) {
         sub.add_option("IN", chain_in, "Input mesh")->required();
         sub.add_option("OUTDIR", chain_out, "Output directory (created if missing)")->required();
         add_level_options(sub, chain_ratios, chain_errors);
         sub.add_option("--format", chain_format, "Level file format: glb, ply or obj (default glb)")
             ->check(CLI::IsMember({"glb", "ply", "obj"}));
         add_simplify_flags(sub, simplify_options);
         sub.add_option("--weights", attribute_weights, "Attribute weights, as for simplify")->delimiter(',');
         sub.add_option("--threads", common.threads, "Worker threads, 0 = all cores (default 0)")
             ->check(CLI::Range(0, 1024));
         sub.add_option("--report", report_path, "Report path (default OUTDIR/report.json)");
       },
       [&] {
         std::vector<LevelTarget> targets;
         for (double r : chain_ratios) targets.push_back({r, 0});
         for (double e : chain_errors) targets.push_back({0, e});
         if (targets.empty()) targets = halving_levels(0.01);
         check_levels(targets);  // bad usage is reported before any file is read
         apply_weights(attribute_weights, simplify_options);
         Mesh mesh = load_mesh(chain_in);
         const RepairReport repair = repair_and_tell(chain_in, mesh);
         const std::vector<ChainLevel> chain = simplify_chain(mesh, targets, simplify_options);
         const std::string ext = chain_format.empty() ? "glb" : chain_format;
         // Every level is checked before any is written (save_mesh checks indices and values).
         const TopologyInfo input_topology = analyze_topology(mesh);
         for (size_t i = 0; i < chain.size(); ++i)
           check_no_new_non_manifold(input_topology, chain[i].result.mesh,
                                     fmt::format("{}/lod{}.{}", chain_out, i + 1, ext));
         std::filesystem::create_directories(chain_out);
         nlohmann::ordered_json report;
         report["input"] = {{"file", chain_in},
                            {"triangles", mesh.triangles.size()},
                            {"vertices", mesh.positions.size()},
                            {"diagonal", bounding_box(mesh).diagonal()},
                            {"repairs", repair.lines()}};
         report["levels"] = nlohmann::ordered_json::array();
         for (size_t i = 0; i < chain.size(); ++i) {
           const std::string file = fmt::format("{}/lod{}.{}", chain_out, i + 1, ext);
           save_mesh(chain[i].result.mesh, file);
           const std::optional<Shortfall> shortfall = find_shortfall(chain[i].result);
           nlohmann::ordered_json level = level_json(chain[i].result, chain[i].accumulated_error, chain[i].seconds,
                                                     measure_distance(mesh, chain[i].result.mesh), shortfall);
           level["file"] = file;
           report["levels"].push_back(level);
           fmt::print("lod{}: {} triangles, Hausdorff {:.4f}% of the diagonal, {:.3f} s\n", i + 1,
                      chain[i].result.mesh.triangles.size(), level["hausdorff"]["hausdorff_pct"].get<double>(),
                      chain[i].seconds);
           std::fflush(stdout);  // the warning after the line it is about, also through a pipe
           if (shortfall) fmt::print(stderr, "{}: warning: {}\n", file, shortfall_line(*shortfall, simplify_options));
         }
         write_file_atomically(report_path.empty() ? chain_out + "/report.json" : report_path, report.dump(2) + "\n");
       }},
      {"build", "Build an engine-ready LOD asset: chain, measure, GLB with MSFT_lod, JSON report",
       [&](CLI::App& sub) {
         sub.add_option("IN", build.inputs, "Input meshes (OBJ, PLY, OFF, STL, glTF, GLB)");
         sub.add_option("-o,--output", build.output, "Output GLB (one input)");
         sub.add_option("--outdir", build.outdir, "Output directory: one GLB per input, named after it");
         sub.add_option("--manifest", build.manifest,
                        "JSON list of {\"input\": ..., \"output\": ...} (paths relative to it)");
         add_level_options(sub, chain_ratios, chain_errors);
         sub.add_option("--report", build.report, "Report path (one input; default OUT.report.json)");
         sub.add_flag("--split", build.split, "One GLB per level: OUT_LOD0.glb, OUT_LOD1.glb, ...");
         add_simplify_flags(sub, simplify_options);
         sub.add_option("--weights", attribute_weights, "Attribute weights, as for simplify")->delimiter(',');
         sub.add_option("--viewport-height", build.options.viewport_height_pixels,
                        "Viewport height in pixels the screen coverages are computed for (default 1080)")
             ->check(number(1, 1e6, true, "in [1, 1000000]"));
         sub.add_flag("--no-timings", no_timings, "Leave the seconds out of the report (byte-identical reports)");
         sub.add_option("--jobs", build.jobs, "Assets built at the same time (default 1)")->check(CLI::Range(1, 1024));
         sub.add_option("--threads", common.threads, "Worker threads, 0 = all cores (default 0)")
             ->check(CLI::Range(0, 1024));
         sub.add_flag("--quiet", build.quiet, "No progress and no table");
         CLI::Option* bake_option =
             sub.add_option("--bake", build_bake_maps, "Maps to bake onto every level below LOD0: normal, color")
                 ->delimiter(',')
                 ->check(CLI::IsMember({"normal", "color"}));
         sub.add_flag("--compress", build.options.compress,
                      "Also embed each baked map block-compressed with its mip chain (DDS: BC5 normals, BC1/BC3 "
                      "colour) through MSFT_texture_dds, the PNG kept as the fallback")
             ->needs(bake_option);
         sub.add_option("--texture-size", build.options.bake.size,
                        "Baked map width and height, 16..8192 (default 1024)")
             ->check(CLI::Range(16, 8192));
         sub.add_option("--atlas", build_atlas,
                        "UVs to bake into: auto (default: the input's while they lie in [0,1] and let each level reach "
                        "its target, or a colour texture needs them; else charts), keep, charts or triangles")
             ->check(CLI::IsMember({"auto", "keep", "charts", "triangles"}));
       },
       [&] {
         for (double r : chain_ratios) build.options.levels.push_back({r, 0});
         for (double e : chain_errors) build.options.levels.push_back({0, e});
         apply_weights(attribute_weights, simplify_options);
         build.options.simplify = simplify_options;
         build.options.timings = !no_timings;
         auto wants = [&](const char* map) {
           return std::count(build_bake_maps.begin(), build_bake_maps.end(), map) > 0;
         };
         build.options.bake_normal = wants("normal");
         build.options.bake_color = wants("color");
         build.options.atlas = atlas_choice(build_atlas);
         run_build(build);
       }},
      {"bake", "Bake the original's normals, colours and texture into maps over an LOD (Cignoni 1998)",
       [&](CLI::App& sub) {
         sub.add_option("ORIGINAL", bake_options.original_path, "The high-resolution mesh")->required();
         sub.add_option("LOD", bake_options.lod_path, "The simplified mesh of the same object")->required();
         sub.add_option("-o,--output", bake_options.output_directory, "Output directory (created if missing)")
             ->required();
         sub.add_option("--maps", bake_maps,
                        "Maps to bake: normal, color, displacement (default normal,color; color only when the "
                        "original has vertex colours or a texture)")
             ->delimiter(',')
             ->check(CLI::IsMember({"normal", "color", "displacement"}));
         sub.add_option("--size", bake_options.bake.size, "Texture width and height, 16..8192 (default 2048)")
             ->check(CLI::Range(16, 8192));
         sub.add_option("--supersample", bake_options.bake.supersample, "N x N samples per texel, 1..8 (default 2)")
             ->check(CLI::Range(1, 8));
         sub.add_option("--filter", bake_filter,
                        "How a texel weighs its samples: box (over the texel) or tent (over the 2x2 texels round "
                        "it, weights falling off linearly) (default box)")
             ->check(CLI::IsMember({"box", "tent"}));
         sub.add_option("--space", bake_space,
                        "Normal map space: tangent (MikkTSpace, glTF) or object (default tangent)")
             ->check(CLI::IsMember({"tangent", "object"}));
         sub.add_option("--atlas", bake_atlas,
                        "UVs to bake into: keep (the LOD's own), charts (LSCM charts), triangles (per-triangle "
                        "packing) or auto (keep when the LOD has UVs in [0,1], else charts; default)")
             ->check(CLI::IsMember({"auto", "keep", "charts", "triangles"}));
         sub.add_option("--max-distance", bake_options.bake.max_distance,
                        "Ray reach along the LOD normal, model units (default: 2x the estimated Hausdorff distance)")
             ->check(number(0, kUnbounded, false, "above 0"));
         sub.add_option("--bits", bake_bits, "PNG bits per channel: 8 (dithered) or 16 (default 8)")
             ->check(CLI::IsMember({8, 16}));
         sub.add_option("--format", bake_format, "Map file format: png or exr (half float) (default png)")
             ->check(CLI::IsMember({"png", "exr"}));
         sub.add_flag("--uv-transfer", bake_options.uv_transfer,
                      "Also write lod_uv_transfer.glb: the LOD with the original's UVs and textures");
         sub.add_flag("--compress", bake_options.compress,
                      "Also write normal.dds (BC5) and color.dds (BC1/BC3) with their mip chains, referenced from "
                      "lod.glb through MSFT_texture_dds");
         sub.add_option("--threads", common.threads, "Worker threads, 0 = all cores (default 0)")
             ->check(CLI::Range(0, 1024));
       },
       [&] {
         BakeFilesOptions options = bake_options;
         options.color_only_if_available = bake_maps.empty();
         if (bake_maps.empty()) bake_maps = {"normal", "color"};
         auto wants = [&](const char* name) { return std::count(bake_maps.begin(), bake_maps.end(), name) > 0; };
         options.bake.bake_normal = wants("normal");
         options.bake.bake_color = wants("color");
         options.bake.bake_displacement = wants("displacement");
         options.bake.normal_space = bake_space == "object" ? NormalSpace::object : NormalSpace::tangent;
         options.bake.filter = bake_filter == "tent" ? SampleFilter::tent : SampleFilter::box;
         options.atlas = atlas_choice(bake_atlas);
         options.bits = bake_format == "exr" ? ImageBits::half_float
                        : bake_bits == 16    ? ImageBits::uint16
                                             : ImageBits::uint8;
         const BakeFilesResult result = bake_files(options);
         const double samples = std::max<double>(1, double(result.stats.samples));
         fmt::print(
             "{} -> {}: {} atlas, {} samples ({:.1f}% ray hits, {:.1f}% closest-point fallbacks, {:.2f}% misses), "
             "{:.2f} s\n",
             options.lod_path, options.output_directory, result.atlas, result.stats.samples,
             100.0 * result.stats.ray_hits / samples, 100.0 * result.stats.fallbacks / samples,
             100.0 * result.stats.misses / samples, result.total_seconds);
       }},
  };

  std::vector<CLI::App*> subcommands;
  for (const Command& command : commands) {
    CLI::App* sub = app.add_subcommand(command.name, command.help);
    command.add_options(*sub);
    subcommands.push_back(sub);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::string command = "meshlod";
    for (size_t i = 0; i < commands.size(); ++i)
      if (subcommands[i]->parsed()) command += std::string(" ") + commands[i].name;
    fmt::print(stderr, "{}: {} (see --help)\n", command, e.what());
    return exit_bad_usage;
  }

  for (size_t i = 0; i < commands.size(); ++i) {
    if (!subcommands[i]->parsed()) continue;
    const std::string prefix = std::string("meshlod ") + commands[i].name;
    try {
      std::unique_ptr<tbb::global_control> limit;
      if (common.threads > 0)
        limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, common.threads);
      commands[i].run();
      return exit_success;
    } catch (const UsageError& e) {
      fmt::print(stderr, "{}: {}\n", prefix, e.what());
      return exit_bad_usage;
    } catch (const InputError& e) {
      fmt::print(stderr, "{}: {}\n", prefix, e.what());
      return exit_bad_input;
    } catch (const std::bad_alloc&) {
      fmt::print(stderr, "{}: out of memory\n", prefix);
      return exit_internal_error;
    } catch (const std::exception& e) {
      fmt::print(stderr, "{}: internal error: {}\n", prefix, e.what());
      return exit_internal_error;
    }
  }
  return exit_bad_usage;
}

}  // namespace

int main(int argc, char** argv) {
  return run(argc, argv);
}
