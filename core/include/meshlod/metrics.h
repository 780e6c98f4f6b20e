// meshlod core: the Metro-style distance between two surfaces (Cignoni, Rocchini, Scopigno,
// "Metro: measuring error on simplified surfaces", 1998), the yardstick of the whole project.
//
// Each surface is sampled at all its vertices plus area-uniform points; for every sample the
// exact closest point on the other surface is found (Embree point queries). Distances are in
// model units; the *_pct fields divide by A's bounding-box diagonal and multiply by 100.
#pragma once

#include "meshlod/mesh.h"

#include <cstdint>
#include <vector>

namespace meshlod {

struct MeasureOptions {
  // Area samples per surface = samples_per_face x the larger triangle count of A and B.
  double samples_per_face = 10.0;
  uint64_t seed = 1;            // fixed: the same numbers on every run and thread count
  bool keep_samples = false;    // fill OneSidedDistance::samples / sample_distance
};

struct DistanceStats {
  double max = 0, mean = 0, rms = 0;  // model units
};

// Distances from the samples of one surface ("from") to the other surface ("to").
struct OneSidedDistance {
  DistanceStats stats;
  size_t sample_count = 0;
  std::vector<float> vertex_distance;  // per position of "from" (0 for unreferenced ones)
  std::vector<Vec3f> samples;          // area samples, with keep_samples
  std::vector<float> sample_distance;  // distance of each area sample, with keep_samples
};

struct SurfaceDistance {
  OneSidedDistance a_to_b, b_to_a;
  DistanceStats symmetric;  // max of maxima; mean and RMS over both sample sets
  double diagonal = 0;      // A's bounding-box diagonal
  double percent(double value) const { return diagonal > 0 ? 100.0 * value / diagonal : 0.0; }
};

// Throws InputError when a mesh has no triangle with positive area.
SurfaceDistance measure_distance(const Mesh& a, const Mesh& b, const MeasureOptions& options = {});

}  // namespace meshlod
