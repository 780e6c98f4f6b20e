// Internal to meshlod_simplify: fitting a simplified mesh's vertices to the surface it was
// simplified from (see fit.cpp).
#pragma once

#include "meshlod/closest_point.h"
#include "meshlod/mesh.h"

#include <vector>

namespace meshlod::detail {

// Holds the original's closest-point tree, so that every level of a chain fits against it
// without building it again.
class SurfaceFitter {
 public:
  explicit SurfaceFitter(const Mesh& original);

  // `iterations` rounds of correspondences and least-squares solve, lowering the squared
  // distances between `lod` and the original both ways. Only positions move; with
  // `lock_border` those on open borders stay.
  void fit(Mesh& lod, bool lock_border, int iterations) const;

 private:
  const Mesh& original_;
  SurfaceQuery query_;
  std::vector<Vec3f> normals_;  // per original position, area-weighted
  std::vector<float> areas_;    // per original position, a third of its faces' areas
};

}  // namespace meshlod::detail
