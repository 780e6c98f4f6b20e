// The scale target of the simplifier: a 10M-triangle mesh, made by subdividing the dragon scan
// (each triangle into four, twice: 871k -> 13.9M triangles), simplified to 1% on one machine
// without swapping. Reports the time and the peak working memory of the call, both thread
// counts, and all cores with 3 rounds of the vertex fit (SimplifyOptions::fit_iterations), in
// benchmarks/results/scale.md.
#include "machine_info.h"
#include "meshlod/io.h"
#include "meshlod/metrics.h"
#include "meshlod/repair.h"
#include "meshlod/simplify.h"

#include <fmt/format.h>
#include <tbb/global_control.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>

namespace {

using meshlod::Mesh;
using meshlod::Triangle;

// One 1-to-4 midpoint subdivision of the positions (attributes are dropped: the target is
// the geometry's scale). Edge midpoints are shared between the two faces of an edge.
Mesh subdivide(const Mesh& mesh) {
  Mesh out;
  out.positions = mesh.positions;
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> midpoint;
  auto middle = [&](uint32_t a, uint32_t b) {
    const auto key = std::minmax(a, b);
    auto [it, inserted] = midpoint.try_emplace(key, static_cast<uint32_t>(out.positions.size()));
    if (inserted) out.positions.push_back(0.5f * (mesh.positions[a] + mesh.positions[b]));
    return it->second;
  };
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Triangle p = mesh.position_triangle(f);
    const uint32_t ab = middle(p[0], p[1]), bc = middle(p[1], p[2]), ca = middle(p[2], p[0]);
    out.triangles.insert(out.triangles.end(), {Triangle{p[0], ab, ca}, Triangle{ab, p[1], bc}, Triangle{ca, bc, p[2]},
                                               Triangle{ab, bc, ca}});
  }
  out.wedge_position.resize(out.positions.size());
  for (uint32_t i = 0; i < out.wedge_position.size(); ++i) out.wedge_position[i] = i;
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string output = argc > 1 ? argv[1] : "scale.md";
  const std::string path = std::string(MESHLOD_SHARED_DATA_DIR) + "/stanford_dragon/dragon_vrip.ply";
  if (!std::filesystem::exists(path)) {
    fmt::print("bench_scale: {} is absent: skipped\n", path);
    return 0;
  }
  Mesh mesh = meshlod::load_mesh(path);
  meshlod::repair_mesh(mesh);
  mesh = subdivide(subdivide(mesh));
  fmt::print("bench_scale: {} triangles, {} vertices\n", mesh.triangles.size(), mesh.positions.size());
  std::fflush(stdout);
  const std::string load_before = meshlod::bench::load_average();
  std::string rows;
  struct Run {
    int threads;  // 0: all cores
    int fit_iterations;
    const char* name;
  };
  for (const Run& run : {Run{1, 0, "1 thread"}, Run{0, 0, "all cores"}, Run{0, 3, "all cores, fit 3"}}) {
    const int threads = run.threads;
    std::unique_ptr<tbb::global_control> limit;
    if (threads) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
    meshlod::SimplifyOptions options;
    options.target_triangles = mesh.triangles.size() / 100;
    options.fit_iterations = run.fit_iterations;
    const meshlod::bench::PeakMemory memory;
    const auto start = std::chrono::steady_clock::now();
    const meshlod::SimplifyResult result = meshlod::simplify(mesh, options);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double peak = memory.increase();
    // One area sample per input face (plus every vertex): 21M closest points per direction.
    meshlod::MeasureOptions measure;
    measure.samples_per_face = 1;
    const meshlod::SurfaceDistance d = meshlod::measure_distance(mesh, result.mesh, measure);
    rows += fmt::format("| {} | {} | {:.1f} | {:.2f} | {:.0f} | {:.0f} | {:.3f} | {:.4f} |\n", run.name,
                        result.mesh.triangles.size(), seconds, mesh.triangles.size() / seconds / 1e6, peak / 1e6,
                        peak / mesh.positions.size(), d.percent(d.symmetric.max),
                        d.percent(std::max(d.a_to_b.stats.rms, d.b_to_a.stats.rms)));
    fmt::print("bench_scale: {} s\n", seconds);
    std::fflush(stdout);
  }
  std::ofstream(output) << fmt::format(
      "# Simplifier at scale\n\n"
      "Written by `benchmarks/bench_scale.cpp` (`make bench`) on {}. Machine: {}, {:.0f} GB of memory; "
      "1-minute load average {} before, {} after (the machine is shared).\n\n"
      "Input: the dragon scan (`dragon_vrip.ply`, repaired), subdivided 1-to-4 twice: {} triangles, {} "
      "vertices. Target: 1% of the triangles. `peak MB` is the call's peak resident memory above the resident "
      "memory before it (input included in neither); errors by `meshlod::measure_distance` against the "
      "subdivided input (all vertices + 1 area sample per input face, per direction), in % of its diagonal.\n\n"
      "| run | out tris | s | input Mtri/s | peak MB | B/vertex | H max % | RMS % "
      "|\n|---|---:|---:|---:|---:|---:|---:|---:|\n{}",
      meshlod::bench::today(), meshlod::bench::cpu_model(), meshlod::bench::memory_gb(), load_before,
      meshlod::bench::load_average(), mesh.triangles.size(), mesh.positions.size(), rows);
  return 0;
}
