// meshlod viewer: dense error maps, the distances a level's error map shows.
//
// A surface is resampled on a regular barycentric grid per triangle (finer on larger
// triangles, so the points are roughly evenly spaced over the whole surface) and every grid
// point gets its exact distance to the other surface (Embree closest points through
// SurfaceQuery). Colouring the resampled triangles by those distances shows the error inside
// each face, not only at the vertices, where a simplified surface is usually closest.
// Nothing here depends on VTK.
#pragma once

#include "meshlod/closest_point.h"
#include "meshlod/mesh.h"

#include <cstddef>
#include <memory>
#include <vector>

namespace meshlod {

struct ResampleOptions {
  // Grid points over the whole surface: at most this many, unless the vertices alone are more
  // (every triangle has at least its three corners).
  size_t target_points = 400000;
  int max_subdivisions = 48;  // grid segments per edge of one triangle, at most
};

// Every triangle split into n x n sub-triangles (n from 1 to max_subdivisions, by its longest
// edge), with its own (n + 1)(n + 2) / 2 grid points: neighbouring triangles do not share
// points, which keeps each triangle's grid independent of the others (and the result exactly
// the same for any thread count).
struct ResampledSurface {
  std::vector<Vec3f> points;
  std::vector<Triangle> triangles;        // indices into points
  std::vector<uint32_t> source_triangle;  // per point: the triangle of the input it lies on
};

ResampledSurface resample_surface(const Mesh& mesh, const ResampleOptions& options = {});

// Distance (model units) of each point to `surface`, computed in parallel with TBB.
std::vector<float> distances_to(const std::vector<Vec3f>& points, const SurfaceQuery& surface);

// One level's error map: a resampled surface (the level's or the original's, by direction)
// and each of its points' distance to the other surface.
struct ErrorMap {
  std::shared_ptr<const ResampledSurface> surface;
  std::vector<float> distance;  // per point of surface, model units

  float max_distance() const;
  size_t argmax() const;  // the point with the largest distance (the first one on ties)
};

// Counts of distances in `bins` equal bins over [0, range_max]; larger values count in the
// last bin.
std::vector<size_t> distance_histogram(const std::vector<float>& distance, double range_max, int bins);

}  // namespace meshlod
