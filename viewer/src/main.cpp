// meshlod-view: error maps of an LOD chain, in a window or rendered to PNG files. Every failure
// is one line, "meshlod-view: <file>: <problem>", with the exit codes of meshlod (reports.h).
#include "meshlod/reports.h"
#include "meshlod/viewer.h"

#include <fmt/format.h>
#include <tbb/global_control.h>
#include <CLI/CLI.hpp>

#include <cstdlib>
#include <memory>

namespace {

using namespace meshlod;

struct Arguments {
  std::vector<std::string> inputs;
  std::string original, direction = "lod", view = "front", size = "1800x900";
  std::string screenshot, montage;
  double range = 0;
  size_t level = 1;  // 1-based, as the files are named
  size_t samples = ResampleOptions{}.target_points;
  int threads = 0;
  DisplayToggles toggles;
};

// "WxH" in pixels.
std::pair<int, int> parse_size(const std::string& text) {
  int w = 0, h = 0;
  char x = 0, rest = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &rest) != 3 || (x != 'x' && x != 'X'))
    throw UsageError("", "--size takes WIDTHxHEIGHT in pixels, not '" + text + "'");
  return {w, h};
}

void run(const Arguments& args) {
  SessionOptions session_options;
  session_options.direction = args.direction == "original" ? ErrorDirection::original : ErrorDirection::lod;
  session_options.range_max = args.range;
  session_options.resample.target_points = args.samples;
  RenderOptions render;
  std::tie(render.width, render.height) = parse_size(args.size);
  render.view = parse_view_direction(args.view);
  render.toggles = args.toggles;
  const ViewerInputs inputs = resolve_viewer_inputs(args.inputs, args.original);
  if (args.level < 1 || args.level > inputs.levels.size())
    throw UsageError("", fmt::format("--level must be from 1 to {}", inputs.levels.size()));
  render.level = args.level - 1;
  // VTK's X11 render windows need a display even off screen.
  if (!std::getenv("DISPLAY") || !*std::getenv("DISPLAY"))
    throw UsageError("", "no X display (DISPLAY is not set): run it under xvfb-run -a for --screenshot and --montage");

  const ViewerSession session = open_session(inputs, session_options);
  if (!args.screenshot.empty()) write_png(render_level(session, render), args.screenshot);
  if (!args.montage.empty()) {
    MontageOptions montage;
    montage.view = render.view;
    write_png(render_montage(session, montage), args.montage);
  }
  if (args.screenshot.empty() && args.montage.empty()) run_viewer_window(session, render);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "meshlod-view: per-level error maps of an LOD chain on one fixed colour scale\n"
      "  meshlod-view ORIGINAL LOD1 [LOD2 ...]\n"
      "  meshlod-view CHAIN_DIR          (a `meshlod chain` output directory)"};
  app.set_version_flag("--version", "meshlod-view 0.1.0");
  Arguments args;
  app.add_option("INPUTS", args.inputs, "Original then levels, a chain directory, a build report or an MSFT_lod GLB")
      ->required();
  app.add_option("--original", args.original,
                 "The original mesh (when the chain report lacks it, or with only LOD files)");
  app.add_option("--direction", args.direction, "lod: error on each level; original: on the original (default lod)")
      ->check(CLI::IsMember({"lod", "original"}));
  app.add_option("--range", args.range, "Top of the colour range in model units (default: the chain's maximum)")
      ->check(CLI::Range(0.0, 1e30));
  app.add_option("--samples", args.samples, "Error-map points per surface (default 400000)")
      ->check(CLI::Range(size_t(1), size_t(100000000)));
  app.add_option("--screenshot", args.screenshot, "Render the level off screen to this PNG and exit");
  app.add_option("--montage", args.montage, "Render every level's error map to this PNG and exit");
  app.add_option("--size", args.size, "Window or screenshot size WIDTHxHEIGHT (default 1800x900)");
  app.add_option("--level", args.level, "Level shown first, from 1 (default 1)");
  app.add_option("--view", args.view, "front, back, left, right, top, bottom or iso (default front)");
  app.add_flag("--wireframe", args.toggles.wireframe, "Start with wireframe meshes");
  app.add_flag("--baked", args.toggles.baked_appearance, "Start with the baked base colour and normal maps (PBR)");
  app.add_option("--threads", args.threads, "Worker threads, 0 = all cores (default 0)")->check(CLI::Range(0, 1024));
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    fmt::print(stderr, "meshlod-view: {} (see --help)\n", e.what());
    return exit_bad_usage;
  }
  try {
    std::unique_ptr<tbb::global_control> limit;
    if (args.threads > 0)
      limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, args.threads);
    run(args);
    return exit_success;
  } catch (const UsageError& e) {
    fmt::print(stderr, "meshlod-view: {}\n", e.what());
    return exit_bad_usage;
  } catch (const InputError& e) {
    fmt::print(stderr, "meshlod-view: {}\n", e.what());
    return exit_bad_input;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "meshlod-view: out of memory\n");
    return exit_internal_error;
  } catch (const std::exception& e) {
    fmt::print(stderr, "meshlod-view: internal error: {}\n", e.what());
    return exit_internal_error;
  }
}
