#include "surface_runs.h"

namespace meshlod {

SurfaceRuns::SurfaceRuns(const Mesh& original) : original_(original) {
  const size_t count = original.triangles.size();
  // Runs of 2^12 to 2^17 triangles, 16 of them between: each run's tree takes about 100 B
  // per triangle at its build, plus some 0.7 MB of Embree's blocks (4 runs of the bunny
  // raised the fit's peak above the collapses'); more runs mean more points near a run's
  // edge, searched in two or three (about 3 per point with 16).
  const size_t length = std::clamp<size_t>(count / 16, size_t(1) << 12, size_t(1) << 17);
  Vec3f low = Vec3f::Constant(INFINITY), high = Vec3f::Constant(-INFINITY);
  for (const Vec3f& p : original.positions) low = low.cwiseMin(p), high = high.cwiseMax(p);
  const Vec3f scale = (high - low).cwiseMax(Vec3f::Constant(1e-30f)).cwiseInverse() * 1023.0f;
  auto spread = [](uint64_t x) {  // the 10 bits of x to every third bit
    x = (x | x << 16) & 0x030000FFull;
    x = (x | x << 8) & 0x0300F00Full;
    x = (x | x << 4) & 0x030C30C3ull;
    return (x | x << 2) & 0x09249249ull;
  };
  std::vector<uint64_t> keyed(count);  // Morton code above, triangle below
  tbb::parallel_for(size_t(0), count, [&](size_t t) {
    const Triangle c = original.position_triangle(t);
    const Vec3f centre = (original.positions[c[0]] + original.positions[c[1]] + original.positions[c[2]]) / 3;
    uint64_t code = 0;
    for (int k = 0; k < 3; ++k) {
      const float cell = (centre[k] - low[k]) * scale[k];
      code |= spread(cell >= 0 ? uint64_t(std::min(cell, 1023.0f)) : 0) << k;  // NaN: cell 0
    }
    keyed[t] = code << 32 | t;
  });
  std::sort(keyed.begin(), keyed.end());
  triangles_.resize(count);
  for (size_t i = 0; i < count; ++i) triangles_[i] = uint32_t(keyed[i]);
  keyed = {};
  for (size_t first = 0; first < count; first += length) {
    start_.push_back(uint32_t(first));
    Box box{INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
    for (size_t i = first; i < std::min(count, first + length); ++i)
      for (uint32_t q : original.position_triangle(triangles_[i]))
        for (int k = 0; k < 3; ++k)
          box[k] = std::min(box[k], original.positions[q][k]),
          box[3 + k] = std::max(box[3 + k], original.positions[q][k]);
    boxes_.push_back(box);
  }
  start_.push_back(uint32_t(count));
}

Mesh SurfaceRuns::run_mesh(size_t r, std::vector<uint32_t>& local) const {
  Mesh run;
  run.triangles.reserve(start_[r + 1] - start_[r]);
  run.positions.reserve(start_[r + 1] - start_[r] + 2);  // a patch has about half as many
  for (uint32_t i = start_[r]; i < start_[r + 1]; ++i) {
    Triangle t = original_.position_triangle(triangles_[i]);
    for (uint32_t& q : t) {
      if (local[q] == UINT32_MAX) {
        local[q] = uint32_t(run.positions.size());
        run.positions.push_back(original_.positions[q]);
      }
      q = local[q];
    }
    run.triangles.push_back(t);
  }
  for (uint32_t i = start_[r]; i < start_[r + 1]; ++i)
    for (uint32_t q : original_.position_triangle(triangles_[i])) local[q] = UINT32_MAX;
  run.wedge_position.resize(run.positions.size());
  for (uint32_t w = 0; w < run.wedge_position.size(); ++w) run.wedge_position[w] = w;
  return run;
}

}  // namespace meshlod
