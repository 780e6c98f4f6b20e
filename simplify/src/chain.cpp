// LOD chains: each level is simplified from the previous one, which is how engines build
// them (cheap, and every level is a coarsening of the one above).
#include "meshlod/simplify.h"

#include <chrono>
#include <cmath>
#include <optional>

namespace meshlod {

std::vector<LevelTarget> halving_levels(double floor_ratio) {
  if (!(floor_ratio > 0 && floor_ratio < 1)) throw UsageError("", "the floor ratio must be in (0, 1)");
  std::vector<LevelTarget> levels;
  for (double r = 0.5; r >= floor_ratio * 0.999; r *= 0.5) levels.push_back({r, 0});
  return levels;
}

void check_levels(const std::vector<LevelTarget>& levels) {
  if (levels.empty()) throw UsageError("", "the level list is empty");
  const bool by_ratio = levels[0].ratio > 0;
  for (size_t i = 0; i < levels.size(); ++i) {
    const LevelTarget& l = levels[i];
    if (by_ratio && !(l.ratio > 0 && l.ratio < 1)) throw UsageError("", "level ratios must be in (0, 1)");
    if (!by_ratio && !(l.relative_error > 0 && std::isfinite(l.relative_error)))
      throw UsageError("", "level errors must be positive (fractions of the diagonal)");
    if (i > 0 && by_ratio && !(l.ratio < levels[i - 1].ratio))
      throw UsageError("", "level ratios must decrease strictly");
    if (i > 0 && !by_ratio && !(l.relative_error > levels[i - 1].relative_error))
      throw UsageError("", "level errors must increase strictly");
    if (i > 0 && (l.ratio > 0) != by_ratio) throw UsageError("", "levels mix ratios and errors");
  }
}

std::vector<ChainLevel> simplify_chain(const Mesh& mesh, const std::vector<LevelTarget>& levels,
                                       const SimplifyOptions& options) {
  check_levels(levels);
  if (!(options.fit_iterations >= 0 && options.fit_iterations <= 100))
    throw UsageError("", "the fit iterations must be in [0, 100]");
  const bool by_ratio = levels[0].ratio > 0;
  const double diagonal = bounding_box(mesh).diagonal();
  std::vector<ChainLevel> chain;
  chain.reserve(levels.size());  // levels point at their predecessor
  const Mesh* previous = &mesh;
  double accumulated = 0;
  // Every level fits to the original, not to the level above: its errors do not add up.
  std::optional<SurfaceFitter> fitter;
  if (options.fit_iterations > 0) fitter.emplace(mesh);
  for (const LevelTarget& level : levels) {
    SimplifyOptions o = options;
    o.fit_iterations = 0;
    if (by_ratio) {
      o.target_triangles = std::max<size_t>(1, static_cast<size_t>(std::llround(level.ratio * mesh.triangles.size())));
    } else {
      // The bound is on the whole chain: what earlier levels used is not available again.
      o.max_error = std::max(0.0, level.relative_error * diagonal - accumulated);
      o.target_triangles = 0;
    }
    const auto start = std::chrono::steady_clock::now();
    ChainLevel out;
    out.result = simplify(*previous, o);
    if (fitter) fitter->fit(out.result.mesh, options.lock_border, options.fit_iterations);
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    accumulated += out.result.error;
    out.accumulated_error = accumulated;
    chain.push_back(std::move(out));
    previous = &chain.back().result.mesh;
  }
  return chain;
}

}  // namespace meshlod
