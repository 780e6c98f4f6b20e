// What `meshlod build` adds to its stages: on the largest scan, the whole command (4 levels,
// normal and colour bake) against the sum of the same stages run alone, in the same run:
// load, repair, the chain (each level simplified from the previous one), measuring every level
// against the original, baking every level (atlas, maps, PNGs) and writing the MSFT_lod GLB.
// The target is a pipeline at most 1.2x that sum. The command runs as a child process, as a
// build system runs it, so its time includes starting up and writing the report; it runs before
// and after the stages alone, and its time is the mean of the two runs.
//
// Usage: bench_build REPORT.md   (skips with exit 0 when ../shared/data is absent)
#include "machine_info.h"
#include "meshlod/bake_files.h"
#include "meshlod/io.h"
#include "meshlod/metrics.h"
#include "meshlod/repair.h"
#include "meshlod/simplify.h"
#include "meshlod/transfer.h"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>

namespace {

using namespace meshlod;
namespace fs = std::filesystem;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

const std::vector<double> level_ratios = {0.25, 0.1, 0.03, 0.01};
constexpr int texture_size = 1024;

struct StageTimes {
  double load = 0, repair = 0, chain = 0, measure = 0, bake = 0, write = 0;
  double sum() const { return load + repair + chain + measure + bake + write; }
};

// Each stage alone, as the library runs it, with the options `meshlod build` uses.
StageTimes time_stages(const std::string& input, const fs::path& scratch) {
  StageTimes t;
  auto start = std::chrono::steady_clock::now();
  Mesh original = load_mesh(input);
  t.load = seconds_since(start);
  start = std::chrono::steady_clock::now();
  repair_mesh(original);
  t.repair = seconds_since(start);

  std::vector<Mesh> levels;
  for (double ratio : level_ratios) {
    SimplifyOptions options;
    options.target_triangles = std::max<size_t>(1, size_t(std::llround(ratio * original.triangles.size())));
    start = std::chrono::steady_clock::now();
    levels.push_back(simplify(levels.empty() ? original : levels.back(), options).mesh);
    t.chain += seconds_since(start);
  }
  for (const Mesh& level : levels) {
    start = std::chrono::steady_clock::now();
    measure_distance(original, level);
    t.measure += seconds_since(start);
  }
  const bool has_color =
      original.has_colors() || std::any_of(original.materials.begin(), original.materials.end(),
                                           [](const Material& m) { return !m.base_color_texture.empty(); });
  for (size_t i = 0; i < levels.size(); ++i) {
    start = std::chrono::steady_clock::now();
    prepare_for_bake(levels[i], AtlasChoice::automatic, texture_size, "lod");
    BakeOptions options;
    options.size = texture_size;
    options.bake_color = has_color;
    options.bake_displacement = false;
    options.normal_space = NormalSpace::tangent;
    const BakeResult baked = bake(original, levels[i], options);
    Material material;
    for (const BakedMap& map : baked.maps) {
      const std::string path = (scratch / fmt::format("lod{}_{}.png", i + 1, map.name)).string();
      write_map(map, path, ImageBits::uint8);
      (map.name == "normal" ? material.normal_texture : material.base_color_texture).path = path;
    }
    levels[i].materials = {material};
    levels[i].triangle_material.clear();
    t.bake += seconds_since(start);
  }
  start = std::chrono::steady_clock::now();
  std::vector<LodAssetLevel> lod_levels{{&original, 1.0}};
  for (size_t i = 0; i < levels.size(); ++i)
    lod_levels.push_back({&levels[i], i + 1 < levels.size() ? 0.5 / (i + 1) : 0.0});
  save_lod_glb(lod_levels, (scratch / "stages.glb").string());
  t.write = seconds_since(start);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    fmt::print(stderr, "usage: bench_build REPORT.md\n");
    return 2;
  }
  const std::string data = MESHLOD_SHARED_DATA_DIR;
  const std::string input = data + "/stanford_dragon/dragon_vrip.ply";
  if (!fs::exists(input)) {
    fmt::print("bench_build: {} absent, skipped\n", input);
    return 0;
  }
  const fs::path scratch = fs::temp_directory_path() / fmt::format("meshlod-bench-build-{}", getpid());
  fs::create_directories(scratch);
  load_mesh(input);  // the file in the page cache for both sides

  const std::string levels = fmt::format("{}", fmt::join(level_ratios, ","));
  const std::string command =
      fmt::format("{} build {} -o {}/pipeline.glb --levels {} --bake normal,color --texture-size {} --quiet",
                  MESHLOD_BINARY, input, scratch.string(), levels, texture_size);
  // One run of the command: its seconds, and its own account of its stages (from its report),
  // to show where any difference goes.
  auto run_command = [&](StageTimes& inside) {
    const auto start = std::chrono::steady_clock::now();
    const int status = std::system(command.c_str());
    const double seconds = seconds_since(start);
    if (status != 0) throw std::runtime_error(fmt::format("`{}` failed ({})", command, status));
    std::ifstream in(scratch / "pipeline.report.json");
    const nlohmann::json report = nlohmann::json::parse(in);
    inside.load += report["seconds"]["load_and_repair"].get<double>() / 2;
    for (const auto& level : report["levels"]) {
      if (!level.contains("seconds")) continue;
      inside.chain += level["seconds"]["simplify"].get<double>() / 2;
      inside.measure += level["seconds"]["measure"].get<double>() / 2;
      inside.bake += level["seconds"].value("bake", 0.0) / 2;
    }
    return seconds;
  };
  // The command before and after the stages: the mean cancels a load on the shared machine
  // that grows or falls steadily over the run.
  StageTimes inside;  // the mean of the two runs
  double before = 0, after = 0;
  StageTimes stages;
  try {
    before = run_command(inside);
    stages = time_stages(input, scratch);
    after = run_command(inside);
  } catch (const std::exception& e) {
    fmt::print(stderr, "bench_build: {}\n", e.what());
    fs::remove_all(scratch);
    return 1;
  }
  fs::remove_all(scratch);
  const double pipeline = (before + after) / 2;

  const double ratio = pipeline / stages.sum();
  std::string md = "# `meshlod build` against its stages\n\n";
  md += fmt::format(
      "Written by `benchmarks/bench_build.cpp` on {}, {} ({} hardware threads, {:.0f} GB), load average "
      "{} at the end.\n\n",
      bench::today(), bench::cpu_model(), std::thread::hardware_concurrency(), bench::memory_gb(),
      bench::load_average());
  md += fmt::format(
      "Input: `stanford_dragon/dragon_vrip.ply` (the largest scan). Command: `meshlod build IN -o OUT.glb "
      "--levels {} --bake normal,color --texture-size {}`, run as a child process (start-up, report and "
      "all). The dragon has no colours, so only the normal map is baked, as the command decides; the "
      "stages alone do the same. The command runs before and after the stages alone (through the "
      "library), in the same run; its time is the mean of the two.\n\n",
      levels, texture_size);
  md += "| stage | alone, s | inside `meshlod build` (its report, mean of the two runs), s |\n|---|---:|---:|\n";
  md += fmt::format("| load | {:.2f} | {:.2f} (load and repair) |\n| repair | {:.2f} | |\n", stages.load, inside.load,
                    stages.repair);
  md += fmt::format("| chain (4 levels) | {:.2f} | {:.2f} |\n", stages.chain, inside.chain);
  md += fmt::format("| measure (4 levels, both directions) | {:.2f} | {:.2f} |\n", stages.measure, inside.measure);
  md += fmt::format("| bake (atlas, maps; PNGs alone, bake statistics' seconds inside) | {:.2f} | {:.2f} |\n",
                    stages.bake, inside.bake);
  md += fmt::format("| write the GLB | {:.2f} | |\n", stages.write);
  md += fmt::format("| **sum** | **{:.2f}** | {:.2f} |\n\n", stages.sum(), inside.sum());
  md += fmt::format(
      "`meshlod build`: {:.2f} s before the stages, {:.2f} s after, mean **{:.2f} s**: **{:.3f}x** the sum "
      "of its stages (target: at most 1.2x): {}.\n",
      before, after, pipeline, ratio, ratio <= 1.2 ? "met" : "not met");
  std::ofstream(argv[1]) << md;
  fmt::print("{}", md);
  return 0;
}
