// meshlod simplify: edge collapse ordered and placed by Lindstrom & Turk's memoryless volume
// metric ("Fast and memory efficient polygonal simplification", 1998), with Garland & Heckbert
// quadrics ("Surface simplification using quadric error metrics", SIGGRAPH 1997) against the
// original for the error bound, the reported error and placement along borders and seams
// (constraint planes, GH97 section 6.1), Hoppe's attribute quadrics (1999), seam-preserving
// wedge handling, and the guards that keep a surface intact: the link condition (Dey et al.
// 1999), no face flips, no slivers.
#pragma once

#include "meshlod/mesh.h"

#include <array>
#include <limits>
#include <memory>
#include <vector>

namespace meshlod {

struct SimplifyOptions {
  // Stop when the triangle count is at or below this (0: no count target).
  size_t target_triangles = 0;
  // Stop before any collapse whose error exceeds this, in model units (the error is the
  // area-weighted RMS distance of the new vertex to the planes of the original faces it
  // stands for, whatever metric orders the collapses). Infinity: no error bound.
  double max_error = std::numeric_limits<double>::infinity();
  // Open borders do not move at all (otherwise they move only along themselves).
  bool lock_border = false;
  // Seam corners, where three or more UV charts or normal seams meet, do not move. Otherwise
  // they move along one of their seams, and the wedges of their other charts keep their
  // values: those charts' texture stretches over the moved corner, and a scan whose atlas has
  // many small charts reaches its target (locked, the coral's stop at 11,338 triangles for a
  // target of 10,000).
  bool lock_seam_corners = false;
  // Weight of the constraint planes along open borders and attribute seams, relative to the
  // faces' own planes (GH97 use a large factor; 10 keeps borders within a hair of their place).
  // Folds (thin fins' knife edges) get planes of their own weight, up to 300 each side, which
  // a seam that is also a fold takes where it is the larger.
  double border_weight = 10.0;
  // Attribute weights (Hoppe 1999 attribute quadrics): how much one unit of attribute change
  // (a normal component, a UV unit, a color channel in [0,1]) costs compared with one
  // bounding-box diagonal of geometric error: with the defaults a 1% UV shift, or a change of
  // 0.1 in a normal component, costs as much as 0.01% of the diagonal. Chosen on the head scan
  // (10%): they trade a 10% higher geometric RMS for attribute-aware placement. 0 leaves the
  // attribute out of the cost (the surviving wedge then keeps its own values).
  double normal_weight = 0.001, uv_weight = 0.01, color_weight = 0.001;
  // Reject a collapse that turns any face normal by more than this (degrees).
  double max_normal_change_degrees = 80.0;
  // Reject a collapse that makes a triangle this thin or thinner (quality 4*sqrt(3)*area /
  // sum of squared edge lengths: 1 for equilateral, 0 for degenerate) unless it was already.
  double min_triangle_quality = 0.05;
  // Rounds of fitting the result's vertices to the input surface after the collapses (least
  // squares on the distances both ways, Hoppe et al. 1993): lower RMS and Hausdorff distances
  // for the same triangles, at the cost of closest-point queries (see SurfaceFitter; within
  // the memory the collapses take). simplify_chain fits every level to the chain's input.
  // 0: no fit.
  int fit_iterations = 0;
  // Let the topology change where collapses alone can go no further:
  //  - a hole whose border has shrunk to three edges gets the triangle that closes it;
  //  - a handle whose girth has shrunk to three edges is cut there, a triangle closing each
  //    side (the surface stays a closed 2-manifold, of genus one lower);
  //  - a tip pinched off at a loop of three edges gives way to the loop's triangle, when its
  //    farthest point lies no farther from that triangle than the largest collapse error so
  //    far or, with a triangle target, when no collapse is left and the target is not met;
  //  - with a triangle target, whole connected components go (debris below the target's
  //    resolution before any collapse; the cheapest, by diagonal plus distance to the rest,
  //    when no collapse is left and the target is not met); the largest component stays, and
  //    so does any whose removal would exceed max_error.
  // Dirty scans, which repair splits into many pieces and holes, and photogrammetry scans of
  // high genus reach low targets this way. Off: a closed surface keeps its genus, every
  // border loop and every component.
  bool allow_topology_change = false;
};

struct SimplifyResult {
  Mesh mesh;
  // The largest error of any collapse performed (model units; see max_error), and the same
  // as a fraction of the input's bounding-box diagonal; with topology change also of any cut,
  // flattened tip or removed component. The fit, if any, comes after: these are the
  // collapses' errors, and the measured distance is what the fit lowers.
  double error = 0;
  double relative_error = 0;
  size_t collapses = 0, passes = 0;
  // The triangle count the run was asked to stop at (SimplifyOptions::target_triangles; 0: none).
  size_t target_triangles = 0;
  // Output positions with three or more wedges: UV chart corners and junctions of normal
  // seams, which move only along a seam, or not at all with lock_seam_corners (see simplify).
  size_t seam_corners = 0;
  // With topology change: handles cut and tips flattened (see allow_topology_change).
  size_t handles_cut = 0, tips_flattened = 0;
  // Provenance: for each input position, the output position it merged into; for each output
  // triangle, the input triangle it descends from.
  std::vector<uint32_t> position_map;
  std::vector<uint32_t> triangle_origin;
};

class SurfaceRuns;  // simplify/src/surface_runs.h

// Fits simplified meshes of one original to it (SimplifyOptions::fit_iterations, after Hoppe
// et al. 1993), so that every level of a chain fits against the original. It holds the
// original's triangles in runs of nearby ones, not a closest-point tree of the whole original:
// each search for closest points on it builds one run's tree at a time (see fit.cpp). The
// original must outlive the fitter unchanged.
class SurfaceFitter {
 public:
  explicit SurfaceFitter(const Mesh& original);
  ~SurfaceFitter();

  // `iterations` rounds of correspondences and least-squares solve, lowering the squared
  // distances between `lod` and the original both ways. Only positions move; with
  // `lock_border` those on open borders stay.
  void fit(Mesh& lod, bool lock_border, int iterations) const;

 private:
  const Mesh& original_;
  std::unique_ptr<const SurfaceRuns> runs_;  // the original, searched a run at a time
  using PackedNormal = std::array<int8_t, 3>;
  std::vector<PackedNormal> normals_;  // per original position: its area-weighted normal's direction
  std::vector<float> areas_;           // per original position, a third of its faces' areas
};

// Simplifies `mesh` until a stop condition of `options` holds or no collapse is allowed.
// Faces with a repeated position are dropped first. Positions on non-manifold edges or with
// more than one fan of faces never move. Seams stay closed: a position with two wedges moves
// only along its seam, one with three or more (where UV charts or normal seams meet) too,
// unless `lock_seam_corners`, and in both cases its neighbours may collapse onto it.
// Deterministic: the same output for any thread count.
// Throws UsageError for options out of range, InputError for 2^30 positions or more.
SimplifyResult simplify(const Mesh& mesh, const SimplifyOptions& options);

}  // namespace meshlod

namespace meshlod {

// One level of an LOD chain: a triangle ratio of the *original* count, or an error bound as
// a fraction of the original's bounding-box diagonal.
struct LevelTarget {
  double ratio = 0;           // used when > 0
  double relative_error = 0;  // used when ratio == 0
};

struct ChainLevel {
  SimplifyResult result;         // simplified from the previous level (the original for level 1)
  double accumulated_error = 0;  // sum of the reached errors down the chain (model units): an
                                 // upper bound of the quadric error against the original
                                 // (of the collapses: a fit then lowers the distance)
  double seconds = 0;            // simplification (with the fit, if any) alone, no file IO
};

// Default levels: halve the triangle count each level down to `floor_ratio` of the original.
std::vector<LevelTarget> halving_levels(double floor_ratio = 0.01);

// Throws UsageError unless the levels are all ratios in (0, 1), strictly decreasing, or all
// positive errors, strictly increasing.
void check_levels(const std::vector<LevelTarget>& levels);

// Builds the chain (after check_levels).
std::vector<ChainLevel> simplify_chain(const Mesh& mesh, const std::vector<LevelTarget>& levels,
                                       const SimplifyOptions& options);

}  // namespace meshlod
