// What the simplifier does where the user allows topology change (SimplifyOptions::
// allow_topology_change): border loops of three edges closed by a triangle, handles whose girth
// has shrunk to three edges cut, thin tips pinched off at such loops flattened, and small
// components removed, with the helpers they share (add_triangle, left_arc, sides_meet, ...).
// They are called from run_pass and run (simplify.cpp): before the first pass (debris), at each
// pass (holes, blocked loops), and once no collapse is left (the last resort).
#include "simplifier.h"

#include "meshlod/closest_point.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <set>
#include <unordered_map>
#include <unordered_set>

namespace meshlod::simplifier {

namespace {

double distance_to_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Eigen::Vector2d w = closest_on_triangle(p, a, b, c);
  return (a + w[0] * (b - a) + w[1] * (c - a) - p).norm();
}

// The most faces a tip pinched off at a loop of three edges may have to give way to a
// triangle (see resolve_blocked_loops); the coral's at 1% have 3 to 131.
constexpr size_t kMaxTipFaces = 256;

}  // namespace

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
    if (!position_block_.empty()) position_block_.push_back(position_block_[p]);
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

}  // namespace meshlod::simplifier
