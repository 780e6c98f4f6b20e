// Edge-collapse simplification, in the order it runs:
//   1. prepare: the centre and scale of a unit internal frame (positions stay in model units
//      and single precision, and are worked on in that frame in double); join a position's
//      wedges that carry the same attributes; drop faces with a repeated position;
//   2. quadrics: area-weighted face planes, plus constraint planes along open borders,
//      attribute seams (Garland & Heckbert 1997) and folds (thin fins' knife edges): they
//      measure the distance to the original that error bounds and reports speak of, and place
//      vertices along borders;
//   3. passes until a stop condition holds: build position -> triangle adjacency, classify
//      positions (once), list the edges and price each in parallel from the sums over its
//      ends' faces (their "stars", summed in a window that slides with the listing:
//      Lindstrom & Turk's volume-preserving placement and swept-volume cost, plus the
//      quadric distance, the ends' move off the surface and the attribute error), keeping
//      the cheap end of the list only, then choose the cheapest edges in cost order, at most
//      one collapse per position and pass, and collapse them in batches in edge order, each
//      priced again (on the surface as the pass has left it) and checked against the link
//      condition, face flips, slivers and seam consistency;
//   4. compact the wedges and positions that survive and return provenance.
#include "meshlod/simplify.h"

#include "meshlod/closest_point.h"
#include "meshlod/memory.h"

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <set>
#include <unordered_map>
#include <unordered_set>

namespace meshlod {

namespace {

using Vec3d = Eigen::Vector3d;

// Symmetric 4x4 quadric in the upper triangle: the squared distance to a set of weighted
// planes is v^T A v + 2 b.v + c. `weight` is the total weight (area) it stands for.
struct Quadric {
  double a00 = 0, a01 = 0, a02 = 0, a11 = 0, a12 = 0, a22 = 0, b0 = 0, b1 = 0, b2 = 0, c = 0, weight = 0;

  static Quadric plane(const Vec3d& n, double d, double w) {  // n.x + d = 0, |n| = 1
    Quadric q;
    q.a00 = w * n.x() * n.x(), q.a01 = w * n.x() * n.y(), q.a02 = w * n.x() * n.z();
    q.a11 = w * n.y() * n.y(), q.a12 = w * n.y() * n.z(), q.a22 = w * n.z() * n.z();
    q.b0 = w * n.x() * d, q.b1 = w * n.y() * d, q.b2 = w * n.z() * d, q.c = w * d * d;
    q.weight = w;
    return q;
  }
  Quadric& operator+=(const Quadric& o) {
    a00 += o.a00, a01 += o.a01, a02 += o.a02, a11 += o.a11, a12 += o.a12, a22 += o.a22;
    b0 += o.b0, b1 += o.b1, b2 += o.b2, c += o.c, weight += o.weight;
    return *this;
  }
  double evaluate(const Vec3d& v) const {
    const double x = v.x(), y = v.y(), z = v.z();
    return a00 * x * x + 2 * a01 * x * y + 2 * a02 * x * z + a11 * y * y + 2 * a12 * y * z + a22 * z * z +
           2 * (b0 * x + b1 * y + b2 * z) + c;
  }
  Eigen::Matrix3d matrix() const {
    Eigen::Matrix3d m;
    m << a00, a01, a02, a01, a11, a12, a02, a12, a22;
    return m;
  }
  Vec3d vector() const { return {b0, b1, b2}; }
  // The same quadric for coordinates taken from an origin moved by -delta (x = x' + delta).
  Quadric shifted(const Vec3d& delta) const {
    Quadric q = *this;
    const Vec3d ad = matrix() * delta;
    q.b0 += ad.x(), q.b1 += ad.y(), q.b2 += ad.z();
    q.c += 2 * vector().dot(delta) + delta.dot(ad);
    return q;
  }
};

Quadric operator+(Quadric a, const Quadric& b) {
  return a += b;
}

// A quadric as stored per position, in single precision and in a frame centred on the
// position: there its terms are of the size of the errors they measure, so they keep their
// precision, where in a frame centred on the model c and b.v would cancel to a few digits.
struct StoredQuadric {
  float a00 = 0, a01 = 0, a02 = 0, a11 = 0, a12 = 0, a22 = 0, b0 = 0, b1 = 0, b2 = 0, c = 0, weight = 0;

  StoredQuadric() = default;
  explicit StoredQuadric(const Quadric& q)
      : a00(float(q.a00)),
        a01(float(q.a01)),
        a02(float(q.a02)),
        a11(float(q.a11)),
        a12(float(q.a12)),
        a22(float(q.a22)),
        b0(float(q.b0)),
        b1(float(q.b1)),
        b2(float(q.b2)),
        c(float(q.c)),
        weight(float(q.weight)) {}
  Quadric expand() const { return {a00, a01, a02, a11, a12, a22, b0, b1, b2, c, weight}; }
};

// Error of a quadric at v as a distance: the weighted RMS distance to its planes.
double quadric_distance(const Quadric& q, const Vec3d& v) {
  return q.weight > 0 ? std::sqrt(std::max(0.0, q.evaluate(v)) / q.weight) : 0.0;
}

// The minimiser of q, if the system is well conditioned and the point stays near the edge;
// otherwise the minimiser on the segment [a, b].
Vec3d optimal_point(const Quadric& q, const Vec3d& a, const Vec3d& b) {
  const Eigen::Matrix3d m = q.matrix();
  // det > eps trace^3 implies smallest / largest eigenvalue > eps (the matrix is positive
  // semi-definite): a cheap conditioning test. Flat or cylindrical neighbourhoods fail it.
  const double trace = m.trace();
  const double det = m.determinant();
  if (trace > 0 && det > 1e-6 * trace * trace * trace) {
    const Vec3d v = m.inverse() * -q.vector();
    const double reach = 2.0 * (b - a).norm();
    if (v.allFinite() && (v - 0.5 * (a + b)).squaredNorm() <= reach * reach) return v;
  }
  // Along the segment: minimise q(a + t (b - a)), a quadratic in t.
  const Vec3d d = b - a;
  const double curvature = d.dot(m * d);
  const double slope = d.dot(m * a + q.vector());
  const double t = curvature > 0 ? std::clamp(-slope / curvature, 0.0, 1.0) : 0.5;
  return a + t * d;
}

// Attribute quadrics after Hoppe ("New quadric metric for simplifying meshes with appearance
// attributes", 1999): each face carries, per attribute channel j, the linear field
// s_j(p) = g_j.p + d_j that interpolates its corners; a wedge sums area * (s_j(v) - s_j)^2
// over the faces around it and its channels. For a vertex at v the best value of channel j is
// s_j* = (e_j.v + f_j) / w, with w the area, and what is left is the attribute error (with v
// and s_j relative to the wedge's reference, as the stored quadrics are: see
// Simplifier::attribute_quadrics_).
// Channels are pre-multiplied by their weight. As in Hoppe's paper, the sums that do not meet
// a channel's value s_j (of a g g^T, a d g and a d^2) are summed over the channels too, and
// only e_j and f_j are kept per channel: 10 + 4 m numbers per wedge, where a quadric of its
// own per channel would take 14 m.
constexpr size_t kMaxChannels = 11;  // normal xyz, uv0 uv, uv1 uv, rgba
struct AttributeQuadric {
  static constexpr size_t kShared = 10;  // m, gd and dd
  double m[6] = {0, 0, 0, 0, 0, 0};      // sum_j sum a g_j g_j^T: xx xy xz yy yz zz
  double gd[3] = {0, 0, 0};              // sum_j sum a d_j g_j
  double dd = 0;                         // sum_j sum a d_j^2
  double e[kMaxChannels][3] = {};        // sum a g_j
  double f[kMaxChannels] = {};           // sum a d_j

  static size_t floats(size_t channels) { return kShared + 4 * channels; }
  // As stored, in single precision (see Simplifier::attribute_quadric).
  void load(const float* q, size_t channels) {
    std::copy(q, q + 6, m), std::copy(q + 6, q + 9, gd), dd = q[9];
    for (size_t j = 0; j < channels; ++j)
      std::copy(q + kShared + 4 * j, q + kShared + 4 * j + 3, e[j]), f[j] = q[kShared + 4 * j + 3];
  }
  void store(float* q, size_t channels) const {
    std::copy(m, m + 6, q), std::copy(gd, gd + 3, q + 6), q[9] = float(dd);
    for (size_t j = 0; j < channels; ++j)
      std::copy(e[j], e[j] + 3, q + kShared + 4 * j), q[kShared + 4 * j + 3] = float(f[j]);
  }
  // One face's field g.p + d of channel j, over the area `area`.
  void add_face(size_t j, const Vec3d& g, double d, double area) {
    const double ag[3] = {area * g.x(), area * g.y(), area * g.z()};
    m[0] += ag[0] * g.x(), m[1] += ag[0] * g.y(), m[2] += ag[0] * g.z();
    m[3] += ag[1] * g.y(), m[4] += ag[1] * g.z(), m[5] += ag[2] * g.z();
    for (int k = 0; k < 3; ++k) gd[k] += d * ag[k], e[j][k] += ag[k];
    dd += area * d * d;
    f[j] += area * d;
  }
  void add(const AttributeQuadric& o, size_t channels) {
    for (int k = 0; k < 6; ++k) m[k] += o.m[k];
    for (int k = 0; k < 3; ++k) gd[k] += o.gd[k];
    dd += o.dd;
    for (size_t j = 0; j < channels; ++j) {
      for (int k = 0; k < 3; ++k) e[j][k] += o.e[j][k];
      f[j] += o.f[j];
    }
  }
  // The same quadric, of total area `area`, for points and values taken relative to a
  // reference moved by delta and value_delta[j]: each face's d_j becomes
  // d_j + g_j.delta - value_delta[j].
  void reframe(double area, const Vec3d& delta, const double* value_delta, size_t channels) {
    const double x = delta.x(), y = delta.y(), z = delta.z();
    const double m_delta[3] = {m[0] * x + m[1] * y + m[2] * z, m[1] * x + m[3] * y + m[4] * z,
                               m[2] * x + m[4] * y + m[5] * z};
    dd += 2 * (gd[0] * x + gd[1] * y + gd[2] * z) + m_delta[0] * x + m_delta[1] * y + m_delta[2] * z;
    for (int k = 0; k < 3; ++k) gd[k] += m_delta[k];
    for (size_t j = 0; j < channels; ++j) {
      const double rho = value_delta[j], e_delta = e[j][0] * x + e[j][1] * y + e[j][2] * z;
      dd += -2 * rho * (f[j] + e_delta) + rho * rho * area;
      for (int k = 0; k < 3; ++k) gd[k] -= rho * e[j][k];
      f[j] += e_delta - rho * area;
    }
  }
};

// Evaluations straight from the stored floats (an expanded copy on the stack costs more to
// read back than the arithmetic): sum_j sum a (g_j.v + d_j)^2, and sum a (g_j.v + d_j).
double attribute_squares(const float* q, const Vec3d& v) {
  const double x = v.x(), y = v.y(), z = v.z();
  return double(q[0]) * x * x + 2 * double(q[1]) * x * y + 2 * double(q[2]) * x * z + double(q[3]) * y * y +
         2 * double(q[4]) * y * z + double(q[5]) * z * z +
         2 * (double(q[6]) * x + double(q[7]) * y + double(q[8]) * z) + double(q[9]);
}
double attribute_sum(const float* q, size_t j, const Vec3d& v) {
  const float* c = q + AttributeQuadric::kShared + 4 * j;
  return double(c[0]) * v.x() + double(c[1]) * v.y() + double(c[2]) * v.z() + double(c[3]);
}

// m^-1 r by cofactors for a symmetric 3x3 m, which is positive definite wherever it is used
// (regularised); NaN when singular.
Vec3d solve_symmetric(const Eigen::Matrix3d& m, const Vec3d& r) {
  const double c00 = m(1, 1) * m(2, 2) - m(1, 2) * m(1, 2), c01 = m(0, 2) * m(1, 2) - m(0, 1) * m(2, 2),
               c02 = m(0, 1) * m(1, 2) - m(0, 2) * m(1, 1), c11 = m(0, 0) * m(2, 2) - m(0, 2) * m(0, 2),
               c12 = m(0, 1) * m(0, 2) - m(0, 0) * m(1, 2), c22 = m(0, 0) * m(1, 1) - m(0, 1) * m(0, 1);
  const double det = m(0, 0) * c00 + m(0, 1) * c01 + m(0, 2) * c02;
  if (!(std::abs(det) > 0)) return Vec3d::Constant(std::numeric_limits<double>::quiet_NaN());
  return Vec3d(c00 * r.x() + c01 * r.y() + c02 * r.z(), c01 * r.x() + c11 * r.y() + c12 * r.z(),
               c02 * r.x() + c12 * r.y() + c22 * r.z()) /
         det;
}

// x^(1/3) for the costs, a few times faster than std::cbrt, which took a tenth of a price: an
// estimate from the exponent bits (within 5%, as in fdlibm's cbrt) and two steps of Halley's
// iteration, each of which cubes the relative error (to below 1e-12). The float cost it goes
// into then rounds as it did with std::cbrt except within 1e-12 of a rounding midpoint (the
// outputs of every scan tried were identical). Normal numbers up to 2^1000 only, where the
// estimate and the steps hold: others, which no cost reaches, go to std::cbrt.
double cube_root(double x) {
  if (!(x >= std::numeric_limits<double>::min() && x <= 0x1p1000)) return std::cbrt(x);
  uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  bits = (bits >> 32) / 3 + 715094163;  // fdlibm's B1: the exponent's bias, a third of it
  bits <<= 32;
  double y;
  std::memcpy(&y, &bits, sizeof y);
  for (int step = 0; step < 2; ++step) {
    const double y3 = y * y * y;
    y *= (y3 + 2 * x) / (2 * y3 + x);
  }
  return y;
}

// 1 for an equilateral triangle, 0 for a degenerate one; `normal_length` is
// |(p1 - p0) x (p2 - p0)|, twice the area, which the caller has at hand.
double triangle_quality(const Vec3d& p0, const Vec3d& p1, const Vec3d& p2, double normal_length) {
  const double lengths = (p1 - p0).squaredNorm() + (p2 - p1).squaredNorm() + (p0 - p2).squaredNorm();
  return lengths > 0 ? 4.0 * std::sqrt(3.0) * (0.5 * normal_length) / lengths : 0.0;
}

// Whether a face may go from normal n0 to n1 (cross products of its edges, of lengths l0 and
// l1): it keeps some area and turns by at most the limit's angle (cosine `cos_limit`); a face
// of no area may take any direction.
bool turn_allowed(const Vec3d& n0, double l0, const Vec3d& n1, double l1, double cos_limit) {
  return l1 > 0 && !(l0 > 0 && n0.dot(n1) < cos_limit * l0 * l1);
}

double distance_to_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Eigen::Vector2d w = closest_on_triangle(p, a, b, c);
  return (a + w[0] * (b - a) + w[1] * (c - a) - p).norm();
}

// Position classes. Only `free` positions move freely; `border` ones move along their border
// edges only; `fixed` ones (non-manifold spots, locked borders) never move.
constexpr size_t kMaxValence = 24;
constexpr double kDistanceWeight = 4.0, kHeightWeight = 1.0;
// Weight of a full fold's constraint planes (see fold_share), relative to the faces' own
// planes like SimplifyOptions::border_weight, but larger: a fin's rim needs them to hold
// against the pull of its two flat sides, which carry all of the quadric's area.
constexpr double kFoldWeight = 300.0;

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
// How many collapses ahead in a batch their faces are fetched (2 and 4 measured the same).
constexpr size_t kPrefetchAhead = 4;
// The share of its collapsible edges, the cheapest, that a pass collapses (see run_pass): a
// quarter, and a tenth near the target. A pass keeps 5 points more of its list (30% or 15%),
// and goes past its share only where many of those edges fail their checks.
constexpr double kPassShare = 0.25, kNearTargetShare = 0.1, kKeptMargin = 0.05;
// The most faces a tip pinched off at a loop of three edges may have to give way to a
// triangle (see resolve_blocked_loops); the coral's at 1% have 3 to 131.
constexpr size_t kMaxTipFaces = 256;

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
  Vec3d placement(const Vec3d& a, const Vec3d& b) const {
    constexpr double kVolumeWeight = 1e-1, kShapeWeight = 1e-5;
    Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
    Vec3d r = Vec3d::Zero();
    const double n2 = normal_sum.squaredNorm(), trace = hessian.trace();
    if (n2 > 0) m += normal_sum * normal_sum.transpose() / n2, r += normal_sum * (offset_sum / n2);
    if (trace > 0) m += kVolumeWeight / trace * hessian, r += kVolumeWeight / trace * linear;
    if (neighbours > 0) m += kShapeWeight * Eigen::Matrix3d::Identity(), r += kShapeWeight / neighbours * neighbour_sum;
    const Vec3d v = solve_symmetric(m, r);
    const Vec3d middle = 0.5 * (a + b);
    return v.allFinite() && (v - middle).squaredNorm() <= (b - a).squaredNorm() ? v : middle;
  }
};

// The wedges' positions: the input's, until the first cut_handle, which adds wedges (for the
// positions it adds), or the first collapse that gives a seam corner's wedges to the other end,
// which work on a copy.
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
  bool try_collapse(const Edge& e, float cost_limit);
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

  // Working state, indexed by the input's numbering (and past it, the copies cut_handle adds).
  LargeVector<Vec3f> positions_;              // model units (see to_internal())
  WedgePositions wedge_position_;             // changes only for a seam corner's wedges (try_collapse)
  std::vector<uint32_t> own_wedge_position_;  // the list once a handle is cut or such wedges move
  LargeVector<Triangle> triangles_;           // wedge indices
  // The input triangle each one comes from; empty while that is the identity (until the
  // first triangle goes), which spares the first pass, the run's peak, 4 bytes per triangle.
  // Triangles added meanwhile (closing holes) are the last ones; their origins are listed in
  // added_origin_ until then.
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
  // The input wedge whose place and values are the reference of wedge w's attribute quadric:
  // itself, or for a wedge cut_handle adds, that of the wedge it copies.
  std::vector<uint32_t> added_wedge_reference_;
  uint32_t reference_wedge(uint32_t w) const {
    const size_t inputs = input_.wedge_count();
    return w < inputs ? w : added_wedge_reference_[w - inputs];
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
                           double* values = nullptr) const {
    const float *qa = attribute_quadric(wa), *qb = attribute_quadric(wb);
    const double area_a = attribute_weight_[wa], area_b = attribute_weight_[wb];
    const double inverse_area = 1.0 / (area_a + area_b);
    double error = attribute_squares(qa, at_a) + attribute_squares(qb, at_b);
    for (size_t j = 0; j < channels_.size(); ++j) {
      const double ra = reference_value(j, wa), rb = reference_value(j, wb);
      const double sum_a = attribute_sum(qa, j, at_a), sum_b = attribute_sum(qb, j, at_b);
      const double value = (sum_a + ra * area_a + sum_b + rb * area_b) * inverse_area;
      const double sa = value - ra, sb = value - rb;
      error += area_a * sa * sa - 2 * sa * sum_a + area_b * sb * sb - 2 * sb * sum_b;
      if (values) values[j] = value;
    }
    return std::max(0.0, error);
  }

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
  struct Scratch {  // reused by every try_collapse: no allocation per collapse
    std::vector<std::pair<uint32_t, uint32_t>> pairs;
    std::vector<uint32_t> a_wedges, b_wedges, neighbours_a, neighbours_b, common;
  } scratch_;
};

void Simplifier::prepare() {
  const BoundingBox box = bounding_box(input_);
  centre_ = (0.5 * (box.min + box.max)).cast<double>();
  scale_ = std::max<double>(box.diagonal(), 1e-30);
  inverse_scale_ = 1.0 / scale_;
  // Cuts add positions, wedges and triangles (cut_handle), filled holes triangles
  // (fill_triangle_holes, from the first pass, the run's peak): with topology change the
  // arrays get room for them before they are filled, where growing a full one would hold two
  // copies at once (the half-resolution dragon's 2,199 border loops: 170 -> 160 B per vertex
  // at 10%). Mapped memory that is never written costs nothing.
  if (options_.allow_topology_change) {
    spare_positions_ = input_.positions.size() / 32 + 64;
    spare_wedges_ = input_.wedge_count() / 32 + 64;
    spare_triangles_ = input_.triangles.size() / 32 + 64;
  }
  positions_.reserve(input_.positions.size() + spare_positions_);
  positions_.assign(input_.positions.begin(), input_.positions.end());
  auto copy_with_room = [&](auto& to, const auto& from) {
    if (from.empty()) return;
    to.reserve(from.size() + spare_wedges_);
    to.assign(from.begin(), from.end());
  };
  copy_with_room(attributes_.normals, input_.normals);
  for (int s = 0; s < 2; ++s) copy_with_room(attributes_.uvs[s], input_.uvs[s]);
  copy_with_room(attributes_.colors, input_.colors);
  using Source = Channel::Source;
  for (int k = 0; k < 3 && attributes_.has_normals(); ++k)
    channels_.push_back({Source::normal, k, options_.normal_weight});
  for (int s = 0; s < 2; ++s)
    for (int k = 0; k < 2 && attributes_.has_uvs(s); ++k)
      channels_.push_back({s == 0 ? Source::uv0 : Source::uv1, k, options_.uv_weight});
  for (int k = 0; k < 4 && attributes_.has_colors(); ++k)
    channels_.push_back({Source::color, k, options_.color_weight});
  for (Channel& channel : channels_) {
    channel.low = std::numeric_limits<float>::infinity(), channel.high = -channel.low;
    for (uint32_t w = 0; w < wedge_position_.size(); ++w) {
      const float value = channel.at(input_, w);
      channel.low = std::min(channel.low, value), channel.high = std::max(channel.high, value);
    }
  }
  // Wedges of one position whose attributes are all equal split nothing (load_mesh joins them,
  // a mesh built in code may not): they become one, so that no seam holds the collapses to a
  // line that is not there. Each wedge takes the first one of its position with the same
  // values; the distinct ones of a position are chained.
  LargeVector<uint32_t> same_wedge(wedge_position_.size()), next_distinct(wedge_position_.size(), UINT32_MAX);
  {
    LargeVector<uint32_t> first_distinct(positions_.size(), UINT32_MAX);
    auto same_values = [&](uint32_t v, uint32_t w) {
      for (const Channel& channel : channels_)
        if (!(channel.at(input_, v) == channel.at(input_, w))) return false;
      return true;
    };
    for (uint32_t w = 0; w < wedge_position_.size(); ++w) {
      uint32_t* link = &first_distinct[wedge_position_[w]];
      while (*link != UINT32_MAX && !same_values(*link, w)) link = &next_distinct[*link];
      if (*link == UINT32_MAX) *link = w;
      same_wedge[w] = *link;
    }
  }
  LargeVector<uint32_t>().swap(next_distinct);
  triangles_.reserve(input_.triangles.size() + spare_triangles_);
  bool identity = true;  // no face dropped so far
  for (size_t t = 0; t < input_.triangles.size(); ++t) {
    const Triangle p = input_.position_triangle(t);
    if (p[0] == p[1] || p[1] == p[2] || p[0] == p[2]) continue;
    if (identity && triangles_.size() != t) {
      identity = false;
      list_triangle_origins();
    }
    if (!identity) triangle_origin_.push_back(static_cast<uint32_t>(t));
    const Triangle& wedges = input_.triangles[t];
    triangles_.push_back({same_wedge[wedges[0]], same_wedge[wedges[1]], same_wedge[wedges[2]]});
  }
  LargeVector<uint32_t>().swap(same_wedge);
  triangle_alive_.reserve(triangles_.size() + spare_triangles_);
  triangle_alive_.assign(triangles_.size(), 1);
  live_triangles_ = triangles_.size();
  state_.reserve(positions_.size() + spare_positions_);
  state_.assign(positions_.size(), PositionState{});
  LargeVector<uint32_t> first_wedge(positions_.size(), UINT32_MAX), second_wedge(positions_.size(), UINT32_MAX);
  for (const Triangle& t : triangles_)
    for (uint32_t w : t) {
      const uint32_t p = wedge_position_[w];
      if (first_wedge[p] == UINT32_MAX) first_wedge[p] = w;
      if (first_wedge[p] == w) continue;
      if (second_wedge[p] == UINT32_MAX) second_wedge[p] = w;
      state_[p].on_seam = 1;
      state_[p].seam_corner |= second_wedge[p] != w;
    }
  position_forward_.reserve(positions_.size() + spare_positions_);
  position_forward_.resize(positions_.size());
  std::iota(position_forward_.begin(), position_forward_.end(), 0u);
  max_error_internal_ = options_.max_error / scale_;
  cos_normal_change_ = std::cos(options_.max_normal_change_degrees * M_PI / 180.0);
}

// How much of a fold an interior edge is, from its two faces' normals: 0 up to a turn of
// 107 degrees (cosine -0.3), rising to 1 where the faces fold flat onto each other, the knife
// edge of a thin fin. There the faces' planes all contain the direction in which the edge
// would retreat across the fin, so their quadrics let it go for nothing.
double fold_share(const Vec3d& normal, const Vec3d& opposite_normal) {
  constexpr double kFoldStart = 0.3;
  const double dot = normal.dot(opposite_normal);
  if (!(dot < 0)) return 0;  // nearly every edge: a turn of at most 90 degrees
  const double cosine = dot / std::sqrt(normal.squaredNorm() * opposite_normal.squaredNorm());
  return std::isfinite(cosine) ? std::clamp((-cosine - kFoldStart) / (1 - kFoldStart), 0.0, 1.0) : 0.0;
}

void Simplifier::compute_quadrics() {
  // Constraint planes through border, seam and fold edges, perpendicular to their face, keep
  // those curves in place. A seam edge is one whose two faces use different wedges at an end;
  // a fold edge one whose faces nearly fold onto each other (fold_share). They are found
  // first and added after the faces' planes.
  struct Constraint {
    uint32_t a, b;
    Vec3d normal;
    double weight;
  };
  build_adjacency();
  // Per position a, the edges of its faces that leave it and those that come into it: an edge
  // a -> b is interior and no seam when exactly one face runs b -> a, with the same wedges
  // (it may still be a fold). Blocks of positions are searched in parallel and their finds
  // joined in block order.
  struct HalfEdge {
    uint32_t other, wedge_other, wedge_a, wedge_third;  // the far end, the wedges, the face's third corner
  };
  constexpr uint32_t block = 4096;
  const uint32_t position_count = static_cast<uint32_t>(positions_.size());
  std::vector<std::vector<Constraint>> found((position_count + block - 1) / block);
  tbb::parallel_for(uint32_t(0), uint32_t(found.size()), [&](uint32_t block_index) {
    std::vector<HalfEdge> leaving, coming;
    for (uint32_t a = block_index * block; a < std::min(position_count, (block_index + 1) * block); ++a) {
      leaving.clear(), coming.clear();
      for (uint32_t i = adjacency_offset_[a]; i < adjacency_offset_[a + 1]; ++i) {
        const Triangle& t = triangles_[adjacency_[i]];
        for (int k = 0; k < 3; ++k)
          if (wedge_position_[t[k]] == a) {
            const uint32_t next = t[(k + 1) % 3], previous = t[(k + 2) % 3];
            leaving.push_back({wedge_position_[next], next, t[k], previous});
            coming.push_back({wedge_position_[previous], previous, t[k], next});
          }
      }
      for (const HalfEdge& edge : leaving) {
        int others = 0;
        bool seam = false;
        uint32_t opposite_third = UINT32_MAX;
        for (const HalfEdge& back : coming)
          if (back.other == edge.other) {
            ++others;
            seam |= back.wedge_other != edge.wedge_other || back.wedge_a != edge.wedge_a;
            opposite_third = back.wedge_third;
          }
        const uint32_t b = edge.other;
        const Vec3d pa = position(a), pb = position(b), pc = current(edge.wedge_third);
        const Vec3d face_normal = (pb - pa).cross(pc - pa);
        // A border, a seam, or an edge with more faces than one each way.
        double weight = options_.border_weight;
        if (others == 1) {
          const double fold = kFoldWeight * fold_share(face_normal, (pa - pb).cross(current(opposite_third) - pb));
          weight = seam ? std::max(weight, fold) : fold;
          if (!(weight > 0)) continue;
        }
        const Vec3d normal = (pb - pa).cross(face_normal).normalized();
        if (!normal.allFinite()) continue;
        // Each side adds its own plane for a seam or a fold; a border has one side.
        // The plane passes through a and, being perpendicular to the edge's face, through b.
        found[block_index].push_back({a, b, normal, weight * (pb - pa).squaredNorm()});
      }
    }
  });
  LargeVector<Constraint> constraints;
  size_t total = 0;
  for (const auto& list : found) total += list.size();
  constraints.reserve(total);
  for (const auto& list : found) constraints.insert(constraints.end(), list.begin(), list.end());
  std::vector<std::vector<Constraint>>().swap(found);
  // Each position's constraints, in the order they were found.
  LargeVector<std::pair<uint32_t, uint32_t>> constraints_at;  // (position, constraint)
  for (uint32_t i = 0; i < constraints.size(); ++i)
    constraints_at.push_back({constraints[i].a, i}), constraints_at.push_back({constraints[i].b, i});
  std::sort(constraints_at.begin(), constraints_at.end());
  // Each position sums the planes of its faces in double precision, in face order, then its
  // constraints, and keeps the sum in single precision: no array of double quadrics.
  auto face_plane = [&](const Triangle& t, double& area) {
    const Vec3d p0 = current(t[0]), p1 = current(t[1]), p2 = current(t[2]);
    const Vec3d cross = (p1 - p0).cross(p2 - p0);
    area = 0.5 * cross.norm();
    return cross.normalized();
  };
  quadrics_.clear();
  quadrics_.reserve(positions_.size() + spare_positions_);
  quadrics_.resize(positions_.size());
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, static_cast<uint32_t>(positions_.size()), 4096),
                    [&](const tbb::blocked_range<uint32_t>& r) {
                      auto constraint = std::lower_bound(constraints_at.begin(), constraints_at.end(),
                                                         std::pair<uint32_t, uint32_t>{r.begin(), 0});
                      for (uint32_t p = r.begin(); p < r.end(); ++p) {
                        Quadric sum;
                        for (uint32_t i = adjacency_offset_[p]; i < adjacency_offset_[p + 1]; ++i) {
                          double area;
                          const Vec3d n = face_plane(triangles_[adjacency_[i]], area);
                          // The plane passes through every corner: offset 0 in p's frame.
                          if (area > 0) sum += Quadric::plane(n, 0.0, area);
                        }
                        for (; constraint != constraints_at.end() && constraint->first == p; ++constraint) {
                          const Constraint& c = constraints[constraint->second];
                          sum += Quadric::plane(c.normal, 0.0, c.weight);
                        }
                        quadrics_[p] = StoredQuadric(sum);
                      }
                    });
  LargeVector<Constraint>().swap(constraints);
  LargeVector<std::pair<uint32_t, uint32_t>>().swap(constraints_at);
  if (channels_.empty()) return;
  const size_t floats = AttributeQuadric::floats(channels_.size());
  attribute_quadrics_.reserve((wedge_position_.size() + spare_wedges_) * floats);
  attribute_quadrics_.assign(wedge_position_.size() * floats, 0.0f);
  attribute_weight_.reserve(wedge_position_.size() + spare_wedges_);
  attribute_weight_.assign(wedge_position_.size(), 0.0);
  for (const Triangle& t : triangles_) {
    double area;
    const Vec3d n = face_plane(t, area);
    if (!(area > 0)) continue;
    const Vec3d p0 = current(t[0]), p1 = current(t[1]), p2 = current(t[2]);
    // Gradient of each channel within the face: g.(p1-p0) = s1-s0, g.(p2-p0) = s2-s0, g.n = 0.
    Eigen::Matrix3d frame;
    frame.row(0) = p1 - p0;
    frame.row(1) = p2 - p0;
    frame.row(2) = n;
    const Eigen::Matrix3d inverse = frame.inverse();
    if (!inverse.allFinite()) continue;
    std::array<Vec3d, kMaxChannels> gradient;
    std::array<double, kMaxChannels> value_at_p0;
    for (size_t j = 0; j < channels_.size(); ++j) {
      const Channel& ch = channels_[j];
      const double s0 = ch.weight * ch.at(input_, t[0]), s1 = ch.weight * ch.at(input_, t[1]),
                   s2 = ch.weight * ch.at(input_, t[2]);
      gradient[j] = inverse * Vec3d(s1 - s0, s2 - s0, 0.0);
      value_at_p0[j] = s0;
    }
    for (uint32_t w : t) {
      AttributeQuadric q;
      q.load(attribute_quadric(w), channels_.size());
      const Vec3d from_reference = p0 - reference_point(w);
      // The face's field relative to the wedge's reference: s - r = g.(p - o) + d.
      for (size_t j = 0; j < channels_.size(); ++j)
        q.add_face(j, gradient[j], value_at_p0[j] - reference_value(j, w) - gradient[j].dot(from_reference), area);
      q.store(attribute_quadric(w), channels_.size());
    }
    for (uint32_t w : t) attribute_weight_[w] += area;
  }
}

void Simplifier::build_adjacency() {
  adjacency_offset_.assign(positions_.size() + 1, 0);
  for (size_t t = 0; t < triangles_.size(); ++t)
    if (triangle_alive_[t])
      for (uint32_t w : triangles_[t]) ++adjacency_offset_[wedge_position_[w] + 1];
  std::partial_sum(adjacency_offset_.begin(), adjacency_offset_.end(), adjacency_offset_.begin());
  // Its contents are all written below: an array too small goes before the new one comes.
  if (adjacency_offset_.back() > adjacency_.capacity()) LargeVector<uint32_t>().swap(adjacency_);
  adjacency_.resize(adjacency_offset_.back());
  // Each position's start is its fill cursor, which ends at the next position's start: the
  // starts then move up one slot, without a second array of cursors.
  for (size_t t = 0; t < triangles_.size(); ++t)
    if (triangle_alive_[t])
      for (uint32_t w : triangles_[t]) adjacency_[adjacency_offset_[wedge_position_[w]]++] = static_cast<uint32_t>(t);
  std::copy_backward(adjacency_offset_.begin(), adjacency_offset_.end() - 1, adjacency_offset_.end());
  adjacency_offset_[0] = 0;
}

// The neighbours of position a, sorted, each once per face at a that has it as a corner, with
// that face's slot in a's adjacency (a neighbour listed once is across a border edge, three
// times or more across a non-manifold one). With `higher_only`, only the neighbours above a
// (the edges listed from a). On an adjacency just built, where every face is live.
void Simplifier::sorted_ring(uint32_t a, std::vector<std::pair<uint32_t, uint32_t>>& ring, bool higher_only) const {
  ring.clear();
  const uint32_t begin = adjacency_offset_[a], end = adjacency_offset_[a + 1];
  for (uint32_t i = begin; i < end; ++i) {
    const Triangle& t = triangles_[adjacency_[i]];
    for (int k = 0; k < 3; ++k)
      if (wedge_position_[t[k]] == a) {
        for (uint32_t c : {wedge_position_[t[(k + 1) % 3]], wedge_position_[t[(k + 2) % 3]]})
          if (!higher_only || c > a) ring.push_back({c, i - begin});
      }
  }
  std::sort(ring.begin(), ring.end());
}

// On the first pass: `fixed` when an edge at a position has 3+ faces or its faces form more
// than one fan, `border` when an edge at it has one face. Once is enough: a collapse that
// passes the link condition and the pinch guard leaves every other position's class as it
// was, and the survivor takes the stricter class of the two (try_collapse).
void Simplifier::classify_positions() {
  const uint32_t n = static_cast<uint32_t>(positions_.size());
  for (PositionState& state : state_) state.kind = uint8_t(PositionKind::free);
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, n, 4096), [&](const tbb::blocked_range<uint32_t>& r) {
    std::vector<std::pair<uint32_t, uint32_t>> ring;
    std::vector<uint32_t> parent;
    for (uint32_t a = r.begin(); a < r.end(); ++a) {
      sorted_ring(a, ring);
      if (ring.empty()) continue;
      // Fans: triangles sharing an edge at `a` are joined (tiny union-find over the ring).
      parent.resize(adjacency_offset_[a + 1] - adjacency_offset_[a]);
      std::iota(parent.begin(), parent.end(), 0u);
      auto find = [&](uint32_t x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
      };
      bool fixed = false, border = false;
      for (size_t i = 0; i < ring.size();) {
        size_t j = i;
        while (j < ring.size() && ring[j].first == ring[i].first) ++j;
        if (j - i == 1) border = true;
        if (j - i > 2) fixed = true;
        if (j - i == 2) parent[find(ring[i].second)] = find(ring[i + 1].second);
        i = j;
      }
      size_t fans = 0;
      for (uint32_t i = 0; i < parent.size(); ++i) fans += find(i) == i;
      if (fans > 1 || (border && options_.lock_border)) fixed = true;
      state_[a].kind = uint8_t(fixed ? PositionKind::fixed : border ? PositionKind::border : PositionKind::free);
    }
  });
}

// Prices the edges listed from position a (to its higher neighbours), while its faces are at
// hand, into `found`: those that cost at most `keep_up_to`. Returns how many have a finite cost.
size_t Simplifier::price_edges_at(uint32_t a, const StarWindow& window,
                                  std::vector<std::pair<uint32_t, uint32_t>>& ring, std::vector<Candidate>& found,
                                  float keep_up_to) const {
  sorted_ring(a, ring, /*higher_only=*/true);
  const StarArea star_a = listing_star(window, a);
  // The far ends' data lie anywhere in memory: ask for all of it before pricing any.
  auto prefetch = [](const auto& item) {
    __builtin_prefetch(&item);
    __builtin_prefetch(reinterpret_cast<const char*>(&item) + sizeof(item) - 1);
  };
  for (size_t k = 0; k < ring.size(); ++k) {
    const uint32_t b = ring[k].first;
    if (k > 0 && b == ring[k - 1].first) continue;
    prefetch(quadrics_[b]), prefetch(positions_[b]), prefetch(face_count_[b]);
  }
  size_t finite = 0;
  for (size_t i = 0; i < ring.size();) {
    size_t j = i;
    while (j < ring.size() && ring[j].first == ring[i].first) ++j;
    const Edge e{a, ring[i].first, static_cast<uint8_t>(std::min<size_t>(j - i, 3))};
    std::array<uint32_t, 2> faces{UINT32_MAX, UINT32_MAX};
    for (size_t k = i; k < std::min(j, i + 2); ++k) faces[k - i] = adjacency_[adjacency_offset_[a] + ring[k].second];
    const float cost = price(e, faces, star_a, listing_star(window, e.b)).cost;
    if (std::isfinite(cost)) {
      ++finite;
      if (cost <= keep_up_to) found.push_back(Candidate::of(e, cost));
    }
    i = j;
  }
  return finite;
}

// The cost below which about `share` of the collapsible edges lie, from the edges of the
// first 64 positions of every `period` (in runs that keep the cache as the full listing does;
// a prime period, which no grid's row width lines up with a column). The period is the
// longest that still gives a sample of twice kMinSample edges from the positions left: a
// thirty-second more pricing on the dragon's first pass, an eighth on the bunny's, where
// 2039 would have left the sample too small and the pass keeping every edge. Infinite when
// even the densest sample is too small to tell.
float Simplifier::estimate_cost_quantile(double share) const {
  constexpr uint32_t run = 64;
  constexpr size_t kMinSample = 4096;
  size_t live_positions = 0;
  for (size_t p = 0; p < positions_.size(); ++p) live_positions += adjacency_offset_[p + 1] > adjacency_offset_[p];
  uint32_t period = 2039;
  // About three edges per position listed.
  for (uint32_t denser : {1021u, 509u, 251u, 127u})
    if (live_positions * run * 3 / period < 2 * kMinSample) period = denser;
  const uint32_t runs = static_cast<uint32_t>((positions_.size() + period - 1) / period);
  std::vector<std::vector<Candidate>> found(runs);
  tbb::parallel_for(uint32_t(0), runs, [&](uint32_t r) {
    std::vector<std::pair<uint32_t, uint32_t>> ring;
    const StarWindow none;
    const uint32_t end = static_cast<uint32_t>(std::min<size_t>(positions_.size(), r * period + run));
    for (uint32_t a = r * period; a < end; ++a)
      price_edges_at(a, none, ring, found[r], std::numeric_limits<float>::infinity());
  });
  std::vector<float> costs;
  for (const auto& list : found)
    for (const Candidate& candidate : list) costs.push_back(candidate.cost);
  if (costs.size() < kMinSample) return std::numeric_limits<float>::infinity();
  const size_t rank = std::min(costs.size() - 1, static_cast<size_t>(share * double(costs.size())));
  std::nth_element(costs.begin(), costs.begin() + rank, costs.end());
  return costs[rank];
}

// Lists every edge once, from its lower position, with its face count and its price, keeping
// those that may collapse at a cost of at most `keep_up_to`; returns how many may collapse.
// Blocks of positions are listed one after the other, their chunks in parallel, each chunk
// into a scratch list, and appended in chunk order: the same list for any thread count,
// without a second copy of it. The stars a block needs are summed first, in parallel: its
// own and those of the block's reach beyond it, where most edges from it end on a scan
// (the dragon's 99% within 8,192 positions, the bunny's 66% within 1,024). They slide on with
// the blocks, so each is summed once, and the window stays under 1 MB where a star per
// position would take 48 bytes per vertex at the run's peak.
size_t Simplifier::list_and_price_edges(float keep_up_to) {
  const uint32_t n = static_cast<uint32_t>(positions_.size());
  constexpr uint32_t chunk = 1024;
  // Smaller meshes get a smaller window: a thirty-second of the positions each for the block
  // and its reach, in whole chunks.
  const uint32_t chunks_per_block = std::clamp<uint32_t>(n / 32 / chunk, 1, 8);
  const uint32_t block = chunk * chunks_per_block, reach = block;
  const uint32_t chunks = (n + chunk - 1) / chunk;
  chunk_scratch_.resize(chunks_per_block);
  std::vector<size_t> finite(chunks_per_block);
  StarWindow& window = star_window_;
  window.first = 0;
  window.stars.clear();
  size_t collapsible = 0;
  // A surface has 3/2 edges per face, and a few more along borders: room for that much (or
  // for the share kept), more only where that was not enough. A list with less room, kept
  // from the pass before or cut in this one (run_pass lists every edge again when the cut
  // fell short), goes first: growing it would hold both blocks at once.
  const size_t edges = live_triangles_ * 3 / 2 + live_triangles_ / 64 + 1024;
  const size_t expected = std::isfinite(keep_up_to) ? size_t(double(edges) * (kept_share_ + 0.1)) : edges;
  candidates_.clear();
  if (candidates_.capacity() < expected) LargeVector<Candidate>().swap(candidates_);
  for (uint32_t first = 0; first < n; first += block) {
    // Slide the window to [first, first + block + reach), keeping the stars it already has.
    const uint32_t kept = window.stars.size() > block ? uint32_t(window.stars.size() - block) : 0;
    std::copy(window.stars.end() - kept, window.stars.end(), window.stars.begin());
    const uint32_t end = static_cast<uint32_t>(std::min<size_t>(n, size_t(first) + block + reach));
    window.first = first;
    window.stars.resize(end - first);
    tbb::parallel_for(tbb::blocked_range<uint32_t>(first + kept, end, chunk),
                      [&](const tbb::blocked_range<uint32_t>& r) {
                        for (uint32_t p = r.begin(); p < r.end(); ++p) window.stars[p - first] = star_of(p);
                      });
    const uint32_t first_chunk = first / chunk, last_chunk = std::min(chunks, first_chunk + chunks_per_block);
    tbb::parallel_for(first_chunk, last_chunk, [&](uint32_t c) {
      std::vector<std::pair<uint32_t, uint32_t>> ring;
      std::vector<Candidate>& found = chunk_scratch_[c - first_chunk];
      found.clear();
      finite[c - first_chunk] = 0;
      for (uint32_t a = c * chunk; a < std::min(n, (c + 1) * chunk); ++a)
        finite[c - first_chunk] += price_edges_at(a, window, ring, found, keep_up_to);
    });
    size_t listed = candidates_.size();
    for (uint32_t c = first_chunk; c < last_chunk; ++c)
      listed += chunk_scratch_[c - first_chunk].size(), collapsible += finite[c - first_chunk];
    if (listed > candidates_.capacity()) candidates_.reserve(std::max(listed + listed / 4, expected));
    for (uint32_t c = first_chunk; c < last_chunk; ++c)
      candidates_.insert(candidates_.end(), chunk_scratch_[c - first_chunk].begin(),
                         chunk_scratch_[c - first_chunk].end());
  }
  return collapsible;
}

// Which ends of an edge may move: free positions anywhere, border ones only along a border;
// and where a seam passes, only along it: where the two faces on the edge hold different
// wedges of it. Those two pair with the other end's (try_collapse). A seam corner, where three
// or more UV charts or normal seams meet, has wedges that no face on the edge pairs: they go
// to the position that stays, keeping their values.
// `faces` are the live triangles on the edge, as price takes them.
std::pair<bool, bool> Simplifier::movable_ends(const Edge& e, const std::array<uint32_t, 2>& faces) const {
  auto movable = [&](uint32_t p) {
    if (kind(p) != PositionKind::free && !(kind(p) == PositionKind::border && e.faces == 1)) return false;
    if (!state_[p].on_seam) return true;
    if (state_[p].seam_corner && options_.lock_seam_corners) return false;
    return faces[1] != UINT32_MAX && wedge_of(faces[0], p) != wedge_of(faces[1], p);
  };
  return {movable(e.a), movable(e.b)};
}

// Where the merged vertex goes and what it costs. A border position may only slide along a
// border edge, so an interior edge with one border end keeps that end in place.
// `faces` are the live triangles on the edge when it has at most two (UINT32_MAX for none).
Placement Simplifier::price(const Edge& e, const std::array<uint32_t, 2>& faces, const StarArea& star_a,
                            const StarArea& star_b) const {
  Placement c{Vec3d::Zero(), std::numeric_limits<float>::infinity()};
  const bool border_edge = e.faces == 1;
  if (e.faces > 2) return c;
  const auto [a_moves, b_moves] = movable_ends(e, faces);
  if (!a_moves && !b_moves) return c;
  // An interior edge joining two border positions would pinch the surface.
  if (!border_edge && kind(e.a) != PositionKind::free && kind(e.b) != PositionKind::free) return c;
  const Vec3d pa = position(e.a);
  const Vec3d pb = position(e.b);
  const Quadric q = quadrics_[e.a].expand() + quadric_at(e.b, pa);   // centred on a
  const SweptVolume swept = swept_volume(e, faces, star_a, star_b);  // centred on a
  Vec3d point;
  if (a_moves && b_moves) {
    // On borders and seams the constraint planes of the quadric hold those curves in place.
    point = pa + (border_edge || state_[e.a].on_seam || state_[e.b].on_seam ? optimal_point(q, Vec3d::Zero(), pb - pa)
                                                                            : swept.placement(Vec3d::Zero(), pb - pa));
  } else {
    point = a_moves ? pb : pa;
  }
  const double distance = quadric_distance(q, point - pa);
  if (!(distance <= max_error_internal_)) return c;
  c.point = point;
  // The order is Lindstrom & Turk's: the swept volume, plus the swept border area times the
  // edge length, so that both are volumes; as a length (its cube root), plus the quadric
  // distance to the original, which the memoryless volume alone lets drift at thin features.
  // On the scans at 10% and 1%, ordering by the volume gives a 25% lower RMS distance than
  // ordering by the quadric (GH97); the distance term (weight 4) lowers the Hausdorff maximum
  // by 15-30% at the cost of about 1% of RMS.
  double cost = swept.squared_volume(point - pa);
  if (border_edge) cost += (pb - pa).squaredNorm() * std::pow(swept_border_area(e, point), 2);
  if (!channels_.empty()) {
    // Wedge pairs of the faces on the edge; each merged pair leaves an attribute error, a
    // distance in the units the weights set, which the faces' area turns into a volume.
    double squared = 0;
    for (uint32_t face : faces) {
      if (face == UINT32_MAX) continue;
      const Triangle& t = triangles_[face];
      int ka = -1, kb = -1;
      for (int k = 0; k < 3; ++k) {
        if (wedge_position_[t[k]] == e.a) ka = k;
        if (wedge_position_[t[k]] == e.b) kb = k;
      }
      const uint32_t wa = t[ka], wb = t[kb];
      const double w = attribute_weight_[wa] + attribute_weight_[wb];
      if (!(w > 0)) continue;
      squared += merged_attributes(wa, wb, point - reference_point(wa), point - reference_point(wb)) / w;
    }
    for (uint32_t p : {e.a, e.b})
      if (state_[p].seam_corner && (p == e.a ? a_moves : b_moves)) squared += unpaired_wedge_error(p, faces, point);
    cost += swept.area * swept.area * squared;
  }
  // How far the collapse moves the edge's ends off the surface, along the merged faces' mean
  // normal: the quadric sees almost nothing of a spike or a fin's tip flattened, as the
  // planes of its faces run nearly along its axis, and the volume is small where it is thin.
  // On the laser scans at 10% and 1% (each target also 3% above and below) this term lowers
  // the Hausdorff maximum by 11% on average for the same RMS (the dragon at 10% and the
  // horse at 10% by about a third); 0.75 or 1.5 times the weight lowers it less. Where the
  // faces nearly close around the edge their mean normal is rounding noise, and left out.
  const double normal_length = swept.normal_sum.norm();
  double height = 0;
  if (normal_length * normal_length > 1e-6 * swept.hessian.trace()) {
    const Vec3d unit_normal = swept.normal_sum / normal_length;
    height = std::max(std::abs(unit_normal.dot(point - pa)), std::abs(unit_normal.dot(point - pb)));
  }
  c.cost = static_cast<float>(cube_root(std::sqrt(cost)) + kDistanceWeight * distance + kHeightWeight * height);
  return c;
}

// The attribute error of the wedges of seam corner p that the faces on an edge do not pair,
// when p moves to v (see movable_ends): they keep their values, so that their charts' faces
// stretch their texture over the new corner rather than reach outside the chart for it.
double Simplifier::unpaired_wedge_error(uint32_t p, const std::array<uint32_t, 2>& faces, const Vec3d& v) const {
  auto wedge_at = [&](uint32_t face) { return face == UINT32_MAX ? UINT32_MAX : wedge_of(face, p); };
  const std::array<uint32_t, 2> paired{wedge_at(faces[0]), wedge_at(faces[1])};
  // Each wedge once, at its first live face (no list: price runs in parallel, many times).
  double squared = 0;
  for (uint32_t i = adjacency_offset_[p]; i < adjacency_offset_[p + 1]; ++i) {
    if (!triangle_alive_[adjacency_[i]]) continue;
    const uint32_t w = wedge_at(adjacency_[i]);
    if (w == UINT32_MAX || w == paired[0] || w == paired[1]) continue;
    bool seen = false;
    for (uint32_t j = adjacency_offset_[p]; j < i && !seen; ++j)
      seen = triangle_alive_[adjacency_[j]] && wedge_at(adjacency_[j]) == w;
    const double weight = attribute_weight_[w];
    if (seen || !(weight > 0)) continue;
    const Vec3d at_w = v - reference_point(w);
    const float* q = attribute_quadric(w);
    double error = attribute_squares(q, at_w);
    for (size_t j = 0; j < channels_.size(); ++j) {
      const double value = channels_[j].weight * channels_[j].at(attributes_, w) - reference_value(j, w);
      error += weight * value * value - 2 * value * attribute_sum(q, j, at_w);
    }
    squared += std::max(0.0, error) / weight;
  }
  return squared;
}

// The faces around a and b, as Lindstrom & Turk see them: moving a (or b) to v sweeps, for
// each of its faces (x0 = a, x1, x2), the tetrahedron (v, x0, x1, x2) of signed volume
// n.(v - x0) / 6 with n = (x1 - x0) x (x2 - x0). Assembled from the two stars in a frame
// centred on a; the faces on the edge belong to both stars and count once, on a's side.
SweptVolume Simplifier::swept_volume(const Edge& e, const std::array<uint32_t, 2>& faces, const StarArea& a,
                                     const StarArea& b) const {
  const Star &sa = a.star, &sb = b.star;
  Vec3d normal_b(sb.normal[0], sb.normal[1], sb.normal[2]);
  Eigen::Matrix3d hessian_b;
  hessian_b << sb.hessian[0], sb.hessian[1], sb.hessian[2], sb.hessian[1], sb.hessian[3], sb.hessian[4], sb.hessian[2],
      sb.hessian[4], sb.hessian[5];
  Vec3d neighbour_b(sb.neighbour[0], sb.neighbour[1], sb.neighbour[2]);
  double area_b = b.area, corners_b = 2.0 * face_count_[e.b];
  const Vec3d pa = position(e.a);
  const Vec3d pb = position(e.b);
  int shared = 0;
  for (uint32_t t : faces) {
    if (t == UINT32_MAX) continue;
    const Triangle& tri = triangles_[t];
    const Vec3d x0 = current(tri[0]), x1 = current(tri[1]), x2 = current(tri[2]);
    const Vec3d n = (x1 - x0).cross(x2 - x0);
    normal_b -= n;
    hessian_b -= n * n.transpose();
    if (!channels_.empty()) area_b -= 0.5 * n.norm();
    neighbour_b -= x0 + x1 + x2 - 3 * pb;  // its corners other than b, relative to b
    corners_b -= 2;
    ++shared;
  }
  const Vec3d delta = pb - pa;
  SweptVolume s;
  s.normal_sum = Vec3d(sa.normal[0], sa.normal[1], sa.normal[2]) + normal_b;
  s.offset_sum = normal_b.dot(delta);
  s.hessian << sa.hessian[0], sa.hessian[1], sa.hessian[2], sa.hessian[1], sa.hessian[3], sa.hessian[4], sa.hessian[2],
      sa.hessian[4], sa.hessian[5];
  s.hessian += hessian_b;
  s.linear = hessian_b * delta;
  s.constant = delta.dot(hessian_b * delta);
  s.area = a.area + area_b;
  // Neighbours other than a and b: a's star counts b once per shared face.
  s.neighbour_sum =
      Vec3d(sa.neighbour[0], sa.neighbour[1], sa.neighbour[2]) - shared * delta + neighbour_b + corners_b * delta;
  s.neighbours = 2.0 * face_count_[e.a] - shared + corners_b;
  return s;
}

// Position p's star from its live faces.
Simplifier::StarArea Simplifier::star_of(uint32_t p) const {
  Star star;
  float area = 0;
  const Vec3d origin = position(p);
  for (uint32_t i = adjacency_offset_[p]; i < adjacency_offset_[p + 1]; ++i) {
    if (!triangle_alive_[adjacency_[i]]) continue;
    const Triangle& t = triangles_[adjacency_[i]];
    const Vec3d x0 = current(t[0]) - origin, x1 = current(t[1]) - origin, x2 = current(t[2]) - origin;
    const Vec3d n = (x1 - x0).cross(x2 - x0);
    const double h[6] = {n.x() * n.x(), n.x() * n.y(), n.x() * n.z(), n.y() * n.y(), n.y() * n.z(), n.z() * n.z()};
    for (int k = 0; k < 3; ++k) star.normal[k] += float(n[k]);
    for (int k = 0; k < 6; ++k) star.hessian[k] += float(h[k]);
    const Vec3d others = x0 + x1 + x2;  // the corner at p is the origin
    for (int k = 0; k < 3; ++k) star.neighbour[k] += float(others[k]);
    if (!channels_.empty()) area += float(0.5 * n.norm());
  }
  return {star, area};
}

// The seam flags of the positions that had them (a position that gains wedges gets its flags
// from try_collapse), from their faces' wedges, on an adjacency just built (every face in it
// live).
void Simplifier::recount_seams() {
  for (uint32_t p = 0; p < positions_.size(); ++p)
    if (state_[p].on_seam)
      set_seam_flags(p, distinct_wedges(p, adjacency_.begin() + adjacency_offset_[p],
                                        adjacency_.begin() + adjacency_offset_[p + 1]));
}

void Simplifier::reset_pass_marks() {
  for (PositionState& state : state_) state.faces_changed = 0;
}

// Area swept by the border edges at a and b (and by the edge itself) when they move to v.
double Simplifier::swept_border_area(const Edge& e, const Vec3d& v) const {
  double squared = 0;
  for (uint32_t p : {e.a, e.b}) {
    for (uint32_t i = adjacency_offset_[p]; i < adjacency_offset_[p + 1]; ++i) {
      if (!triangle_alive_[adjacency_[i]]) continue;
      const Triangle& t = triangles_[adjacency_[i]];
      for (int k = 0; k < 3; ++k) {
        const uint32_t from = wedge_position_[t[k]], to = wedge_position_[t[(k + 1) % 3]];
        if (from != p && to != p) continue;
        // A border edge has no face running the other way.
        bool opposite = false;
        for (uint32_t j = adjacency_offset_[p]; j < adjacency_offset_[p + 1] && !opposite; ++j) {
          if (!triangle_alive_[adjacency_[j]]) continue;
          const Triangle& u = triangles_[adjacency_[j]];
          for (int m = 0; m < 3; ++m)
            opposite |= wedge_position_[u[m]] == to && wedge_position_[u[(m + 1) % 3]] == from;
        }
        if (opposite || (p == e.b && (from == e.a || to == e.a))) continue;  // the edge itself once
        squared += 0.25 * (position(from) - v).cross(position(to) - v).squaredNorm();
      }
    }
  }
  return std::sqrt(squared);
}

// Collapses e unless its cost, priced again, exceeds cost_limit or a check fails.
bool Simplifier::try_collapse(const Edge& e, float cost_limit) {
  const uint32_t a = e.a, b = e.b;
  auto triangles_of = [&](uint32_t p) {
    return std::pair(adjacency_.begin() + adjacency_offset_[p], adjacency_.begin() + adjacency_offset_[p + 1]);
  };

  // Wedge pairing: every face on the edge pairs its wedge at a with its wedge at b. A moving
  // position's wedges must all be paired, consistently, or a seam through it would be dragged;
  // all but a seam corner's, whose others keep their values (see movable_ends).
  auto& pairs = scratch_.pairs;  // (wedge at a, wedge at b)
  auto& a_wedges = scratch_.a_wedges;
  auto& b_wedges = scratch_.b_wedges;
  auto& neighbours_a = scratch_.neighbours_a;
  auto& neighbours_b = scratch_.neighbours_b;
  auto& common = scratch_.common;
  for (auto* list : {&a_wedges, &b_wedges, &neighbours_a, &neighbours_b, &common}) list->clear();
  pairs.clear();
  size_t shared_faces = 0;
  std::array<uint32_t, 2> faces{UINT32_MAX, UINT32_MAX};  // on the edge
  // Neighbours listed once each, through marks: a's, b's, and both's (the common ones).
  // Every marked position is on one of the two lists: they are cleared on the way out, by
  // whichever return, so that no stamp is ever needed.
  constexpr uint8_t of_a = 1, of_b = 2, of_both = 3;
  struct ClearMarks {
    LargeVector<PositionState>& state;
    const std::vector<uint32_t>&a, &b;
    ~ClearMarks() {
      for (uint32_t c : a) state[c].mark = 0;
      for (uint32_t c : b) state[c].mark = 0;
    }
  } clear_marks{state_, neighbours_a, neighbours_b};
  auto add_neighbour = [&](uint32_t c, bool side_a) {
    PositionState& state = state_[c];
    if (side_a) {
      if (state.mark != of_a) state.mark = of_a, neighbours_a.push_back(c);
    } else if (state.mark == of_a) {
      state.mark = of_both, neighbours_b.push_back(c), common.push_back(c);
    } else if (state.mark != of_b && state.mark != of_both) {
      state.mark = of_b, neighbours_b.push_back(c);
    }
  };
  for (uint32_t p : {a, b}) {
    auto [first, last] = triangles_of(p);
    for (auto it = first; it != last; ++it) {
      if (!triangle_alive_[*it]) continue;
      const Triangle& t = triangles_[*it];
      int ka = -1, kb = -1;
      for (int k = 0; k < 3; ++k) {
        if (wedge_position_[t[k]] == a) ka = k;
        if (wedge_position_[t[k]] == b) kb = k;
      }
      if (p == a) {
        if (ka < 0) continue;  // stale entry
        a_wedges.push_back(t[ka]);
        for (int k = 0; k < 3; ++k)
          if (k != ka) add_neighbour(wedge_position_[t[k]], true);
        if (kb >= 0) {
          pairs.push_back({t[ka], t[kb]});
          if (shared_faces < 2) faces[shared_faces] = *it;
          ++shared_faces;
        }
      } else {
        if (kb < 0) continue;
        b_wedges.push_back(t[kb]);
        for (int k = 0; k < 3; ++k)
          if (k != kb) add_neighbour(wedge_position_[t[k]], false);
      }
    }
  }
  if (shared_faces == 0 || shared_faces != e.faces) return false;
  for (auto* list : {&a_wedges, &b_wedges}) {
    std::sort(list->begin(), list->end());
    list->erase(std::unique(list->begin(), list->end()), list->end());
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  const auto [a_moves, b_moves] = movable_ends(e, faces);
  if (!a_moves && !b_moves) return false;
  auto all_paired = [&](const std::vector<uint32_t>& wedges, bool side_a) {
    for (uint32_t w : wedges) {
      bool found = false;
      for (const auto& pr : pairs) found |= (side_a ? pr.first : pr.second) == w;
      if (!found) return false;
    }
    return true;
  };
  // A moving position's wedges must all be paired, but for a seam corner's: the position that
  // stays takes the wedges the edge does not pair, which keep their values.
  const bool a_unpaired = !all_paired(a_wedges, true), b_unpaired = !all_paired(b_wedges, false);
  if (a_moves && a_unpaired && !state_[a].seam_corner) return false;
  if (b_moves && b_unpaired && !state_[b].seam_corner) return false;
  // The position that goes is a, unless a has wedges that b's do not all pair with and b has
  // none (a seam corner, say): then b goes into a, which keeps them all. Where both have
  // such wedges, a's go to b.
  const bool into_a = a_unpaired && !b_unpaired;
  const uint32_t from = into_a ? b : a, to = into_a ? a : b;
  if (into_a)
    for (auto& [wa, wb] : pairs) std::swap(wa, wb);
  // The pairs must match wedges one to one: two wedges of `from` merging into one of `to`
  // would close a seam that ends at `from`, and one wedge of `from` split in two at `to` would
  // take one chart's attributes into another.
  for (size_t i = 0; i < pairs.size(); ++i)
    for (size_t j = i + 1; j < pairs.size(); ++j)
      if (pairs[i].first == pairs[j].first || pairs[i].second == pairs[j].second) return false;

  // Link condition: a and b may share only the neighbours opposite the edge, one per face.
  if (common.size() != shared_faces) {
    // One more common neighbour c: the edges a-b, b-c and c-a make a loop that no face
    // closes, which may go round a handle or pinch a tip off (see resolve_blocked_loops).
    if (options_.allow_topology_change && shared_faces == 2 && common.size() == 3)
      for (uint32_t c : common) {
        bool opposite = false;
        for (uint32_t f : faces)
          for (uint32_t w : triangles_[f]) opposite |= wedge_position_[w] == c;
        if (!opposite) handle_loops_.push_back({a, b, c});
      }
    return false;
  }
  // Merging an interior position into a border one must not join the border to itself
  // through the interior: that would pinch the surface at the border.
  const uint32_t moving = a_moves && !b_moves ? a : b_moves && !a_moves ? b : UINT32_MAX;
  if (moving != UINT32_MAX && kind(moving == a ? b : a) != PositionKind::free)
    for (uint32_t c : moving == a ? neighbours_a : neighbours_b)
      if (c != a && c != b && kind(c) != PositionKind::free && state_[c].mark != of_both) return false;
  // Valence cap: a position that cannot move (a non-manifold spot) would otherwise swallow
  // its neighbours pass after pass and become a hub of slivers.
  if (neighbours_a.size() + neighbours_b.size() - common.size() - 2 > kMaxValence) return false;
  // A closed component must keep at least a tetrahedron.
  if (e.faces == 2 && neighbours_a.size() + neighbours_b.size() <= 6) return false;
  // No position may lose its last face: a lone triangle would vanish, or an ear's tip with
  // everything it stood for, at no cost (the collapse's error knows only a's and b's planes).
  // Collapsing an edge at the tip instead prices what it takes away.
  for (uint32_t c : common)
    if (face_count_[c] < 2) return false;

  // Priced again on the surface as the pass's earlier collapses have left it, after the
  // checks of topology, which cost less. Unless a collapse next to a or b has changed their
  // faces, the price is the listed one: no limit to check.
  const bool changed = state_[a].faces_changed || state_[b].faces_changed;
  const Placement placement = price(e, faces, star_of(a), star_of(b));
  if (!std::isfinite(placement.cost) || (changed && !(placement.cost <= cost_limit))) return false;
  // The merged position as it will be stored, in model units: an end that does not move keeps
  // its exact place, and the checks and the quadric see the point as stored.
  const Vec3f stored = !b_moves ? positions_[b] : !a_moves ? positions_[a] : to_model(placement.point);
  const Vec3d v = to_internal(stored);

  // Geometry: no face may flip, turn too far, or become a sliver.
  for (uint32_t p : {a, b}) {
    auto [first, last] = triangles_of(p);
    for (auto it = first; it != last; ++it) {
      if (!triangle_alive_[*it]) continue;
      const Triangle& t = triangles_[*it];
      Vec3d before[3], after[3];
      bool has_a = false, has_b = false;
      for (int k = 0; k < 3; ++k) {
        const uint32_t q = wedge_position_[t[k]];
        has_a |= q == a;
        has_b |= q == b;
        before[k] = position(q);
        after[k] = (q == a || q == b) ? v : before[k];
      }
      if ((has_a && has_b) || (!has_a && !has_b)) continue;  // removed, or stale entry
      const Vec3d n0 = (before[1] - before[0]).cross(before[2] - before[0]);
      const Vec3d n1 = (after[1] - after[0]).cross(after[2] - after[0]);
      const double l0 = n0.norm(), l1 = n1.norm();
      if (!turn_allowed(n0, l0, n1, l1, cos_normal_change_)) return false;
      const double q1 = triangle_quality(after[0], after[1], after[2], l1);
      if (q1 < options_.min_triangle_quality && q1 < 0.5 * triangle_quality(before[0], before[1], before[2], l0))
        return false;
    }
  }

  // Apply: each surviving wedge takes the attribute values its merged quadric prefers at v;
  // the wedges of `from` are replaced by those of `to` (pairs now run from -> to).
  for (const auto& [wa, wb] : pairs) {
    if (channels_.empty()) break;
    const double w = attribute_weight_[wa] + attribute_weight_[wb];
    const Vec3d origin_a = reference_point(wa), origin_b = reference_point(wb);
    std::array<double, kMaxChannels> values;
    if (w > 0) merged_attributes(wa, wb, v - origin_a, v - origin_b, values.data());
    std::array<double, kMaxChannels> value_delta;
    for (size_t j = 0; j < channels_.size(); ++j) {
      // The optimum, kept within the input's range of the channel: where the linear fields
      // extrapolate, a UV must not leave [0, 1] when the input's all lie inside, nor a colour
      // its range.
      if (w > 0 && channels_[j].weight > 0) {
        const float value = static_cast<float>(values[j] / channels_[j].weight);
        channels_[j].at(attributes_, wb) = std::clamp(value, channels_[j].low, channels_[j].high);
      }
      value_delta[j] = reference_value(j, wb) - reference_value(j, wa);
    }
    // The merged quadric, relative to wb's reference.
    AttributeQuadric merged, from_a;
    merged.load(attribute_quadric(wb), channels_.size());
    from_a.load(attribute_quadric(wa), channels_.size());
    from_a.reframe(attribute_weight_[wa], origin_b - origin_a, value_delta.data(), channels_.size());
    merged.add(from_a, channels_.size());
    merged.store(attribute_quadric(wb), channels_.size());
    attribute_weight_[wb] = w;
    if (attributes_.has_normals() && attributes_.normals[wb].norm() > 0) attributes_.normals[wb].normalize();
  }
  // The faces of `from` take the wedges of `to` its own are paired with; the others, a seam
  // corner's, become wedges of `to` (only a's can be left: into_a means b has none).
  const bool from_unpaired = !into_a && a_unpaired;
  auto [first, last] = triangles_of(from);
  for (auto it = first; it != last; ++it) {
    if (!triangle_alive_[*it]) continue;
    Triangle& tri = triangles_[*it];
    bool on_edge = false;
    for (uint32_t w : tri) on_edge |= wedge_position_[w] == to;
    if (on_edge) {
      triangle_alive_[*it] = 0;
      --live_triangles_;
      for (uint32_t w : tri) --face_count_[wedge_position_[w]];
      continue;
    }
    for (uint32_t& w : tri)
      if (wedge_position_[w] == from)
        for (const auto& pr : pairs)
          if (pr.first == w) {
            w = pr.second;
            break;
          }
    --face_count_[from], ++face_count_[to];
  }
  if (from_unpaired) {
    for (uint32_t w : a_wedges)
      if (std::none_of(pairs.begin(), pairs.end(), [&](const auto& pr) { return pr.first == w; }))
        own_wedge_positions()[w] = to;
    state_[to].on_seam = state_[to].seam_corner = 1;
  }
  for (uint32_t c : neighbours_a) state_[c].faces_changed = 1;
  for (uint32_t c : neighbours_b) state_[c].faces_changed = 1;
  const Quadric merged = quadric_at(a, v) + quadric_at(b, v);  // centred on v
  quadrics_[to] = StoredQuadric(merged);
  positions_[to] = stored;
  position_forward_[from] = to;
  // The seam flags of `to` stand: its wedges are those it had, plus those of `from` that no face
  // paired (flagged above), less any whose last faces were on the edge.
  state_[to].kind = uint8_t(std::max(kind(a), kind(b)));
  collapse_error_ = std::max(collapse_error_, quadric_distance(merged, Vec3d::Zero()));
  reached_error_ = std::max(reached_error_, collapse_error_);
  ++collapses_;
  return true;
}

// With topology change allowed: a border loop of three edges around three simple border
// positions (one fan, one border loop each) gets the triangle that closes it, which the link
// condition would otherwise keep open for good. Each position takes the wedge of its face
// that runs along the loop; the new face takes that face's origin. Needs the adjacency and
// the positions' classes.
bool Simplifier::fill_triangle_holes() {
  if (options_.lock_border) return false;
  // For each border position, its one outgoing border half-edge: the face and the corner. In
  // arrays over the border positions only (in order, found by bisection): over all of them
  // they would be the run's peak on a dirty scan (12 bytes per vertex).
  LargeVector<uint32_t> border;
  for (uint32_t a = 0; a < positions_.size(); ++a)
    if (kind(a) == PositionKind::border) border.push_back(a);
  LargeVector<uint32_t> next_of(border.size(), UINT32_MAX), face_of(border.size()), wedge_of(border.size());
  auto slot = [&](uint32_t p) {  // of a border position
    return size_t(std::lower_bound(border.begin(), border.end(), p) - border.begin());
  };
  auto next = [&](uint32_t p) {
    const size_t s = slot(p);
    return s < border.size() && border[s] == p ? next_of[s] : UINT32_MAX;
  };
  for (size_t s = 0; s < border.size(); ++s) {
    const uint32_t a = border[s];
    int outgoing = 0;
    for (uint32_t i = adjacency_offset_[a]; i < adjacency_offset_[a + 1]; ++i) {
      const Triangle& t = triangles_[adjacency_[i]];
      for (int k = 0; k < 3; ++k) {
        if (wedge_position_[t[k]] != a) continue;
        const uint32_t b = wedge_position_[t[(k + 1) % 3]];
        bool opposite = false;  // a face at a running b -> a
        for (uint32_t j = adjacency_offset_[a]; j < adjacency_offset_[a + 1] && !opposite; ++j) {
          const Triangle& u = triangles_[adjacency_[j]];
          for (int m = 0; m < 3; ++m) opposite |= wedge_position_[u[m]] == b && wedge_position_[u[(m + 1) % 3]] == a;
        }
        if (opposite) continue;
        ++outgoing;
        next_of[s] = b, face_of[s] = adjacency_[i], wedge_of[s] = t[k];
      }
    }
    if (outgoing != 1) next_of[s] = UINT32_MAX;
  }
  // Each loop by its lowest position, found first so that the triangle arrays grow once, by
  // what they need (grown a face at a time, they would double, the old block held meanwhile).
  std::vector<std::array<size_t, 3>> loops;  // the slots of a, b and c
  for (size_t sa = 0; sa < border.size(); ++sa) {
    const uint32_t a = border[sa], b = next_of[sa];
    if (b == UINT32_MAX || b < a) continue;
    const uint32_t c = next(b);
    if (c == UINT32_MAX || c < a || next(c) != a) continue;
    const size_t sb = slot(b), sc = slot(c);
    // Three faces, or the loop is a lone triangle's own border.
    if (face_of[sa] == face_of[sb] || face_of[sb] == face_of[sc] || face_of[sa] == face_of[sc]) continue;
    loops.push_back({sa, sb, sc});
  }
  if (loops.empty()) return false;
  triangles_.reserve(triangles_.size() + loops.size());
  triangle_alive_.reserve(triangle_alive_.size() + loops.size());
  if (!triangle_origin_.empty()) triangle_origin_.reserve(triangle_origin_.size() + loops.size());
  for (const auto& [sa, sb, sc] : loops) {
    // The new face runs each loop edge the other way: b -> a -> c.
    add_triangle({wedge_of[sb], wedge_of[sa], wedge_of[sc]}, origin_of(face_of[sa]));
    for (size_t s : {sa, sb, sc}) state_[border[s]].kind = uint8_t(PositionKind::free);
  }
  return true;
}

// With topology change allowed: a loop of three edges a-b-c that no face closes, noted where
// the link condition kept a cheap collapse of one of its edges from happening. No collapse
// can pass such a loop. What it is depends on its two sides, the faces on its left (those
// running a -> b -> c) and those on its right:
//  - sides that meet elsewhere: the loop goes round a handle whose girth has shrunk to three
//    edges. A photogrammetry scan has hundreds (the coral has genus 387, which holds it
//    above 6,400 triangles). The loop is cut (cut_handle);
//  - one side a small piece of its own: a thin tip pinched off at the loop (at 1% the coral's
//    branches end so, in 3 to 131 faces that the checks of geometry keep from collapsing).
//    The piece gives way to the triangle abc when its farthest position lies no farther
//    from that triangle than the largest collapse error so far or, as the last resort when
//    no collapse is left, the cheapest first until the target is met (and, where one can,
//    without going more than 1% below it).
// Needs the adjacency; returns whether it changed the surface.
bool Simplifier::resolve_blocked_loops(bool last_resort) {
  std::vector<std::array<uint32_t, 3>> loops;
  loops.swap(handle_loops_);
  // Each loop once, as first noted (up to three of its edges, in either direction).
  std::set<std::array<uint32_t, 3>> seen_loops;
  // Positions whose faces in the adjacency this call has made stale: no later loop through
  // them is used before the adjacency is built again.
  std::unordered_set<uint32_t> touched;
  struct Tip {
    double error;
    std::array<uint32_t, 3> loop, cap;  // the cap's wedges, in the cap's order
    std::vector<uint32_t> faces;
  };
  std::vector<Tip> tips;
  std::array<std::vector<uint32_t>, 3> left, right;
  size_t changes = 0;
  for (const std::array<uint32_t, 3>& loop : loops) {
    std::array<uint32_t, 3> key = loop;
    std::sort(key.begin(), key.end());
    if (!seen_loops.insert(key).second) continue;
    if (positions_.size() + 3 >= (size_t(1) << kPositionBits)) break;
    bool usable = true;
    for (uint32_t p : loop)
      usable &= p < adjacency_offset_.size() - 1 && position_forward_[p] == p && kind(p) == PositionKind::free &&
                !touched.count(p);
    for (int i = 0; i < 3 && usable; ++i) usable = left_arc(loop[i], loop[(i + 2) % 3], loop[(i + 1) % 3], left[i]);
    if (!usable) continue;
    std::vector<uint32_t> left_faces, right_faces;
    for (int i = 0; i < 3; ++i) {
      right[i].clear();
      for (uint32_t k = adjacency_offset_[loop[i]]; k < adjacency_offset_[loop[i] + 1]; ++k) {
        const uint32_t t = adjacency_[k];
        if (triangle_alive_[t] && std::find(left[i].begin(), left[i].end(), t) == left[i].end()) right[i].push_back(t);
      }
      usable &= !right[i].empty();
      left_faces.insert(left_faces.end(), left[i].begin(), left[i].end());
      right_faces.insert(right_faces.end(), right[i].begin(), right[i].end());
    }
    for (auto* faces : {&left_faces, &right_faces}) {
      std::sort(faces->begin(), faces->end());
      faces->erase(std::unique(faces->begin(), faces->end()), faces->end());
    }
    for (uint32_t t : left_faces) usable &= !std::binary_search(right_faces.begin(), right_faces.end(), t);
    if (!usable) continue;
    std::vector<uint32_t> closed;
    const int sides = sides_meet(loop, left_faces, right_faces, closed);
    if (sides == kSidesMeet) {
      if (cut_handle(loop, left, right)) {
        ++changes, ++handles_cut_;
        for (uint32_t p : loop) touched.insert(p);
      }
    } else if (sides != kSidesUnknown && closed.size() <= kMaxTipFaces) {
      // The cap runs each loop edge the other way from the side that stays, and takes that
      // side's wedges, those of its faces on the loop's edges (no seam across them).
      std::array<uint32_t, 3> cap{};
      for (int i = 0; i < 3; ++i) {
        const uint32_t on_edge = sides == kLeftClosed ? right_face_on_loop(loop, i, right[i]) : left[i].front();
        for (uint32_t w : triangles_[on_edge])
          if (wedge_position_[w] == loop[i]) cap[i] = w;
      }
      if (sides == kRightClosed) std::swap(cap[1], cap[2]);
      const double error = tip_error(loop, closed);
      if (error <= max_error_internal_) tips.push_back({error, loop, cap, std::move(closed)});
    }
  }
  if (last_resort)
    std::stable_sort(tips.begin(), tips.end(), [](const Tip& x, const Tip& y) { return x.error < y.error; });
  // No tip goes that would take the surface below the target, except as the last resort: that
  // skips, at first, those that would take it more than 1% below, and when only such tips are
  // left, the smallest of them goes.
  const size_t target = options_.target_triangles, floor = target - target / 100;
  auto usable = [&](const Tip& tip) {
    for (uint32_t t : tip.faces)
      for (uint32_t w : triangles_[t])
        if (!triangle_alive_[t] || touched.count(wedge_position_[w]) ||
            wedge_position_[w] >= adjacency_offset_.size() - 1)
          return false;
    return true;
  };
  auto flatten = [&](const Tip& tip) {
    remove_tip(tip.loop, tip.cap, tip.faces);
    reached_error_ = std::max(reached_error_, tip.error);
    for (uint32_t t : tip.faces)
      for (uint32_t w : triangles_[t]) touched.insert(wedge_position_[w]);
    ++changes, ++tips_flattened_;
  };
  for (const Tip& tip : tips) {
    if (last_resort && live_triangles_ <= target) break;
    if (!last_resort && !(tip.error <= collapse_error_)) continue;
    if (!usable(tip)) continue;
    const size_t after = live_triangles_ + 1 - tip.faces.size();  // the tip's faces are all live
    if (target > 0 && after < (last_resort ? floor : target)) continue;
    flatten(tip);
  }
  if (last_resort && changes == 0 && live_triangles_ > target) {
    const Tip* smallest = nullptr;
    for (const Tip& tip : tips)
      if (usable(tip) && (!smallest || tip.faces.size() < smallest->faces.size())) smallest = &tip;
    if (smallest) flatten(*smallest);
  }
  return changes > 0;
}

// Of the faces on the right of a loop at its position i, the one on the loop's edge from
// position i + 1 (it runs i + 1 -> i).
uint32_t Simplifier::right_face_on_loop(const std::array<uint32_t, 3>& loop, int i,
                                        const std::vector<uint32_t>& right) const {
  const uint32_t p = loop[i], next = loop[(i + 1) % 3];
  for (uint32_t t : right)
    for (int k = 0; k < 3; ++k)
      if (wedge_position_[triangles_[t][k]] == next && wedge_position_[triangles_[t][(k + 1) % 3]] == p) return t;
  return right.front();
}

// Cuts a loop round a handle: its positions are split, the faces on the right getting copies
// (with copies of their wedges), and a triangle closes each side. The surface stays a closed
// 2-manifold with one handle fewer. `left` and `right` are the faces at each loop position.
// Not where the closing triangles would be slivers, or moving the sides apart would turn a
// face too far (as try_collapse checks).
bool Simplifier::cut_handle(const std::array<uint32_t, 3>& loop, const std::array<std::vector<uint32_t>, 3>& left,
                            const std::array<std::vector<uint32_t>, 3>& right) {
  // The two sides draw apart along the loop's normal, each by a twentieth of the loop's
  // mean edge, so that the triangles closing them do not lie on each other: the left side's
  // faces run a -> b -> c, so it lies on the side the normal points to.
  const Vec3d pa = position(loop[0]), pb = position(loop[1]), pc = position(loop[2]);
  const Vec3d cross = (pb - pa).cross(pc - pa);
  if (!(triangle_quality(pa, pb, pc, cross.norm()) >= options_.min_triangle_quality)) return false;
  const Vec3d normal = cross.normalized();
  const double apart = ((pb - pa).norm() + (pc - pb).norm() + (pa - pc).norm()) / 60;
  // Every point of a closing triangle lies within this distance of a corner, which lay on
  // the surface so far: a bound of the cut's error.
  const Vec3d centroid = (pa + pb + pc) / 3;
  double error = 0;
  for (const Vec3d& p : {pa, pb, pc}) error = std::max(error, (p - centroid).norm() + apart);
  if (!(error <= max_error_internal_)) return false;
  for (int side = 0; side < 2; ++side)
    for (const auto& faces : side == 0 ? left : right)
      for (uint32_t t : faces) {
        Vec3d before[3], after[3];
        for (int k = 0; k < 3; ++k) {
          const uint32_t q = wedge_position_[triangles_[t][k]];
          before[k] = position(q);
          const bool moves = q == loop[0] || q == loop[1] || q == loop[2];
          after[k] = before[k] + (moves ? (side == 0 ? apart : -apart) : 0.0) * normal;
        }
        const Vec3d n0 = (before[1] - before[0]).cross(before[2] - before[0]);
        const Vec3d n1 = (after[1] - after[0]).cross(after[2] - after[0]);
        if (!turn_allowed(n0, n0.norm(), n1, n1.norm(), cos_normal_change_)) return false;
      }

  own_wedge_positions();
  list_triangle_origins();
  // The right side's faces on the loop's edges, found before any corner is relabelled.
  std::array<uint32_t, 3> left_wedge{}, right_wedge{}, right_on_edge{};
  for (int i = 0; i < 3; ++i) right_on_edge[i] = right_face_on_loop(loop, i, right[i]);
  for (int i = 0; i < 3; ++i) {
    const uint32_t p = loop[i], copy = static_cast<uint32_t>(positions_.size());
    // Each quadric is centred on its position (quadric_at): it moves along.
    const Vec3d at = position(p);
    const Vec3f place = to_model(at - apart * normal), kept_place = to_model(at + apart * normal);
    const StoredQuadric quadric(quadric_at(p, to_internal(place))), kept(quadric_at(p, to_internal(kept_place)));
    positions_[p] = kept_place;
    quadrics_[p] = kept;
    PositionState state = state_[p];
    state.faces_changed = 0, state.pass = kFree, state.mark = 0;
    positions_.push_back(place);
    quadrics_.push_back(quadric);
    state_.push_back(state);
    position_forward_.push_back(copy);
    std::vector<std::pair<uint32_t, uint32_t>> copied;  // (wedge, its copy)
    for (uint32_t t : right[i])
      for (uint32_t& w : triangles_[t]) {
        if (wedge_position_[w] != p) continue;
        auto it = std::find_if(copied.begin(), copied.end(), [&](const auto& c) { return c.first == w; });
        if (it == copied.end()) {
          const uint32_t fresh = static_cast<uint32_t>(own_wedge_position_.size());
          own_wedge_position_.push_back(copy);
          if (attributes_.has_normals()) attributes_.normals.push_back(Vec3f(attributes_.normals[w]));
          for (int s = 0; s < 2; ++s)
            if (attributes_.has_uvs(s)) attributes_.uvs[s].push_back(Vec2f(attributes_.uvs[s][w]));
          if (attributes_.has_colors()) attributes_.colors.push_back(Vec4f(attributes_.colors[w]));
          if (!channels_.empty()) {
            const size_t floats = AttributeQuadric::floats(channels_.size());
            for (size_t k = 0; k < floats; ++k)
              attribute_quadrics_.push_back(float(attribute_quadrics_[w * floats + k]));
            added_wedge_reference_.push_back(reference_wedge(w));
            attribute_weight_.push_back(double(attribute_weight_[w]));
          }
          it = copied.insert(copied.end(), {w, fresh});
        }
        w = it->second;
      }
    // A seam is a position with more than one wedge: each side has its own now.
    set_seam_flags(p, distinct_wedges(p, left[i].begin(), left[i].end()));
    set_seam_flags(copy, copied.size());
    for (uint32_t w : triangles_[left[i].front()])
      if (wedge_position_[w] == p) left_wedge[i] = w;
    for (uint32_t w : triangles_[right_on_edge[i]])
      if (wedge_position_[w] == copy) right_wedge[i] = w;
  }
  // The left side's faces run a -> b -> c, the right side's the other way.
  add_triangle({left_wedge[0], left_wedge[2], left_wedge[1]}, triangle_origin_[left[0].front()]);
  add_triangle({right_wedge[0], right_wedge[1], right_wedge[2]}, triangle_origin_[right[0].front()]);
  reached_error_ = std::max(reached_error_, error);
  return true;
}

// How far a tip's farthest position lies from the triangle of its loop; infinite for a tip
// with a position that may not go (a non-manifold spot, a border) or that has faces outside
// it (where a cut since the adjacency was built has cut the search for the tip short), with
// no position off the loop, or whose triangle would be a sliver.
double Simplifier::tip_error(const std::array<uint32_t, 3>& loop, const std::vector<uint32_t>& faces) const {
  const Vec3d a = position(loop[0]), b = position(loop[1]), c = position(loop[2]);
  const double unusable = std::numeric_limits<double>::infinity();
  const double cap_area2 = (b - a).cross(c - a).norm();
  if (!(triangle_quality(a, b, c, cap_area2) >= options_.min_triangle_quality)) return unusable;
  std::vector<uint32_t> sorted(faces);
  std::sort(sorted.begin(), sorted.end());
  double error = -1;  // no position off the loop: no tip (the loop has become a face)
  for (uint32_t t : faces)
    for (uint32_t w : triangles_[t]) {
      const uint32_t p = wedge_position_[w];
      if (p == loop[0] || p == loop[1] || p == loop[2]) continue;
      if (p >= adjacency_offset_.size() - 1 || kind(p) != PositionKind::free) return unusable;
      for (uint32_t k = adjacency_offset_[p]; k < adjacency_offset_[p + 1]; ++k)
        if (triangle_alive_[adjacency_[k]] && !std::binary_search(sorted.begin(), sorted.end(), adjacency_[k]))
          return unusable;
      error = std::max(error, distance_to_triangle(position(p), a, b, c));
    }
  return error >= 0 ? error : unusable;
}

// The tip's faces go and the triangle `cap` takes their place; its positions other than the
// loop's forward to the nearest loop position.
void Simplifier::remove_tip(const std::array<uint32_t, 3>& loop, const std::array<uint32_t, 3>& cap,
                            const std::vector<uint32_t>& faces) {
  list_triangle_origins();
  for (uint32_t t : faces) {
    for (uint32_t w : triangles_[t]) {
      const uint32_t p = wedge_position_[w];
      if (p == loop[0] || p == loop[1] || p == loop[2] || position_forward_[p] != p) continue;
      uint32_t nearest = loop[0];
      for (uint32_t q : loop)
        if ((position(q) - position(p)).squaredNorm() < (position(nearest) - position(p)).squaredNorm()) nearest = q;
      position_forward_[p] = nearest;
    }
    triangle_alive_[t] = 0;
    --live_triangles_;
  }
  add_triangle(cap, triangle_origin_[faces.front()]);
}

void Simplifier::add_triangle(const Triangle& wedges, uint32_t origin) {
  if (triangle_origin_.empty())
    added_origin_.push_back(origin);
  else
    triangle_origin_.push_back(origin);
  triangles_.push_back(wedges);
  triangle_alive_.push_back(1);
  ++live_triangles_;
}

// The faces at p from the one running p -> next round to the one running prev -> p, the left
// side of a loop through prev, p and next, into `arc`; false when p's faces have no such arc.
bool Simplifier::left_arc(uint32_t p, uint32_t prev, uint32_t next, std::vector<uint32_t>& arc) const {
  arc.clear();
  auto corner = [&](uint32_t t) {
    for (int k = 0; k < 3; ++k)
      if (wedge_position_[triangles_[t][k]] == p) return k;
    return -1;
  };
  auto face_running_to = [&](uint32_t x) {  // the face at p that runs p -> x
    for (uint32_t k = adjacency_offset_[p]; k < adjacency_offset_[p + 1]; ++k) {
      const uint32_t t = adjacency_[k];
      const int c = triangle_alive_[t] ? corner(t) : -1;
      if (c >= 0 && wedge_position_[triangles_[t][(c + 1) % 3]] == x) return t;
    }
    return UINT32_MAX;
  };
  const size_t fan = adjacency_offset_[p + 1] - adjacency_offset_[p];
  for (uint32_t t = face_running_to(next); t != UINT32_MAX && arc.size() < fan;) {
    arc.push_back(t);
    const uint32_t from = wedge_position_[triangles_[t][(corner(t) + 2) % 3]];  // t runs from -> p
    if (from == prev) return true;
    if (from == next) return false;
    t = face_running_to(from);
  }
  return false;
}

// Whether the faces on the two sides of a loop reach each other across edges other than the
// loop's (kSidesMeet), or which side is closed off by the loop, its faces into `closed`. Both
// sides grow in turn, a face at a time, so that a small closed side (the faces round a
// position of three edges, say) ends the search as soon as it is used up; a search of more
// than kHandleWalk faces ends it too (kSidesUnknown). Faces of positions changed since the
// adjacency was built are not reached: the answer may then be unknown where it was known,
// never wrong.
int Simplifier::sides_meet(const std::array<uint32_t, 3>& loop, const std::vector<uint32_t>& left,
                           const std::vector<uint32_t>& right, std::vector<uint32_t>& closed) const {
  constexpr size_t kHandleWalk = 16384;
  auto on_loop = [&](uint32_t p) { return p == loop[0] || p == loop[1] || p == loop[2]; };
  std::unordered_map<uint32_t, int> side;  // face -> kLeftClosed or kRightClosed, the side it is on
  std::array<std::vector<uint32_t>, 2> queue{left, right};
  std::array<size_t, 2> next{0, 0};
  for (int s = 0; s < 2; ++s)
    for (uint32_t t : queue[s]) side[t] = s;
  for (int s = 0; side.size() < kHandleWalk; s = 1 - s) {
    if (next[s] == queue[s].size()) {
      closed = std::move(queue[s]);
      return s;
    }
    const uint32_t from = queue[s][next[s]++];
    const Triangle& t = triangles_[from];
    for (int k = 0; k < 3; ++k) {
      const uint32_t u = wedge_position_[t[k]], w = wedge_position_[t[(k + 1) % 3]];
      if ((on_loop(u) && on_loop(w)) || u >= adjacency_offset_.size() - 1) continue;
      for (uint32_t j = adjacency_offset_[u]; j < adjacency_offset_[u + 1]; ++j) {
        const uint32_t f = adjacency_[j];
        if (f == from || !triangle_alive_[f]) continue;
        bool has_u = false, has_w = false;
        for (uint32_t x : triangles_[f]) has_u |= wedge_position_[x] == u, has_w |= wedge_position_[x] == w;
        if (!has_u || !has_w) continue;
        const auto [it, fresh] = side.emplace(f, s);
        if (!fresh && it->second != s) return kSidesMeet;
        if (fresh) queue[s].push_back(f);
      }
    }
  }
  return kSidesUnknown;
}

// With topology change allowed and a triangle target, whole connected components (through
// shared positions) go. Removing one costs its bounding-box diagonal plus its distance to the
// rest (the components too large to be candidates), a bound of how far its points end up
// from the surface that is left. Which:
//  - `debris`, before any collapse: pieces below the target's resolution, whose share of the
//    surface area would get fewer triangles than a tetrahedron has and whose cost is under a
//    quarter of the target's typical edge, sqrt(area / target) (on the angel and the
//    half-resolution dragon, a half or an eighth gave Hausdorff maxima up to 1.5 and 2.4
//    times as large). Left to the passes, such specks would go only after the collapses had
//    crushed everything else to make room for them;
//  - `until_target`, when no collapse is left: those with a diagonal under a typical edge,
//    the cheapest first (a distance past a typical edge counting as one), until the target
//    is met.
// The component with the largest area always stays, and so does one whose cost exceeds the
// error bound.
bool Simplifier::drop_components(Removal which) {
  const uint32_t n = static_cast<uint32_t>(positions_.size());
  LargeVector<uint32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (size_t t = 0; t < triangles_.size(); ++t) {
    if (!triangle_alive_[t]) continue;
    for (int k = 1; k < 3; ++k) {
      const uint32_t r0 = find(wedge_position_[triangles_[t][0]]), rk = find(wedge_position_[triangles_[t][k]]);
      if (r0 != rk) parent[std::max(r0, rk)] = std::min(r0, rk);
    }
  }
  struct Component {
    Vec3d low = Vec3d::Constant(std::numeric_limits<double>::infinity()), high = -low;
    double area = 0;
    uint32_t faces = 0;
    double diagonal() const { return (high - low).norm(); }
  };
  // Components are numbered in the order of their first face: ties keep that order.
  std::vector<Component> components;
  LargeVector<uint32_t> component_of(n, UINT32_MAX);  // per position with a live face
  for (size_t t = 0; t < triangles_.size(); ++t) {
    if (!triangle_alive_[t]) continue;
    uint32_t& id = component_of[find(wedge_position_[triangles_[t][0]])];
    if (id == UINT32_MAX) {
      id = static_cast<uint32_t>(components.size());
      components.emplace_back();
    }
    Component& c = components[id];
    const Vec3d p0 = current(triangles_[t][0]), p1 = current(triangles_[t][1]), p2 = current(triangles_[t][2]);
    for (const Vec3d& p : {p0, p1, p2}) c.low = c.low.cwiseMin(p), c.high = c.high.cwiseMax(p);
    c.area += 0.5 * (p1 - p0).cross(p2 - p0).norm();
    ++c.faces;
  }
  if (components.size() < 2) return false;
  for (uint32_t p = 0; p < n; ++p)
    if (component_of[find(p)] != UINT32_MAX) component_of[p] = component_of[find(p)];
  LargeVector<uint32_t>().swap(parent);  // the rest needs component_of only
  size_t largest = 0;
  double total_area = 0;
  for (size_t i = 0; i < components.size(); ++i) {
    total_area += components[i].area;
    if (components[i].area > components[largest].area) largest = i;
  }
  const double target = static_cast<double>(options_.target_triangles);
  const double typical_edge = target > 0 ? std::sqrt(total_area / target) : 0;
  // The largest cost that can matter, past which a component stays whatever else holds.
  const double radius = which == Removal::debris ? 0.25 * typical_edge : typical_edge;
  if (!(radius > 0) || !std::isfinite(radius)) return false;
  std::vector<uint32_t> candidates;
  for (uint32_t i = 0; i < components.size(); ++i) {
    const double diagonal = components[i].diagonal();
    const bool small = which != Removal::debris || target * components[i].area < 4 * total_area;
    if (i != largest && diagonal <= max_error_internal_ && diagonal < radius && small) candidates.push_back(i);
  }
  if (candidates.empty()) return false;
  // Each candidate's distance to the rest: the nearest position of a component that is no
  // candidate (pieces of one cluster of debris are not each other's rest), on a grid of
  // `radius` cells (a vertex-to-vertex distance, above the surface distance by at most an
  // edge).
  auto cell_of = [&](const Vec3d& p) {
    // Clamped before the cast (a stray far point could make a cell index overflow); cells
    // that alias only add positions that are then measured exactly.
    const Eigen::Array3d cell = (p / radius).array().floor().max(-1e15).min(1e15);
    auto bits = [](double x) { return uint64_t(int64_t(x)) & 0x1fffff; };
    return (bits(cell.x()) << 42) | (bits(cell.y()) << 21) | bits(cell.z());
  };
  std::vector<char> candidate(components.size(), 0);
  for (uint32_t i : candidates) candidate[i] = 1;
  std::vector<std::vector<uint32_t>> members(components.size());  // of the candidates
  for (uint32_t p = 0; p < n; ++p)
    if (component_of[p] != UINT32_MAX && position_forward_[p] == p && candidate[component_of[p]])
      members[component_of[p]].push_back(p);
  // The grid holds only the cells a candidate's positions search, the 27 round each: a
  // candidate is smaller than a cell, so it spans at most 2 x 2 x 2 of them and searches at
  // most 64. A grid of every position would be the run's peak (16 bytes per vertex).
  auto unique_sorted = [](LargeVector<uint64_t>& cells, size_t from) {
    std::sort(cells.begin() + from, cells.end());
    cells.erase(std::unique(cells.begin() + from, cells.end()), cells.end());
  };
  // Candidates of a few positions each search mostly the same cells: the list is made unique
  // whenever it has doubled, so that it stays near the number of cells searched.
  LargeVector<uint64_t> searched;
  size_t unique_size = 0;
  for (uint32_t i : candidates) {
    const size_t from = searched.size();
    for (uint32_t p : members[i])
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) searched.push_back(cell_of(position(p) + radius * Vec3d(dx, dy, dz)));
    unique_sorted(searched, from);
    if (searched.size() > 2 * unique_size + 4096) {
      unique_sorted(searched, 0);
      unique_size = searched.size();
    }
  }
  unique_sorted(searched, 0);
  LargeVector<std::pair<uint64_t, uint32_t>> grid;  // (cell, position) of the components that stay
  for (uint32_t p = 0; p < n; ++p)
    if (component_of[p] != UINT32_MAX && position_forward_[p] == p && !candidate[component_of[p]]) {
      const uint64_t cell = cell_of(position(p));
      if (std::binary_search(searched.begin(), searched.end(), cell)) grid.push_back({cell, p});
    }
  std::sort(grid.begin(), grid.end());
  std::vector<std::pair<double, uint32_t>> order;  // (cost, component)
  for (uint32_t i : candidates) {
    double nearest = std::numeric_limits<double>::infinity();
    for (uint32_t p : members[i])
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            const uint64_t key = cell_of(position(p) + radius * Vec3d(dx, dy, dz));
            auto it = std::lower_bound(grid.begin(), grid.end(), std::pair<uint64_t, uint32_t>{key, 0});
            for (; it != grid.end() && it->first == key; ++it)
              nearest = std::min(nearest, (position(it->second) - position(p)).norm());
          }
    // Debris lies near what stays. The last resort takes any small component, the nearest
    // first: what stays may by then be too coarse for a vertex to lie within the radius.
    const double cost = components[i].diagonal() + std::min(nearest, radius);
    if ((which == Removal::until_target || cost < radius) && cost <= max_error_internal_) order.push_back({cost, i});
  }
  std::sort(order.begin(), order.end());
  std::vector<char> drop(components.size(), 0);
  size_t live_after = live_triangles_;
  for (const auto& [cost, i] : order) {
    if (which == Removal::until_target && live_after <= options_.target_triangles) break;
    drop[i] = 1;
    live_after -= components[i].faces;
    reached_error_ = std::max(reached_error_, cost);
  }
  if (live_after == live_triangles_) return false;
  for (size_t t = 0; t < triangles_.size(); ++t) {
    if (!triangle_alive_[t] || !drop[component_of[wedge_position_[triangles_[t][0]]]]) continue;
    triangle_alive_[t] = 0;
    --live_triangles_;
  }
  return true;
}

bool Simplifier::run_pass() {
  build_adjacency();
  if (passes_ == 0) classify_positions();
  if (options_.allow_topology_change) {
    if (resolve_blocked_loops(/*last_resort=*/false)) build_adjacency();
    if (fill_triangle_holes()) build_adjacency();
  }
  if (passes_ > 0) recount_seams();
  reset_pass_marks();
  face_count_.resize(positions_.size());
  for (size_t p = 0; p < positions_.size(); ++p) face_count_[p] = adjacency_offset_[p + 1] - adjacency_offset_[p];
  // Collapse the cheapest quarter of the list only, so that each pass stays close to the
  // greedy order a priority queue would follow (a half per pass costs 5-10% of RMS on the
  // scans, a tenth gains 1-3% and takes twice as long). The passes near the target decide
  // most of the output's error and are small: there a tenth (on the laser scans at 10% and
  // 1%, each target also 3% above and below: RMS 0.9% lower, Hausdorff 0.7% lower, 0.6% more
  // time; a twentieth, or a tenth from 3 or 4 times the target on, gain no more and take
  // 6-11% longer).
  // Near means at most twice the target's triangles and a quarter of the input's: a level
  // of a halving chain, or any run to more than a quarter of its input, keeps a quarter
  // throughout (a tenth would take about twice as long).
  const size_t target = options_.target_triangles;
  const bool near_target = target > 0 && live_triangles_ <= std::min(2 * target, input_.triangles.size() / 4);
  const double share = near_target ? kNearTargetShare : kPassShare;
  // Only the cheap end of the list is used: the edges dearer than the share and a margin (an
  // estimate from a sample) are counted but not kept, and all are kept again when the
  // estimate falls short of the share. The first pass's list is the largest structure of
  // the run.
  kept_share_ = share + kKeptMargin;
  const float estimate =
      keep_every_edge_ ? std::numeric_limits<float>::infinity() : estimate_cost_quantile(kept_share_);
  size_t collapsible = list_and_price_edges(estimate);
  if (collapsible == 0) return false;
  LargeVector<Candidate>& order = candidates_;
  const size_t last = static_cast<size_t>(double(collapsible - 1) * share);  // of the share
  if (order.size() <= last) collapsible = list_and_price_edges(std::numeric_limits<float>::infinity());
  auto cheaper = [](const Candidate& x, const Candidate& y) {
    return x.cost != y.cost ? x.cost < y.cost : x.a != y.a ? x.a < y.a : x.edge().b < y.edge().b;
  };
  // Only the front of the list is ever used: sort that, and more when a pass goes past it.
  std::nth_element(order.begin(), order.begin() + last, order.end(), cheaper);
  std::sort(order.begin(), order.begin() + last + 1, cheaper);
  size_t sorted = last + 1;
  const float pass_limit = order[last].cost;
  for (PositionState& state : state_) state.pass = kFree;
  const size_t before = collapses_;
  // Cheap edges that fail their checks stay cheap: past the limit a pass goes on until it
  // has done a useful share of work, or the same blocked edges would end every pass.
  const size_t useful = collapsible / 32 + 1;
  LargeVector<uint32_t>& batch = batch_;
  LargeVector<uint32_t>& deferred = deferred_;
  LargeVector<uint32_t>& deferred_next = deferred_next_;
  deferred.clear();
  size_t next = 0;
  while (next < order.size() && !(target > 0 && live_triangles_ <= target)) {
    // Choose in cost order the edges whose ends no earlier choice of this pass holds, no
    // more than reach the target (a collapse removes one or two triangles), then collapse
    // them in edge order: it follows the input's vertex order, so neighbouring collapses
    // find each other's data in the cache, where cost order jumps across the whole mesh.
    const size_t needed = target > 0 ? (live_triangles_ - target + 1) / 2 : SIZE_MAX;
    batch.clear();
    // An edge passed over because a choice still pending held one of its ends comes back in
    // the next batch, before anything dearer: that choice may fail its checks. Without this
    // a failing choice blocks its neighbours for the pass, and at 1% of the triangles, where
    // many fail, a pass does half the work and the order drifts from the greedy one (dragon:
    // twice the passes, RMS 40% higher).
    auto choose = [&](uint32_t index) {
      const Edge e = order[index].edge();
      PositionState &state_a = state_[e.a], &state_b = state_[e.b];
      if (state_a.pass == kPending || state_b.pass == kPending) {
        if (state_a.pass != kCollapsed && state_b.pass != kCollapsed) deferred_next.push_back(index);
      } else if (state_a.pass == kFree && state_b.pass == kFree) {
        state_a.pass = state_b.pass = kPending;
        batch.push_back(index);
      }
    };
    deferred_next.clear();
    for (uint32_t index : deferred) {
      if (batch.size() < needed)
        choose(index);
      else
        deferred_next.push_back(index);
    }
    for (; next < order.size() && batch.size() < needed; ++next) {
      if (next == sorted) {
        const size_t end = std::min(order.size(), sorted + sorted / 4 + 1024);
        std::nth_element(order.begin() + sorted, order.begin() + (end - 1), order.end(), cheaper);
        std::sort(order.begin() + sorted, order.begin() + end, cheaper);
        sorted = end;
      }
      if (order[next].cost > pass_limit && collapses_ - before + batch.size() >= useful) break;
      choose(static_cast<uint32_t>(next));
    }
    std::swap(deferred, deferred_next);
    if (batch.empty()) break;
    std::sort(batch.begin(), batch.end(), [&](uint32_t x, uint32_t y) {
      return order[x].a != order[y].a ? order[x].a < order[y].a : order[x].edge().b < order[y].edge().b;
    });
    for (size_t i = 0; i < batch.size(); ++i) {
      const uint32_t index = batch[i];
      const Edge e = order[index].edge();
      if (target > 0 && live_triangles_ <= target) break;
      // The collapses wait on memory more than on arithmetic: fetch the faces a few ahead.
      if (i + kPrefetchAhead < batch.size()) {
        const Edge ahead = order[batch[i + kPrefetchAhead]].edge();
        for (uint32_t p : {ahead.a, ahead.b})
          for (uint32_t k = adjacency_offset_[p]; k < adjacency_offset_[p + 1]; ++k) {
            __builtin_prefetch(&triangles_[adjacency_[k]]);
            __builtin_prefetch(&triangle_alive_[adjacency_[k]]);
          }
      }
      // A collapse that the pass's earlier ones have made dearer than what the pass allows
      // waits for the next pass, which orders it anew (on the scans at 1% and 10%: RMS 1-2%
      // lower, and lower Hausdorff maxima in most cases).
      const bool collapsed = try_collapse(e, std::max(pass_limit, order[index].cost));
      state_[e.a].pass = state_[e.b].pass = collapsed ? kCollapsed : kFree;
    }
  }
  // A cut list that ran out before the pass did a useful share of work leaves the dearer
  // edges untried: the cheap ones fail their checks (closed tetrahedra, say, which may not
  // collapse), and would crowd every cut list. From the next pass on, every edge is kept.
  const bool ran_out = order.size() < collapsible && next == order.size() && collapses_ - before < useful;
  if (ran_out) keep_every_edge_ = true;
  ++passes_;
  compact_triangles();
  return collapses_ > before || ran_out;
}

// Drops the dead triangles, for the next pass and for the output. The first time, the pass's
// edge list and adjacency go first: the memory they return to the system (LargeVector) makes
// room for the origins, and for the next pass's arrays, which would otherwise raise the run's
// peak above the first pass's (the dragon: by 8 bytes per vertex). Later passes keep the
// memory of the lists, which shrink from pass to pass: fresh memory costs a page fault per
// page, and zeroing it (list_and_price_edges replaces a list that has become too small).
void Simplifier::compact_triangles() {
  if (live_triangles_ == triangles_.size()) return;
  if (!lists_trimmed_) {
    LargeVector<Candidate>().swap(candidates_);
    LargeVector<uint32_t>().swap(adjacency_);
    lists_trimmed_ = true;
  }
  const bool identity = triangle_origin_.empty();
  const size_t identity_end = triangles_.size() - added_origin_.size();  // while identity
  if (identity) triangle_origin_.reserve(live_triangles_ + spare_triangles_);
  size_t kept = 0;
  for (size_t t = 0; t < triangles_.size(); ++t)
    if (triangle_alive_[t]) {
      triangles_[kept] = triangles_[t];
      if (identity)
        triangle_origin_.push_back(t < identity_end ? static_cast<uint32_t>(t) : added_origin_[t - identity_end]);
      else
        triangle_origin_[kept] = triangle_origin_[t];
      ++kept;
    }
  std::vector<uint32_t>().swap(added_origin_);
  triangles_.resize(kept);
  triangle_origin_.resize(kept);
  triangle_alive_.assign(kept, 1);
}

void Simplifier::list_triangle_origins() {
  if (!triangle_origin_.empty()) return;
  const size_t identity_end = triangles_.size() - added_origin_.size();
  triangle_origin_.reserve(triangles_.size() + spare_triangles_);
  triangle_origin_.resize(identity_end);
  std::iota(triangle_origin_.begin(), triangle_origin_.end(), 0u);
  triangle_origin_.insert(triangle_origin_.end(), added_origin_.begin(), added_origin_.end());
  std::vector<uint32_t>().swap(added_origin_);
}

SimplifyResult Simplifier::finish() {
  compact_triangles();  // components removed after the last pass
  list_triangle_origins();
  SimplifyResult result;
  Mesh& out = result.mesh;
  LargeVector<uint32_t> new_wedge(wedge_position_.size(), UINT32_MAX), new_position(positions_.size(), UINT32_MAX);
  for (const Triangle& t : triangles_)
    for (uint32_t w : t) {
      const uint32_t p = wedge_position_[w];
      if (new_position[p] == UINT32_MAX) {
        new_position[p] = static_cast<uint32_t>(out.positions.size());
        out.positions.push_back(positions_[p]);
      }
      if (new_wedge[w] == UINT32_MAX) {
        new_wedge[w] = static_cast<uint32_t>(out.wedge_position.size());
        out.wedge_position.push_back(new_position[p]);
        if (attributes_.has_normals()) out.normals.push_back(attributes_.normals[w]);
        for (int s = 0; s < 2; ++s)
          if (attributes_.has_uvs(s)) out.uvs[s].push_back(attributes_.uvs[s][w]);
        if (attributes_.has_colors()) out.colors.push_back(attributes_.colors[w]);
      }
    }
  for (const Triangle& t : triangles_) out.triangles.push_back({new_wedge[t[0]], new_wedge[t[1]], new_wedge[t[2]]});
  std::vector<uint8_t> wedges_at(out.positions.size(), 0);
  for (uint32_t p : out.wedge_position) wedges_at[p] = uint8_t(std::min(3, wedges_at[p] + 1));
  result.seam_corners = size_t(std::count(wedges_at.begin(), wedges_at.end(), uint8_t(3)));
  out.materials = input_.materials;
  if (!input_.triangle_material.empty())
    for (uint32_t origin : triangle_origin_) out.triangle_material.push_back(input_.triangle_material[origin]);
  result.triangle_origin.assign(triangle_origin_.begin(), triangle_origin_.end());
  // The input's positions only: where a handle was cut, its copy on the far side is no input's.
  result.position_map.resize(input_.positions.size());
  for (uint32_t p = 0; p < input_.positions.size(); ++p) {
    uint32_t q = p;
    while (position_forward_[q] != q) q = position_forward_[q];
    result.position_map[p] = new_position[q];
  }
  result.error = reached_error_ * scale_;
  result.relative_error = reached_error_;
  result.collapses = collapses_;
  result.target_triangles = options_.target_triangles;
  result.handles_cut = handles_cut_;
  result.tips_flattened = tips_flattened_;
  result.passes = passes_;
  return result;
}

SimplifyResult Simplifier::run() {
  prepare();
  compute_quadrics();
  if (options_.allow_topology_change && options_.target_triangles > 0) drop_components(Removal::debris);
  while (!(options_.target_triangles > 0 && live_triangles_ <= options_.target_triangles))
    if (!run_pass()) {
      // No collapse is left anywhere: the handles and tips that blocked the last pass's
      // collapses are cut, or go, the cheapest tips first, which lets collapses go on; then
      // components, whose removal never allows one elsewhere.
      if (options_.allow_topology_change && options_.target_triangles > 0 && !handle_loops_.empty()) {
        build_adjacency();
        if (resolve_blocked_loops(/*last_resort=*/true)) {
          ++passes_;
          continue;
        }
      }
      if (!options_.allow_topology_change || options_.target_triangles == 0 || !drop_components(Removal::until_target))
        break;
      ++passes_;
    }
  // The passes' lists go before the output is built: they would add to its peak memory.
  LargeVector<Candidate>().swap(candidates_);
  LargeVector<uint32_t>().swap(adjacency_);
  std::vector<StarArea>().swap(star_window_.stars);
  return finish();
}

}  // namespace

SimplifyResult simplify(const Mesh& mesh, const SimplifyOptions& options) {
  if (!(options.max_error >= 0)) throw UsageError("", "the error bound must be zero or positive");
  if (!(options.border_weight >= 0) || !std::isfinite(options.border_weight))
    throw UsageError("", "the border weight must be a finite non-negative number");
  if (!(options.max_normal_change_degrees > 0 && options.max_normal_change_degrees <= 180))
    throw UsageError("", "the normal-change limit must be in (0, 180] degrees");
  for (double w : {options.normal_weight, options.uv_weight, options.color_weight})
    if (!(w >= 0) || !std::isfinite(w)) throw UsageError("", "attribute weights must be finite and non-negative");
  if (!(options.min_triangle_quality >= 0 && options.min_triangle_quality < 1))
    throw UsageError("", "the triangle-quality limit must be in [0, 1)");
  if (!(options.fit_iterations >= 0 && options.fit_iterations <= 100))
    throw UsageError("", "the fit iterations must be in [0, 100]");
  if (mesh.positions.size() >= (size_t(1) << kPositionBits))
    throw InputError("", fmt::format("{} positions: the simplifier takes fewer than {}", mesh.positions.size(),
                                     size_t(1) << kPositionBits));
  SimplifyResult result = Simplifier(mesh, options).run();
  if (options.fit_iterations > 0) SurfaceFitter(mesh).fit(result.mesh, options.lock_border, options.fit_iterations);
  return result;
}

}  // namespace meshlod
