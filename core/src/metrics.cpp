// Metro-style sampled surface distance (see metrics.h). Samples are drawn from a counter-
// based generator keyed by (seed, sample index), distances land in per-sample slots, and the
// sums run sequentially afterwards: the numbers do not depend on the thread count.
#include "meshlod/metrics.h"

#include "meshlod/closest_point.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace meshlod {

namespace {

using Vec3d = Eigen::Vector3d;

uint64_t splitmix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Uniform in [0, 1) from 53 random bits.
double uniform(uint64_t seed, uint64_t index, uint64_t stream) {
  return (splitmix64(seed ^ splitmix64(index * 4 + stream)) >> 11) * 0x1.0p-53;
}

// Distances to a surface from a sequence of points (vertices, samples, a refinement grid),
// each search bounded by the last point's distance plus the step between them: the nearest
// point lies within that bound, which lets Embree skip most of the tree where consecutive
// points lie near each other (the dragon and its level at 1%: 34 s to 17 s on one thread).
// A search finds the nearest triangle whatever its starting radius (see the point query's
// callback), and one that finds nothing within its bound (rounding there) runs again without
// it (closest_point_from_bound): the distances are those of unbounded searches.
class NearbyQueries {
 public:
  explicit NearbyQueries(const SurfaceQuery& to) : to_(to) {}
  float distance(const Vec3f& p) {
    float bound = std::numeric_limits<float>::infinity();
    if (std::isfinite(last_distance_)) {
      const double step = (p.cast<double>() - last_.cast<double>()).norm();
      // Not below 1e-18, where the square of a float radius would lose its precision.
      bound = std::nextafter(float(std::max((double(last_distance_) + step) * (1 + 1e-6), 1e-18)), INFINITY);
    }
    last_ = p, last_distance_ = to_.closest_point_from_bound(p, bound).distance;
    return last_distance_;
  }

 private:
  const SurfaceQuery& to_;
  Vec3f last_{0, 0, 0};
  float last_distance_ = std::numeric_limits<float>::infinity();
};

// The most samples measured in a block, in the order of their triangles (see one_sided).
constexpr size_t kSampleBlock = size_t(1) << 18;
static_assert(kSampleBlock <= UINT32_MAX, "a block's samples are numbered in 32 bits");

// Random samples find the region of the largest distance long before they find its peak.
// The triangles holding the worst samples are therefore sampled again on a dense regular
// barycentric grid (which includes their edges and corners), and the largest distance found
// there counts as the maximum. Mean and RMS keep using the uniform samples only, unbiased.
double refined_max(const Mesh& from, const SurfaceQuery& to, const std::vector<float>& sample_distance,
                   const std::vector<uint32_t>& sample_triangle) {
  constexpr size_t worst_samples = 256;
  constexpr int grid = 24;  // (grid + 1)(grid + 2) / 2 = 325 points per triangle
  std::vector<uint32_t> order(sample_distance.size());
  std::iota(order.begin(), order.end(), 0u);
  const size_t keep = std::min(worst_samples, order.size());
  std::partial_sort(order.begin(), order.begin() + keep, order.end(), [&](uint32_t x, uint32_t y) {
    return sample_distance[x] != sample_distance[y] ? sample_distance[x] > sample_distance[y] : x < y;
  });
  std::vector<uint32_t> triangles;
  for (size_t i = 0; i < keep; ++i) triangles.push_back(sample_triangle[order[i]]);
  std::sort(triangles.begin(), triangles.end());
  triangles.erase(std::unique(triangles.begin(), triangles.end()), triangles.end());

  std::vector<float> best(triangles.size(), 0.0f);
  tbb::parallel_for(size_t(0), triangles.size(), [&](size_t k) {
    NearbyQueries nearby(to);
    const size_t t = triangles[k];
    const Vec3d a = from.corner_position(t, 0).cast<double>(), b = from.corner_position(t, 1).cast<double>(),
                c = from.corner_position(t, 2).cast<double>();
    for (int i = 0; i <= grid; ++i)
      for (int j = 0; i + j <= grid; ++j) {
        const double u = double(i) / grid, v = double(j) / grid;
        const Vec3f p = (a + u * (b - a) + v * (c - a)).cast<float>();
        best[k] = std::max(best[k], nearby.distance(p));
      }
  });
  return best.empty() ? 0.0 : *std::max_element(best.begin(), best.end());
}

OneSidedDistance one_sided(const Mesh& from, const SurfaceQuery& to, size_t area_samples,
                           const MeasureOptions& options) {
  OneSidedDistance result;
  // Area-weighted triangle choice through the cumulative area.
  std::vector<double> cumulative(from.triangles.size());
  double total = 0;
  for (size_t t = 0; t < from.triangles.size(); ++t) {
    total += 0.5 * triangle_area_vector(from, t).cast<double>().norm();
    cumulative[t] = total;
  }
  if (!(total > 0)) throw InputError("", "a mesh to measure has no triangle with positive area");

  std::vector<char> referenced(from.positions.size(), 0);
  for (size_t t = 0; t < from.triangles.size(); ++t)
    for (uint32_t p : from.position_triangle(t)) referenced[p] = 1;

  result.vertex_distance.assign(from.positions.size(), 0.0f);
  // The simple partitioner cuts the same blocks for any thread count: each point's search
  // starts from the same last point.
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, from.positions.size(), 1024),
      [&](const tbb::blocked_range<size_t>& r) {
        NearbyQueries nearby(to);
        for (size_t v = r.begin(); v < r.end(); ++v)
          if (referenced[v]) result.vertex_distance[v] = nearby.distance(from.positions[v]);
      },
      tbb::simple_partitioner());

  std::vector<float> sample_distance(area_samples);
  std::vector<uint32_t> sample_triangle(area_samples);
  std::vector<Vec3f> samples(options.keep_samples ? area_samples : 0);
  // Each block of samples is measured in the order of their triangles, so that consecutive
  // samples lie near each other on most meshes and each bounds the next one's search.
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, area_samples, kSampleBlock),
      [&](const tbb::blocked_range<size_t>& r) {
        std::vector<std::pair<uint32_t, uint32_t>> block;  // (triangle, sample)
        block.reserve(r.size());
        for (size_t i = r.begin(); i < r.end(); ++i) {
          const double pick = uniform(options.seed, i, 0) * total;
          const size_t t = std::min<size_t>(
              std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin(), cumulative.size() - 1);
          sample_triangle[i] = static_cast<uint32_t>(t);
          block.push_back({uint32_t(t), uint32_t(i - r.begin())});
        }
        std::sort(block.begin(), block.end());
        NearbyQueries nearby(to);
        for (const auto& [t, offset] : block) {
          const size_t i = r.begin() + offset;
          // Uniform point in the triangle (Osada et al. 2002).
          const double r1 = std::sqrt(uniform(options.seed, i, 1)), r2 = uniform(options.seed, i, 2);
          const Vec3d a = from.corner_position(t, 0).cast<double>(), b = from.corner_position(t, 1).cast<double>(),
                      c = from.corner_position(t, 2).cast<double>();
          const Vec3f p = ((1 - r1) * a + r1 * (1 - r2) * b + r1 * r2 * c).cast<float>();
          sample_distance[i] = nearby.distance(p);
          if (options.keep_samples) samples[i] = p;
        }
      },
      tbb::simple_partitioner());

  double sum = 0, sum2 = 0, max = 0;
  size_t count = 0;
  auto add = [&](double d) {
    sum += d;
    sum2 += d * d;
    max = std::max(max, d);
    ++count;
  };
  for (size_t v = 0; v < from.positions.size(); ++v)
    if (referenced[v]) add(result.vertex_distance[v]);
  for (float d : sample_distance) add(d);
  result.stats = {max, sum / count, std::sqrt(sum2 / count)};
  result.stats.max = std::max(max, refined_max(from, to, sample_distance, sample_triangle));
  result.sample_count = count;
  if (options.keep_samples) {
    result.samples = std::move(samples);
    result.sample_distance = std::move(sample_distance);
  }
  return result;
}

}  // namespace

SurfaceDistance measure_distance(const Mesh& a, const Mesh& b, const MeasureOptions& options) {
  SurfaceDistance result;
  result.diagonal = bounding_box(a).diagonal();
  const size_t area_samples = static_cast<size_t>(
      std::ceil(options.samples_per_face * double(std::max(a.triangles.size(), b.triangles.size()))));
  {
    const SurfaceQuery query_b(b);
    result.a_to_b = one_sided(a, query_b, area_samples, options);
  }
  {
    const SurfaceQuery query_a(a);
    result.b_to_a = one_sided(b, query_a, area_samples, options);
  }
  const auto& x = result.a_to_b;
  const auto& y = result.b_to_a;
  const double n = double(x.sample_count + y.sample_count);
  result.symmetric.max = std::max(x.stats.max, y.stats.max);
  result.symmetric.mean = (x.stats.mean * x.sample_count + y.stats.mean * y.sample_count) / n;
  result.symmetric.rms =
      std::sqrt((x.stats.rms * x.stats.rms * x.sample_count + y.stats.rms * y.stats.rms * y.sample_count) / n);
  return result;
}

}  // namespace meshlod
