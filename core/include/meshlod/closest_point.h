// meshlod core: exact closest-point and ray queries on a triangle mesh, through Embree 3.
//
// One wrapper, built once and then queried from any number of threads: the Embree device and
// scene are owned here, Embree's errors become exceptions carrying its message, and closest
// points use rtcPointQuery with a radius that shrinks as closer triangles are found.
#pragma once

#include "meshlod/mesh.h"

#include <limits>
#include <memory>

namespace meshlod {

struct SurfacePoint {
  Vec3f point{0, 0, 0};
  uint32_t triangle = std::numeric_limits<uint32_t>::max();  // invalid: nothing found
  Vec2f barycentric{0, 0};                                   // weights of corners 1 and 2; corner 0 has 1 - u - v
  float distance = std::numeric_limits<float>::infinity();
  bool valid() const { return triangle != std::numeric_limits<uint32_t>::max(); }
};

// The closest point to p on triangle abc, as barycentric weights (v, w) of b and c. A
// zero-area triangle falls back to its edges.
Eigen::Vector2d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                    const Eigen::Vector3d& c);

struct Ray {
  Vec3f origin{0, 0, 0}, direction{0, 0, 1};
  float t_min = 0, t_max = 0;
};

class SurfaceQuery {
 public:
  // How Embree lays out the tree. `compact` keeps triangles as indices into the one copy of
  // the corners: on the dragon it saves about 60 B per vertex for a few per cent of query
  // time, worth it where memory is tight (the fit's trees), and
  // builds a large mesh's tree in chunks of triangles, which keeps the build's peak at about
  // what the tree holds. Both answer every query; on ties (a point as close to two triangles) they may name different
  // triangles at the same distance.
  enum class Layout { fast, compact };
  // How much work Embree puts into the tree: `thorough` (its high quality, the fastest
  // queries) or `quick` (its low quality, a Morton-code build about four times faster), for
  // a tree that answers few queries per triangle (the fit's runs of the original, each built
  // for the LOD's samples near it, where the build took three quarters of the search). Both
  // find the nearest triangle; on ties they may name different ones at the same distance.
  enum class Build { thorough, quick };

  // Keeps a copy of the mesh's positions (padded as Embree requires) and of its position
  // triangles, except in the compact layout where its wedges are its positions: then the
  // tree reads `mesh.triangles` itself, and the mesh must outlive the query unchanged.
  explicit SurfaceQuery(const Mesh& mesh, Layout layout = Layout::fast, Build build = Build::thorough);
  ~SurfaceQuery();
  SurfaceQuery(const SurfaceQuery&) = delete;
  SurfaceQuery& operator=(const SurfaceQuery&) = delete;

  // The closest point within max_distance, or an invalid SurfacePoint.
  SurfacePoint closest_point(const Vec3f& query, float max_distance = std::numeric_limits<float>::infinity()) const;
  // The closest point anywhere, searched for within `bound` first (a guess at its distance,
  // which may be infinite) and, where nothing lies that near, again without it: as
  // closest_point(query) but for ties, and faster where the guess is close.
  SurfacePoint closest_point_from_bound(const Vec3f& query, float bound) const;

  // The first hit along origin + t * direction for t in [t_min, t_max], or invalid.
  SurfacePoint raycast(const Vec3f& origin, const Vec3f& direction, float t_min, float t_max) const;

  // hits[i] = the first hit of rays[i], as raycast gives it, for i < count. The rays go to
  // Embree 16 at a time, as packets: neighbouring rays (a texel's samples, say) then share one
  // traversal of the tree, several times cheaper than tracing them one by one.
  void raycast(const Ray* rays, size_t count, SurfacePoint* hits) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace meshlod
