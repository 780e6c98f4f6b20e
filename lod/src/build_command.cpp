#include "build_command.h"

#include "meshlod/reports.h"

#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>

namespace meshlod {

namespace {

namespace fs = std::filesystem;

struct Job {
  std::string input, output, report;
};

std::vector<Job> jobs_of(const BuildArguments& a) {
  const int ways = !a.output.empty() + !a.outdir.empty() + !a.manifest.empty();
  if (ways != 1) throw UsageError("", "give exactly one of -o OUT.glb, --outdir DIR and --manifest FILE");
  std::vector<Job> jobs;
  if (!a.manifest.empty()) {
    if (!a.inputs.empty()) throw UsageError(a.manifest, "a manifest lists the inputs: give no others");
    std::ifstream in(a.manifest);
    if (!in) throw InputError(a.manifest, "cannot open the manifest");
    nlohmann::json list;
    try {
      list = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(a.manifest, std::string("not valid JSON: ") + e.what());
    }
    if (!list.is_array()) throw InputError(a.manifest, "expected a list of {\"input\": ..., \"output\": ...}");
    const fs::path base = fs::path(a.manifest).parent_path();
    for (const auto& item : list) {
      if (!item.is_object() || !item.contains("input") || !item.contains("output") || !item["input"].is_string() ||
          !item["output"].is_string())
        throw InputError(a.manifest, "every entry needs string fields \"input\" and \"output\"");
      jobs.push_back({(base / item["input"].get<std::string>()).string(),
                      (base / item["output"].get<std::string>()).string(), ""});
    }
  } else {
    if (a.inputs.empty()) throw UsageError("", "no input given");
    if (!a.output.empty() && a.inputs.size() != 1) throw UsageError("", "-o takes one input; use --outdir for several");
    for (const std::string& input : a.inputs)
      jobs.push_back(
          {input,
           a.output.empty() ? (fs::path(a.outdir) / (fs::path(input).stem().string() + ".glb")).string() : a.output,
           ""});
  }
  if (!a.report.empty() && jobs.size() != 1) throw UsageError("", "--report takes one input");
  for (Job& job : jobs) {
    if (file_extension(job.output) != "glb") throw UsageError(job.output, "the output must be a .glb file");
    job.report = !a.report.empty() ? a.report : (fs::path(job.output).replace_extension(".report.json")).string();
  }
  return jobs;
}

// The human-readable summary of one asset.
std::string table(const BuiltAsset& asset, const std::vector<std::string>& outputs) {
  std::string text = fmt::format("{} -> {}\n", asset.input, fmt::join(outputs, ", "));
  for (const std::string& line : asset.repair.lines()) text += fmt::format("  repaired: {}\n", line);
  text += fmt::format("  {:<5} {:>10} {:>10} {:>12} {:>10} {:>10}\n", "level", "triangles", "vertices", "Hausdorff %",
                      "RMS %", "coverage");
  text += fmt::format("  {:<5} {:>10} {:>10} {:>12} {:>10} {:>10.4f}\n", "LOD0", asset.original.triangles.size(),
                      asset.original.positions.size(), "-", "-", asset.screen_coverage[0]);
  for (size_t i = 0; i < asset.levels.size(); ++i) {
    const BuiltLevel& level = asset.levels[i];
    const double rms = std::max(level.measured.a_to_b.stats.rms, level.measured.b_to_a.stats.rms);
    text += fmt::format("  {:<5} {:>10} {:>10} {:>12.4f} {:>10.5f} {:>10.4f}\n", fmt::format("LOD{}", i + 1),
                        level.result.mesh.triangles.size(), level.result.mesh.positions.size(),
                        level.measured.percent(level.measured.symmetric.max), level.measured.percent(rms),
                        asset.screen_coverage[i + 1]);
  }
  return text;
}

// A line on stderr for each level that stopped above its triangle target. Where a baked level
// kept UV seams that may hold it, what would let build_chain simplify it without them: a new
// atlas, or with `auto` a colour map to replace the texture the UVs are kept for.
std::string shortfall_warnings(const BuiltAsset& asset, const BuildOptions& options) {
  const bool baked = options.bake_normal || options.bake_color;
  std::string text;
  for (size_t i = 0; i < asset.levels.size(); ++i) {
    const BuiltLevel& level = asset.levels[i];
    if (!level.shortfall) continue;
    std::string line = shortfall_line(*level.shortfall, options.simplify);
    if (baked && level.atlas == "keep" && level.shortfall->seam_corners > 0) {
      if (options.atlas == AtlasChoice::keep)
        line += "; --atlas charts may let it go further (it simplifies without the UV seams)";
      else if (options.atlas == AtlasChoice::automatic && !options.bake_color)
        line += "; --bake normal,color may let it go further (its colour map replaces the texture)";
    }
    text += fmt::format("{}: warning: LOD{} {}\n", asset.input, i + 1, line);
  }
  return text;
}

}  // namespace

void run_build(const BuildArguments& arguments) {
  if (arguments.jobs < 1) throw UsageError("", "--jobs must be at least 1");
  check_levels(arguments.options.levels.empty() ? halving_levels(0.01) : arguments.options.levels);
  const std::vector<Job> jobs = jobs_of(arguments);
  const bool show_progress = !arguments.quiet && isatty(STDERR_FILENO) && jobs.size() == 1;

  struct Outcome {
    std::string text, warnings, error;
    bool bad_input = false;
    std::exception_ptr exception;
  };
  std::vector<Outcome> outcomes(jobs.size());
  std::mutex progress_mutex;
  tbb::task_arena arena(static_cast<int>(std::min<size_t>(arguments.jobs, 1024)));
  arena.execute([&] {
    tbb::parallel_for(size_t(0), jobs.size(), [&](size_t j) {
      const Job& job = jobs[j];
      Outcome& outcome = outcomes[j];
      try {
        Progress progress;
        if (show_progress)
          progress = [&](const std::string& stage, double done) {
            const std::lock_guard<std::mutex> lock(progress_mutex);
            fmt::print(stderr, "\r{:>3.0f}% {:<20}", 100 * done, stage);
            if (done >= 1) fmt::print(stderr, "\r{:<26}\r", "");
          };
        // A glTF with several primitives keeps its structure, one chain per primitive; any other
        // input is one mesh.
        std::optional<BuiltScene> scene = build_scene(job.input, arguments.options, progress);
        std::optional<BuiltAsset> asset;
        if (!scene) asset = build_asset(job.input, arguments.options, progress);
        const std::vector<std::string> outputs = scene ? scene_outputs(*scene, job.output, arguments.split)
                                                       : asset_outputs(*asset, job.output, arguments.split);
        const std::string report = (scene ? build_scene_report(*scene, arguments.options, outputs)
                                          : build_report(*asset, arguments.options, outputs))
                                       .dump(2) +
                                   "\n";
        for (const std::string& output : outputs)
          if (!fs::path(output).parent_path().empty()) fs::create_directories(fs::path(output).parent_path());
        if (scene) {
          write_scene(*scene, outputs);
          for (const std::vector<BuiltAsset>& chains : scene->primitives)
            for (const BuiltAsset& chain : chains) {
              outcome.text += table(chain, outputs);
              outcome.warnings += shortfall_warnings(chain, arguments.options);
            }
        } else {
          write_asset(*asset, outputs);
          outcome.text = table(*asset, outputs);
          outcome.warnings = shortfall_warnings(*asset, arguments.options);
        }
        write_file_atomically(job.report, report);
      } catch (const Error& e) {  // bad input or options: the message names the file
        outcome.error = e.what(), outcome.bad_input = true, outcome.exception = std::current_exception();
      } catch (const std::exception& e) {
        outcome.error = job.input + ": internal error: " + e.what();
        outcome.exception = std::make_exception_ptr(std::runtime_error(job.input + ": " + e.what()));
      }
    });
  });

  // One asset: its error is the command's, printed once by the caller.
  if (jobs.size() == 1 && outcomes[0].exception) std::rethrow_exception(outcomes[0].exception);
  size_t failed = 0;
  bool all_bad_input = true;
  for (const Outcome& outcome : outcomes) {
    if (outcome.error.empty()) {
      if (!arguments.quiet) fmt::print("{}", outcome.text);
      std::fflush(stdout);  // the warnings after the table they are about, also through a pipe
      fmt::print(stderr, "{}", outcome.warnings);
      continue;
    }
    ++failed;
    all_bad_input &= outcome.bad_input;
    fmt::print(stderr, "meshlod build: {}\n", outcome.error);
  }
  if (failed == 0) return;
  const std::string summary = fmt::format("{} of {} assets failed", failed, jobs.size());
  if (all_bad_input) throw InputError("", summary);
  throw std::runtime_error(summary);
}

}  // namespace meshlod
