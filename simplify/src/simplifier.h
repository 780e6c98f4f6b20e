// The simplifier's state and its steps, shared by simplify.cpp (the passes of collapses) and
// topology_change.cpp (what it does where topology may change: holes closed, handles cut,
// tips and components removed). Internal to simplify/.
#pragma once

#include "meshlod/memory.h"
#include "meshlod/simplify.h"
#include "quadrics.h"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

namespace meshlod::simplifier {

// 1 for an equilateral triangle, 0 for a degenerate one; `normal_length` is
// |(p1 - p0) x (p2 - p0)|, twice the area, which the caller has at hand.
inline double triangle_quality(const Vec3d& p0, const Vec3d& p1, const Vec3d& p2, double normal_length) {
  const double lengths = (p1 - p0).squaredNorm() + (p2 - p1).squaredNorm() + (p0 - p2).squaredNorm();
  return lengths > 0 ? 4.0 * std::sqrt(3.0) * (0.5 * normal_length) / lengths : 0.0;
}

// Whether a face may go from normal n0 to n1 (cross products of its edges, of lengths l0 and
// l1): it keeps some area and turns by at most the limit's angle (cosine `cos_limit`); a face
// of no area may take any direction.
inline bool turn_allowed(const Vec3d& n0, double l0, const Vec3d& n1, double l1, double cos_limit) {
  return l1 > 0 && !(l0 > 0 && n0.dot(n1) < cos_limit * l0 * l1);
}

// Position classes. Only `free` positions move freely; `border` ones move along their border
// edges only; `fixed` ones (non-manifold spots, locked borders) never move.
enum class PositionKind : uint8_t { free, border, fixed };

// A position's state within a pass: untouched, held by a chosen collapse not yet tried, or
// merged (at most one collapse per position and pass).
constexpr uint8_t kFree = 0, kPending = 1, kCollapsed = 2;

// What the simplifier knows of a position, in two bytes. Its kind is set by classify_positions,
// then kept up by try_collapse and fill_triangle_holes.
struct PositionState {
  uint16_t kind : 2;  // PositionKind
  // Counted in prepare, then again at each pass after the first (recount_seams; cut_handle
  // sets those of the positions it splits): a wedge whose last face goes leaves the flags of
  // its position above the truth until then. They rise only where a collapse gives a seam
  // corner's wedges to the position that stays (try_collapse).
  uint16_t on_seam : 1;        // more than one wedge
  uint16_t seam_corner : 1;    // three or more wedges: moves only along a seam (see movable_ends)
  uint16_t faces_changed : 1;  // a collapse of this pass has changed its faces
  uint16_t pass : 2;           // kFree, kPending or kCollapsed in this pass
  uint16_t mark : 2;           // try_collapse's neighbour marks, 0 outside it
};
static_assert(sizeof(PositionState) == 2);
// The share of its collapsible edges, the cheapest, that a pass collapses (see run_pass): a
// quarter, and a tenth near the target. A pass keeps 5 points more of its list (30% or 15%),
// and goes past its share only where many of those edges fail their checks.
constexpr double kPassShare = 0.25, kNearTargetShare = 0.1, kKeptMargin = 0.05;

struct Edge {
  uint32_t a, b;  // positions, a < b
  uint8_t faces;  // live triangles on the edge (1 = border, 3 = "3 or more")
};

// Sums over the live faces around one position, from which the swept volumes of every edge
// at it are assembled without walking its faces again. They are taken in a frame centred on
// the position: every face through it has offset 0 there, so single precision loses nothing
// to cancellation, and the faces of the other end shift by the edge vector. The number of
// corners `neighbour` sums is twice the position's live faces (face_count_).
struct Star {
  float normal[3] = {0, 0, 0};            // sum n, n = (x1 - x0) x (x2 - x0)
  float hessian[6] = {0, 0, 0, 0, 0, 0};  // sum n n^T: xx xy xz yy yz zz
  float neighbour[3] = {0, 0, 0};         // sum of the faces' other corners, relative to the position
};

// An edge as a pass lists it, in 12 bytes (the passes' largest list): its ends, its face
// count, and the cost of collapsing it as the pass began, which orders the collapses. Where
// the merged position goes is worked out again when the collapse is tried, from the surface
// as it is by then.
constexpr uint32_t kPositionBits = 30;  // the face count takes the top two bits
struct Candidate {
  uint32_t a = 0;
  uint32_t b_and_faces = 0;
  float cost = 0;  // finite: the list holds only edges that may collapse
  Edge edge() const {
    return {a, b_and_faces & ((1u << kPositionBits) - 1), static_cast<uint8_t>(b_and_faces >> kPositionBits)};
  }
  static Candidate of(const Edge& e, float cost) { return {e.a, e.b | uint32_t(e.faces) << kPositionBits, cost}; }
};

struct Placement {
  Vec3d point;
  float cost;  // as Candidate::cost
};

// Sums over the faces around an edge for Lindstrom & Turk's memoryless metric ("Fast and
// memory efficient polygonal simplification", 1998): the swept volumes of a collapse are
// linear in the new position v, so their sum and their squares are a linear and a quadratic
// function of v built from these sums.
struct SweptVolume {
  Vec3d normal_sum = Vec3d::Zero();  // sum n: the volume change is (normal_sum.v - offset_sum) / 6
  double offset_sum = 0;
  Eigen::Matrix3d hessian = Eigen::Matrix3d::Zero();  // sum n n^T
  Vec3d linear = Vec3d::Zero();                       // sum n (n.x0)
  double constant = 0;                                // sum (n.x0)^2
  Vec3d neighbour_sum = Vec3d::Zero();
  double neighbours = 0;
  double area = 0;

  // Sum of the squared swept volumes at v (times 36).
  double squared_volume(const Vec3d& v) const {
    return std::max(0.0, v.dot(hessian * v) - 2 * linear.dot(v) + constant);
  }
  // Lindstrom & Turk's placement in order of priority: keep the volume, then minimise the
  // squared swept volumes, then stay near the neighbours' centroid for what is left
  // undetermined (flat spots). The priorities become weights far apart, each term first
  // scaled to unit size. A point more than an edge length from the edge's middle falls back
  // to the middle: keeping the volume of a thin tip (the armadillo's ears at 1%) would put
  // the vertex beyond it, off the surface (Hausdorff maxima of up to 1.8% of the diagonal
  // against 1.0% with the limit, where twice the edge length had been allowed).
  Vec3d placement(const Vec3d& a, const Vec3d& b) const;
};

// The wedges' positions: the input's, until the first cut_handle, which adds wedges (for the
// positions it adds), or the first collapse that gives a seam corner's wedges to the other end,
// which work on a copy; a copy from the start where prepare numbers the wedges anew, unless
// they are one per position in the positions' numbering, whose list stays the identity.
struct WedgePositions {
  const std::vector<uint32_t>* list;
  uint32_t operator[](size_t w) const { return (*list)[w]; }
  size_t size() const { return list->size(); }
};

class Simplifier {
 public:
  Simplifier(const Mesh& input, const SimplifyOptions& options)
      : options_(options), input_(input), wedge_position_{&input.wedge_position} {}

  SimplifyResult run();

 private:
  void prepare();
  void compute_quadrics();
  bool run_pass();
  void build_adjacency();
  void sorted_ring(uint32_t a, std::vector<std::pair<uint32_t, uint32_t>>& ring, bool higher_only = false) const;
  void classify_positions();
  // A star and the area of its faces (0 without attribute channels, where nothing uses it).
  struct StarArea {
    Star star;
    float area = 0;
  };
  // The stars of the positions [first, first + stars.size()), summed once each for the edges
  // listed from them and from the positions just below; others are summed when asked for.
  struct StarWindow {
    uint32_t first = 0;
    std::vector<StarArea> stars;
  };
  StarArea listing_star(const StarWindow& window, uint32_t p) const {
    return p - window.first < window.stars.size() ? window.stars[p - window.first] : star_of(p);
  }
  size_t price_edges_at(uint32_t a, const StarWindow& window, std::vector<std::pair<uint32_t, uint32_t>>& ring,
                        std::vector<Candidate>& found, float keep_up_to) const;
  float estimate_cost_quantile(double share) const;
  size_t list_and_price_edges(float keep_up_to);
  Placement price(const Edge& e, const std::array<uint32_t, 2>& faces, const StarArea& a, const StarArea& b) const;
  std::pair<bool, bool> movable_ends(const Edge& e, const std::array<uint32_t, 2>& faces) const;
  SweptVolume swept_volume(const Edge& e, const std::array<uint32_t, 2>& faces, const StarArea& a,
                           const StarArea& b) const;
  StarArea star_of(uint32_t p) const;
  void reset_pass_marks();
  void recount_seams();
  // The distinct wedges of position p on the faces [first, last), and the seam flags they give.
  template <class FaceIt>
  size_t distinct_wedges(uint32_t p, FaceIt first, FaceIt last) const {
    std::vector<uint32_t> wedges;
    for (; first != last; ++first)
      for (uint32_t w : triangles_[*first])
        if (wedge_position_[w] == p && std::find(wedges.begin(), wedges.end(), w) == wedges.end()) wedges.push_back(w);
    return wedges.size();
  }
  void set_seam_flags(uint32_t p, size_t wedges) { state_[p].on_seam = wedges > 1, state_[p].seam_corner = wedges > 2; }
  // The wedges' positions as a list of its own, copied from the input's on the first call.
  std::vector<uint32_t>& own_wedge_positions() {
    if (own_wedge_position_.empty()) {
      own_wedge_position_.reserve(wedge_position_.size() + spare_wedges_);
      own_wedge_position_.assign(wedge_position_.list->begin(), wedge_position_.list->end());
      wedge_position_.list = &own_wedge_position_;
    }
    return own_wedge_position_;
  }
  // The wedge of position p on face `face`, or UINT32_MAX when p is not one of its corners.
  uint32_t wedge_of(uint32_t face, uint32_t p) const {
    for (uint32_t w : triangles_[face])
      if (wedge_position_[w] == p) return w;
    return UINT32_MAX;
  }
  double swept_border_area(const Edge& e, const Vec3d& v) const;
  double unpaired_wedge_error(uint32_t p, const std::array<uint32_t, 2>& faces, const Vec3d& v) const;
  struct CollapseTally;
  enum class Outcome { collapsed, kept, reaches_out };
  static constexpr uint32_t kAnyBlock = UINT32_MAX;
  // Given a block (assign_blocks), it reads and writes nothing outside it, or reaches out.
  Outcome try_collapse(const Edge& e, float cost_limit, CollapseTally& tally, uint32_t block = kAnyBlock);
  void add_up(CollapseTally& tally);
  void assign_blocks();
  uint32_t block_of(uint32_t p) const { return position_block_.empty() ? 0 : position_block_[p]; }
  void prefetch_faces(const Edge& e) const;
  void collapse_in_blocks(const LargeVector<uint32_t>& batch, float pass_limit);
  bool fill_triangle_holes();
  bool resolve_blocked_loops(bool last_resort);
  bool left_arc(uint32_t p, uint32_t prev, uint32_t next, std::vector<uint32_t>& arc) const;
  static constexpr int kLeftClosed = 0, kRightClosed = 1, kSidesMeet = 2, kSidesUnknown = 3;
  int sides_meet(const std::array<uint32_t, 3>& loop, const std::vector<uint32_t>& left,
                 const std::vector<uint32_t>& right, std::vector<uint32_t>& closed) const;
  bool cut_handle(const std::array<uint32_t, 3>& loop, const std::array<std::vector<uint32_t>, 3>& left,
                  const std::array<std::vector<uint32_t>, 3>& right);
  uint32_t right_face_on_loop(const std::array<uint32_t, 3>& loop, int i, const std::vector<uint32_t>& right) const;
  double tip_error(const std::array<uint32_t, 3>& loop, const std::vector<uint32_t>& faces) const;
  void remove_tip(const std::array<uint32_t, 3>& loop, const std::array<uint32_t, 3>& cap,
                  const std::vector<uint32_t>& faces);
  void add_triangle(const Triangle& wedges, uint32_t origin);
  void compact_triangles();
  void list_triangle_origins();  // writes out the identity the empty list stands for
  enum class Removal { debris, until_target };
  bool drop_components(Removal which);
  SimplifyResult finish();

  // Positions are kept in model units and single precision, as the output holds them (so that
  // those that never move stay exact), and worked on in the internal frame in double.
  Vec3d to_internal(const Vec3f& model) const { return (model.cast<double>() - centre_) * inverse_scale_; }
  Vec3f to_model(const Vec3d& internal) const { return (internal * scale_ + centre_).cast<float>(); }
  Vec3d position(uint32_t p) const { return to_internal(positions_[p]); }
  Vec3d current(uint32_t wedge) const { return position(wedge_position_[wedge]); }

  SimplifyOptions options_;
  const Mesh& input_;
  Vec3d centre_{0, 0, 0};
  double scale_ = 1;  // model units per internal unit
  double inverse_scale_ = 1;

  // Working state, indexed by the input's numbering or one of the simplifier's own (see
  // prepare), and past it the copies cut_handle adds.
  LargeVector<Vec3f> positions_;              // model units (see to_internal())
  WedgePositions wedge_position_;             // changes only for a seam corner's wedges (try_collapse)
  std::vector<uint32_t> own_wedge_position_;  // the list once numbered anew, a handle is cut or such wedges move
  LargeVector<Triangle> triangles_;           // wedge indices
  // The input triangle each one comes from; empty while that is the identity (until the
  // first triangle goes), which spares the first pass, the run's peak, 4 bytes per triangle.
  // Triangles added meanwhile (closing holes) are the last ones; their origins are listed in
  // added_origin_ until then. Listed from the start where prepare numbers the mesh anew.
  LargeVector<uint32_t> triangle_origin_;
  std::vector<uint32_t> added_origin_;
  uint32_t origin_of(size_t t) const {
    if (!triangle_origin_.empty()) return triangle_origin_[t];
    const size_t identity = triangles_.size() - added_origin_.size();
    return t < identity ? static_cast<uint32_t>(t) : added_origin_[t - identity];
  }
  LargeVector<char> triangle_alive_;
  size_t live_triangles_ = 0;
  LargeVector<StoredQuadric> quadrics_;  // each centred on its position
  // Position p's quadric for coordinates relative to `origin`.
  Quadric quadric_at(uint32_t p, const Vec3d& origin) const {
    return quadrics_[p].expand().shifted(origin - position(p));
  }
  LargeVector<uint32_t> position_forward_;  // merged positions point to their survivor
  LargeVector<PositionState> state_;
  PositionKind kind(uint32_t p) const { return PositionKind(state_[p].kind); }
  Mesh attributes_;  // per-wedge attributes, updated on collapse
  // Attribute channels (normal xyz, uv0, uv1, rgba) with their weights, and per wedge an
  // attribute quadric over them all plus the area it stands for.
  struct Channel {
    enum class Source { normal, uv0, uv1, color } source;
    int component = 0;
    double weight = 1;
    float low = 0, high = 0;  // the input's range
    // Its value at wedge w of `mesh` (Mesh or const Mesh): the working copy attributes_, or the input.
    template <class MeshType>
    auto& at(MeshType& mesh, uint32_t w) const {
      switch (source) {
        case Source::normal:
          return mesh.normals[w][component];
        case Source::uv0:
          return mesh.uvs[0][w][component];
        case Source::uv1:
          return mesh.uvs[1][w][component];
        default:
          return mesh.colors[w][component];
      }
    }
  };
  std::vector<Channel> channels_;  // at most kMaxChannels
  // Per wedge, its AttributeQuadric in AttributeQuadric::floats(channels_.size()) floats:
  // single precision, relative to the wedge's reference (reference_wedge), where the terms
  // are of the size of the attribute's variation around it. Relative to the model's centre
  // and to 0, the offsets d = s - g.p of a small UV chart, or of UVs that tile a texture, would
  // be large, and single precision would keep a few digits of their errors.
  LargeVector<float> attribute_quadrics_;
  LargeVector<double> attribute_weight_;  // per wedge: the area its quadric stands for
  const float* attribute_quadric(uint32_t w) const {
    return &attribute_quadrics_[w * AttributeQuadric::floats(channels_.size())];
  }
  float* attribute_quadric(uint32_t w) { return &attribute_quadrics_[w * AttributeQuadric::floats(channels_.size())]; }
  // Where prepare numbers the positions and wedges anew, per place the input's position, and
  // the input's wedge unless the wedges are one per position in the positions' numbering
  // (then the same). Empty otherwise.
  LargeVector<uint32_t> input_position_, input_wedge_;
  // The input wedge whose place and values are the reference of wedge w's attribute quadric:
  // itself, or for a wedge cut_handle adds, that of the wedge it copies.
  std::vector<uint32_t> added_wedge_reference_;
  uint32_t reference_wedge(uint32_t w) const {
    const size_t inputs = input_.wedge_count();
    if (w >= inputs) return added_wedge_reference_[w - inputs];
    return !input_wedge_.empty() ? input_wedge_[w] : !input_position_.empty() ? input_position_[w] : w;
  }
  Vec3d reference_point(uint32_t w) const {
    return to_internal(input_.positions[input_.wedge_position[reference_wedge(w)]]);
  }
  double reference_value(size_t j, uint32_t w) const {
    return channels_[j].weight * channels_[j].at(input_, reference_wedge(w));
  }
  // Where wedges wa and wb merge at a point v (`at_a` and `at_b`: v relative to their
  // references), the value each channel takes (times its weight, into `values` when given)
  // and the attribute error left there. Each quadric is evaluated in its own frame, where no
  // terms cancel. The wedges' areas must not sum to 0.
  double merged_attributes(uint32_t wa, uint32_t wb, const Vec3d& at_a, const Vec3d& at_b,
                           double* values = nullptr) const;

  // Per pass. Most keep their memory from pass to pass; the edge list and the adjacency are
  // returned when the triangles are compacted (see compact_triangles).
  // The cheap edges that may collapse, with their costs, listed from their lower positions;
  // run_pass sorts them by cost.
  LargeVector<Candidate> candidates_;
  std::vector<std::vector<Candidate>> chunk_scratch_;
  LargeVector<uint32_t> batch_, deferred_, deferred_next_;
  LargeVector<uint32_t> adjacency_offset_, adjacency_;  // position -> live triangles (CSR)
  StarWindow star_window_;                              // list_and_price_edges'
  // Live faces per position, kept through the pass's collapses.
  LargeVector<uint32_t> face_count_;
  double max_error_internal_ = 0;
  double cos_normal_change_ = 1;                  // of options_.max_normal_change_degrees
  bool keep_every_edge_ = false;                  // once a cut list ran out (see run_pass)
  bool lists_trimmed_ = false;                    // by the first compaction (see compact_triangles)
  double kept_share_ = kPassShare + kKeptMargin;  // of the edges the pass lists, while cut
  double reached_error_ = 0;
  double collapse_error_ = 0;  // of the collapses alone, which a tip may not exceed (resolve_blocked_loops)
  size_t collapses_ = 0, passes_ = 0, handles_cut_ = 0, tips_flattened_ = 0;
  size_t spare_positions_ = 0, spare_wedges_ = 0, spare_triangles_ = 0;  // room for cuts and fills (see prepare)
  // Loops of three edges that no face closes, where the link condition kept an edge of the
  // loop from collapsing (see resolve_blocked_loops).
  std::vector<std::array<uint32_t, 3>> handle_loops_;
  // What collapses change beyond the surface, and their scratch lists (no allocation per
  // collapse): one tally for collapses in order, and one per block of positions while blocks
  // collapse in parallel (collapse_in_blocks), added up in block order (add_up).
  struct CollapseTally {
    std::vector<std::pair<uint32_t, uint32_t>> pairs;
    std::vector<uint32_t> a_wedges, b_wedges, neighbours_a, neighbours_b, common;
    size_t removed_triangles = 0, collapses = 0;
    double collapse_error = 0;
    std::vector<std::array<uint32_t, 3>> handle_loops;
  };
  CollapseTally in_order_;
  std::vector<CollapseTally> block_tallies_;
  uint32_t blocks_ = 1;
  LargeVector<uint8_t> position_block_;  // per position its block, empty while there is one block
};

}  // namespace meshlod::simplifier
