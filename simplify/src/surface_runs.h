// Closest points on a mesh found a run of its nearby triangles at a time, for the fit
// (fit.cpp), which holds the original this way instead of one tree of it. Internal to
// simplify/; the tests include it to compare its answers with one tree of the whole mesh.
#pragma once

#include "meshlod/closest_point.h"
#include "meshlod/mesh.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <vector>

namespace meshlod {

// A closest point as a search found it, in 8 bytes (the fit keeps one per original vertex and
// per sample of the LOD): its triangle and distance. The fit finds the point itself again from
// the triangle when it assembles its equations (the same arithmetic, so the same point).
struct Correspondence {
  uint32_t triangle = UINT32_MAX;                           // none: no equation this round
  float distance = std::numeric_limits<float>::infinity();  // infinite: nothing found
};

// The original's triangles in runs of nearby ones: sorted by the Morton code of their
// centroids (10 bits per axis over the bounding box) and cut into runs of equal length, each
// with its bounding box. A search for closest points builds one run's tree at a time and
// visits only the runs whose box may hold a closer point, so that the fit holds 4 B per
// triangle of the original where a tree of the whole original held 98-117 B per vertex
// (compact layout; the bunny and the two dragons) and its build peaked at 138-185.
class SurfaceRuns {
 public:
  explicit SurfaceRuns(const Mesh& original);

  // For every i < limits.size() with limits[i] >= 0: found[i] = the closest point of the
  // original to point_of(i) that is closer than limits[i] (which may be infinite), or none.
  // The others are left as they are. The same answers as one tree of the whole original, but
  // for ties, which the order of the runs decides: the same for any thread count.
  template <typename PointOf>
  void closest(const PointOf& point_of, const std::vector<float>& limits, std::vector<Correspondence>& found) const;

 private:
  using Box = std::array<float, 6>;  // lower x, y, z, upper x, y, z

  // The squared distances from p to the nearest and to the farthest point of a box.
  static double nearest2(const Vec3f& p, const Box& box) {
    double sum = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = std::max({double(box[k]) - p[k], 0.0, double(p[k]) - box[3 + k]});
      sum += d * d;
    }
    return sum;
  }
  static double farthest2(const Vec3f& p, const Box& box) {
    double sum = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = std::max(std::abs(double(p[k]) - box[k]), std::abs(double(p[k]) - box[3 + k]));
      sum += d * d;
    }
    return sum;
  }

  // Run r as a mesh of its own; `local` maps the original's positions to its own and is left
  // as it was found (all UINT32_MAX).
  Mesh run_mesh(size_t r, std::vector<uint32_t>& local) const;

  const Mesh& original_;
  std::vector<uint32_t> triangles_, start_;  // run r: triangles_[start_[r], start_[r + 1])
  std::vector<Box> boxes_;
};

template <typename PointOf>
void SurfaceRuns::closest(const PointOf& point_of, const std::vector<float>& limits,
                          std::vector<Correspondence>& found) const {
  const size_t count = limits.size();
  // Per point: no farther than this is searched (negative: not at all). An infinite limit
  // becomes the distance to the farthest corner of the nearest box: some triangle of that
  // run lies no farther, so the search is never unbounded.
  std::vector<float> bound(count);
  tbb::parallel_for(size_t(0), count, [&](size_t i) {
    if (!(limits[i] >= 0)) {
      bound[i] = -1;
      return;
    }
    found[i] = {};
    bound[i] = limits[i];
    if (std::isfinite(bound[i])) return;
    const Vec3f p = point_of(i);
    double nearest_box = INFINITY;
    for (const Box& box : boxes_) nearest_box = std::min(nearest_box, farthest2(p, box));
    bound[i] = std::nextafter(float(std::sqrt(nearest_box) * (1 + 1e-6)), INFINITY);
  });
  std::vector<uint32_t> local(original_.positions.size(), UINT32_MAX);  // run_mesh's scratch
  // The runs in order, each built only if some point's bound reaches its box.
  auto sweep = [&] {
    for (size_t r = 0; r + 1 < start_.size(); ++r) {
      const Box& box = boxes_[r];
      auto reaches = [&](size_t i) {
        return bound[i] >= 0 && nearest2(point_of(i), box) < double(bound[i]) * bound[i];
      };
      std::atomic<bool> reached{false};
      tbb::parallel_for(size_t(0), count, [&](size_t i) {
        if (!reached.load(std::memory_order_relaxed) && reaches(i)) reached = true;
      });
      if (!reached) continue;
      const Mesh run = run_mesh(r, local);
      const SurfaceQuery query(run, SurfaceQuery::Layout::compact, SurfaceQuery::Build::quick);  // reads run.triangles
      tbb::parallel_for(size_t(0), count, [&](size_t i) {
        if (!reaches(i)) return;
        const SurfacePoint s = query.closest_point(point_of(i), bound[i]);
        if (!s.valid()) return;
        found[i] = {triangles_[start_[r] + s.triangle], s.distance};
        bound[i] = s.distance;
      });
    }
  };
  sweep();
  // A bound from the boxes that found nothing (Embree leaves out of its tree a triangle it
  // cannot bound, with a corner beyond its range): anywhere, as one tree would search.
  bool again = false;
  for (size_t i = 0; i < count; ++i) {
    const bool missed = std::isinf(limits[i]) && found[i].triangle == UINT32_MAX;
    bound[i] = missed ? INFINITY : -1.0f;
    again |= missed;
  }
  if (again) sweep();
}

}  // namespace meshlod
