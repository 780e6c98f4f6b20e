// The baker (Cignoni, Montani, Rocchini, Scopigno 1998), in the order it runs:
//  1. the original's attribute sources: normals (smooth ones when it has none), decoded
//     base-colour textures, vertex colours; one Embree scene over it;
//  2. the ray reach: twice the Hausdorff distance between the surfaces, estimated Metro-style
//     from samples of both;
//  3. texel ownership: every texel whose centre lies within sqrt(2) texels of an LOD
//     triangle in UV space belongs to the nearest such triangle (inside beats near);
//  4. per owned texel, N x N stratified samples (over the texel, or over the 2 x 2 texels
//     round it for the tent filter) clamped onto the owner triangle: the LOD point and
//     normal, the corresponding original point (the nearest trusted ray hit along +-normal,
//     else the exact closest point), the original's attributes there, weighted by the filter;
//  5. gutters: every chart grown into the texels around it (a dilation), push-pull for the
//     rest, so that mip levels average only a chart's own values; normals renormalized.
// Every texel is computed on its own from the same inputs, so the maps do not depend on the
// thread count.
#include "images.h"

#include "meshlod/closest_point.h"
#include "meshlod/huge_pages.h"

#include <fmt/format.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <optional>
#include <tuple>
#include <vector>

namespace meshlod {

namespace {

// Texel centres this close to a triangle (in texels) are baked for it: a bilinear lookup at
// any point of the triangle then reads only texels baked for that triangle.
constexpr float texel_reach = 1.41422f;
constexpr uint32_t no_owner = UINT32_MAX;

// v / |v| with one division (Eigen's normalized() divides every component); zero stays zero.
inline Vec3f unit(const Vec3f& v) {
  const float length = v.norm();
  return length > 0 ? Vec3f(v * (1 / length)) : v;
}

void check_options(const BakeOptions& options) {
  if (options.size < 16 || options.size > 8192)
    throw UsageError("", fmt::format("--size {} is outside 16..8192", options.size));
  if (options.supersample < 1 || options.supersample > 8)
    throw UsageError("", fmt::format("--supersample {} is outside 1..8", options.supersample));
  if (!std::isfinite(options.max_distance)) throw UsageError("", "--max-distance must be finite");
  if (!(options.max_hit_angle_degrees > 0 && options.max_hit_angle_degrees <= 180))
    throw UsageError("", "the hit angle limit must be in (0, 180] degrees");
  if (!options.bake_normal && !options.bake_color && !options.bake_displacement) throw UsageError("", "no map to bake");
}

// The z component of the 3D cross product of two plane vectors: twice the signed area they span.
inline float cross(const Vec2f& u, const Vec2f& v) {
  return u.x() * v.y() - u.y() * v.x();
}

// The closest point of triangle abc to p, all in texel units: distance and barycentric weights.
struct PlanarClosest {
  float distance;
  Vec3f weights;
};

PlanarClosest closest_on_segment(const Vec2f& p, const Vec2f& a, const Vec2f& b, int ia, int ib) {
  const Vec2f ab = b - a;
  const float length2 = ab.squaredNorm();
  const float s = length2 > 0 ? std::clamp((p - a).dot(ab) / length2, 0.0f, 1.0f) : 0.0f;
  PlanarClosest r{(a + s * ab - p).norm(), Vec3f::Zero()};
  r.weights[ia] = 1 - s;
  r.weights[ib] = s;
  return r;
}

PlanarClosest closest_on_triangle(const Vec2f& p, const std::array<Vec2f, 3>& c) {
  const float area = cross(c[1] - c[0], c[2] - c[0]);
  if (std::fabs(area) > 1e-12f) {
    const Vec3f w(cross(c[1] - p, c[2] - p) / area, cross(c[2] - p, c[0] - p) / area, cross(c[0] - p, c[1] - p) / area);
    if (w.minCoeff() >= 0) return {0.0f, w};
  }
  PlanarClosest best = closest_on_segment(p, c[0], c[1], 0, 1);
  for (const PlanarClosest& other : {closest_on_segment(p, c[1], c[2], 1, 2), closest_on_segment(p, c[2], c[0], 2, 0)})
    if (other.distance < best.distance) best = other;
  return best;
}

std::array<Vec2f, 3> texel_corners(const Mesh& lod, size_t t, int size) {
  std::array<Vec2f, 3> c;
  for (int k = 0; k < 3; ++k) c[k] = lod.uvs[0][lod.triangles[t][k]] * static_cast<float>(size);
  return c;
}

// The texel rectangle a triangle can own: its UV bounding box grown by the reach, clipped.
struct TexelBox {
  int x0, x1, y0, y1;
};

TexelBox reachable_texels(const std::array<Vec2f, 3>& c, int size) {
  const Vec2f lo = c[0].cwiseMin(c[1]).cwiseMin(c[2]).array() - texel_reach;
  const Vec2f hi = c[0].cwiseMax(c[1]).cwiseMax(c[2]).array() + texel_reach;
  return {std::max(0, static_cast<int>(std::floor(lo.x()))), std::min(size - 1, static_cast<int>(hi.x())),
          std::max(0, static_cast<int>(std::floor(lo.y()))), std::min(size - 1, static_cast<int>(hi.y()))};
}

// A lower bound on the distance from a point to a triangle, in texel units: the largest distance
// outside one of its edge lines. Far cheaper than closest_on_triangle, it lets step 3 skip the
// texels of a triangle's box that lie clearly beyond the reach (about half of them).
class EdgeLines {
 public:
  explicit EdgeLines(const std::array<Vec2f, 3>& c) : corners_(c) {
    const float area = cross(c[1] - c[0], c[2] - c[0]);
    float longest = 0;
    for (int k = 0; k < 3; ++k) longest = std::max(longest, (c[(k + 1) % 3] - c[k]).norm());
    // A sliver's orientation can be lost to rounding (its area below float precision of the
    // products): then no bound at all, and the exact test decides every texel.
    const bool oriented = std::fabs(area) > 1e-4f * longest * longest;
    for (int k = 0; k < 3; ++k) {
      const float length = (c[(k + 1) % 3] - c[k]).norm();
      scale_[k] = oriented && length > 0 ? (area > 0 ? -1 : 1) / length : 0;
    }
  }

  float outside_distance(const Vec2f& p) const {
    float distance = 0;
    for (int k = 0; k < 3; ++k)
      distance = std::max(distance, scale_[k] * cross(corners_[(k + 1) % 3] - corners_[k], p - corners_[k]));
    return distance;
  }

 private:
  std::array<Vec2f, 3> corners_;
  std::array<float, 3> scale_;
};

// Beyond the reach by more than texel coordinates can round to (up to 8192 texels): such a texel
// can take no owner, whatever the exact distance computes to.
constexpr float surely_out_of_reach = texel_reach + 0.01f;

// Step 3. The texture is cut into bands of rows, each band owned by one thread; every
// triangle reaching into a band offers its texels there in index order, and a texel keeps the
// nearest offer (the first one on a tie). So the owners do not depend on the thread count.
std::vector<uint32_t> assign_texel_owners(const Mesh& lod, int size) {
  constexpr int band_rows = 16;
  const int bands = (size + band_rows - 1) / band_rows;
  std::vector<std::vector<uint32_t>> band_triangles(bands);
  for (size_t t = 0; t < lod.triangles.size(); ++t) {
    const TexelBox box = reachable_texels(texel_corners(lod, t, size), size);
    if (box.x0 > box.x1 || box.y0 > box.y1) continue;
    for (int b = box.y0 / band_rows; b <= box.y1 / band_rows; ++b) band_triangles[b].push_back(uint32_t(t));
  }
  std::vector<uint32_t> owner = huge_page_vector<uint32_t>(size_t(size) * size, no_owner);
  tbb::parallel_for(0, bands, [&](int b) {
    const int band_y0 = b * band_rows, band_y1 = std::min(size, band_y0 + band_rows) - 1;
    std::vector<float> nearest(size_t(band_rows) * size, texel_reach);
    for (uint32_t t : band_triangles[b]) {
      const std::array<Vec2f, 3> c = texel_corners(lod, t, size);
      const TexelBox box = reachable_texels(c, size);
      const EdgeLines edges(c);
      for (int y = std::max(box.y0, band_y0); y <= std::min(box.y1, band_y1); ++y)
        for (int x = box.x0; x <= box.x1; ++x) {
          const Vec2f centre(x + 0.5f, y + 0.5f);
          if (edges.outside_distance(centre) > surely_out_of_reach) continue;
          const float distance = closest_on_triangle(centre, c).distance;
          float& best = nearest[size_t(y - band_y0) * size + x];
          uint32_t& slot = owner[size_t(y) * size + x];
          if (distance < best || (distance == best && slot == no_owner)) {
            best = distance;
            slot = t;
          }
        }
    }
  });
  return owner;
}

// Step 2: the Hausdorff distance estimated from the LOD's vertices and 4 interior points per
// triangle (to the original) and from up to 200k of the original's vertices (to the LOD). A
// maximum does not depend on the order the threads finish in.
double estimate_hausdorff(const Mesh& original, const SurfaceQuery& original_query, const Mesh& lod) {
  const SurfaceQuery lod_query(lod);
  const std::array<Vec3f, 5> weights = {Vec3f(1, 0, 0), Vec3f(0.6f, 0.2f, 0.2f), Vec3f(0.2f, 0.6f, 0.2f),
                                        Vec3f(0.2f, 0.2f, 0.6f), Vec3f(1, 1, 1) / 3};
  std::vector<float> lod_side(lod.triangles.size() * weights.size());
  tbb::parallel_for(size_t(0), lod.triangles.size(), [&](size_t t) {
    for (size_t k = 0; k < weights.size(); ++k) {
      const Vec3f& w = weights[k];
      const Vec3f p =
          w[0] * lod.corner_position(t, 0) + w[1] * lod.corner_position(t, 1) + w[2] * lod.corner_position(t, 2);
      lod_side[t * weights.size() + k] = original_query.closest_point(p).distance;
    }
  });
  const size_t stride = std::max<size_t>(1, original.positions.size() / 200000);
  std::vector<float> original_side((original.positions.size() + stride - 1) / stride);
  tbb::parallel_for(size_t(0), original_side.size(), [&](size_t i) {
    original_side[i] = lod_query.closest_point(original.positions[i * stride]).distance;
  });
  float worst = 0;
  for (float d : lod_side) worst = std::max(worst, d);
  for (float d : original_side) worst = std::max(worst, d);
  return worst;
}

// What the original offers at a surface point.
class OriginalSurface {
 public:
  OriginalSurface(const Mesh& original, const std::string& name, bool need_color)
      : mesh_(original),
        query_(original),
        corner_normals_(huge_page_vector<std::array<Vec3f, 3>>(original.triangles.size())) {
    // A hit then reads its three normals from one place instead of through the wedge indices.
    if (original.has_normals()) {
      tbb::parallel_for(size_t(0), original.triangles.size(), [&](size_t t) {
        for (int k = 0; k < 3; ++k) corner_normals_[t][k] = original.normals[original.triangles[t][k]];
      });
    } else {
      const std::vector<Vec3f> smooth_normals = smooth_position_normals(original);
      tbb::parallel_for(size_t(0), original.triangles.size(), [&](size_t t) {
        const Triangle positions = original.position_triangle(t);
        for (int k = 0; k < 3; ++k) corner_normals_[t][k] = smooth_normals[positions[k]];
      });
    }
    for (const Material& material : mesh_.materials)
      textures_.push_back(material.base_color_texture.empty() || !mesh_.has_uvs(0)
                              ? std::nullopt
                              : std::optional<BakedMap>(detail::decode_texture(material.base_color_texture, name)));
    const bool any_texture =
        std::any_of(textures_.begin(), textures_.end(), [](const auto& t) { return t.has_value(); });
    if (need_color && !any_texture && !mesh_.has_colors())
      throw InputError(name, "a colour map needs vertex colours or a base-colour texture on the original");
  }

  const SurfaceQuery& query() const { return query_; }

  // Starts loading the normals a later normal(s) call reads: the hits of a row jump between
  // distant parts of the original, and waiting for memory is what the choice would spend most on.
  void prefetch_normals(const SurfacePoint& s) const {
    if (s.valid()) __builtin_prefetch(&corner_normals_[s.triangle]);
  }

  Vec3f normal(const SurfacePoint& s) const {
    const std::array<Vec3f, 3>& n = corner_normals_[s.triangle];
    const float u = s.barycentric.x(), v = s.barycentric.y();
    return unit((1 - u - v) * n[0] + u * n[1] + v * n[2]);
  }

  Vec4f color(const SurfacePoint& s) const {
    const uint32_t m = mesh_.triangle_material.empty() ? 0 : mesh_.triangle_material[s.triangle];
    Vec4f c = mesh_.has_colors() ? interpolate(mesh_.colors, s) : Vec4f(1, 1, 1, 1);
    if (m < mesh_.materials.size()) {
      const Material& material = mesh_.materials[m];
      c = c.cwiseProduct(material.base_color_factor);
      if (textures_[m])
        c = c.cwiseProduct(
            detail::sample_bilinear(*textures_[m], interpolate(mesh_.uvs[0], s), material.wrap_s, material.wrap_t));
    }
    return c;
  }

 private:
  template <typename Vector>
  Vector interpolate(const std::vector<Vector>& values, const SurfacePoint& s) const {
    const Triangle& t = mesh_.triangles[s.triangle];
    const float u = s.barycentric.x(), v = s.barycentric.y();
    return (1 - u - v) * values[t[0]] + u * values[t[1]] + v * values[t[2]];
  }

  const Mesh& mesh_;
  SurfaceQuery query_;
  std::vector<std::array<Vec3f, 3>> corner_normals_;
  std::vector<std::optional<BakedMap>> textures_;  // decoded base colour per material
};

enum class Answer { ray_hit, fallback, miss };

// The LOD's values at one sample.
struct LodPoint {
  Vec3f point, normal;
  Vec3f tangent;
  float sign;
};

// An LOD triangle's corners, gathered once for all the samples of a run of texels it owns.
class LodTriangle {
 public:
  LodTriangle(const Mesh& lod, size_t t, int size, bool with_tangent) : uv_(texel_corners(lod, t, size)) {
    const Vec2f e1 = uv_[1] - uv_[0], e2 = uv_[2] - uv_[0];
    const float area = e1.x() * e2.y() - e1.y() * e2.x();
    inverse_area_ = std::fabs(area) > 1e-12f ? 1 / area : 0;
    for (int k = 0; k < 3; ++k) {
      const uint32_t wedge = lod.triangles[t][k];
      position_[k] = lod.positions[lod.wedge_position[wedge]];
      normal_[k] = lod.normals[wedge];
      tangent_[k] = with_tangent ? lod.tangents[wedge] : Vec4f::Zero();
    }
  }

  // The barycentric weights of a texel-space point, clamped onto the triangle.
  Vec3f weights(const Vec2f& p) const {
    const Vec2f d = p - uv_[0], e1 = uv_[1] - uv_[0], e2 = uv_[2] - uv_[0];
    Vec3f w;
    w[1] = (d.x() * e2.y() - d.y() * e2.x()) * inverse_area_;
    w[2] = (e1.x() * d.y() - e1.y() * d.x()) * inverse_area_;
    w[0] = 1 - w[1] - w[2];
    if (inverse_area_ == 0 || w.minCoeff() < 0) w = closest_on_triangle(p, uv_).weights;
    return w;
  }

  // The LOD's values at barycentric weights w.
  LodPoint at(const Vec3f& w) const {
    LodPoint s;
    s.point = w[0] * position_[0] + w[1] * position_[1] + w[2] * position_[2];
    s.normal = unit(w[0] * normal_[0] + w[1] * normal_[1] + w[2] * normal_[2]);
    const Vec4f tangent = w[0] * tangent_[0] + w[1] * tangent_[1] + w[2] * tangent_[2];
    s.tangent = tangent.head<3>();
    s.sign = tangent.w();
    return s;
  }

 private:
  std::array<Vec2f, 3> uv_;
  float inverse_area_;
  std::array<Vec3f, 3> position_, normal_;
  std::array<Vec4f, 3> tangent_;
};

struct Correspondence {
  SurfacePoint point;
  Vec3f normal;  // the original's there; the LOD's own for a miss
  Answer answer;
};

// Step 4's choice for one sample, given the first hits of its rays along +-normal (traced in
// packets beforehand, each as far as the reach): the nearer hit whose original normal faces the
// same way as the LOD's, else the exact closest point (a miss when even that is beyond twice
// the reach). The inward hit wins a tie.
Correspondence choose_correspondence(const OriginalSurface& original, const LodPoint& s, const SurfacePoint& outward,
                                     const SurfacePoint& inward, float reach, float min_hit_cos) {
  const bool outward_first = outward.distance < inward.distance;
  for (const SurfacePoint* hit : {outward_first ? &outward : &inward, outward_first ? &inward : &outward}) {
    if (!hit->valid()) break;  // invalid hits are infinitely far: nothing beyond
    const Vec3f normal = original.normal(*hit);
    if (normal.dot(s.normal) >= min_hit_cos) return {*hit, normal, Answer::ray_hit};
  }
  // Most fallbacks lie far nearer than twice the reach, and a small radius culls most of the
  // tree: search near first, then the whole radius.
  for (const float radius : {0.125f * reach, 2 * reach}) {
    const SurfacePoint closest = original.query().closest_point(s.point, radius);
    if (closest.valid()) return {closest, original.normal(closest), Answer::fallback};
  }
  // A miss looks again without a radius, for the colour.
  return {original.query().closest_point(s.point), s.normal, Answer::miss};
}

// A world normal in the LOD's per-sample tangent frame (t, b = sign * cross(n, t), n), as a
// glTF renderer decodes it: world = normalize(x t + y b + z n); x is solved exactly (Cramer).
Vec3f to_tangent_space(const LodPoint& s, const Vec3f& world) {
  const Vec3f t = unit(s.tangent);
  const Vec3f b = (s.sign < 0 ? -1.0f : 1.0f) * s.normal.cross(t);
  const Vec3f bn = b.cross(s.normal), nt = s.normal.cross(t), tb = t.cross(b);
  const float determinant = t.dot(bn);
  if (!t.allFinite() || std::fabs(determinant) < 1e-6f) return Vec3f(0, 0, 1);
  return unit(Vec3f(world.dot(bn), world.dot(nt), world.dot(tb)) / determinant);
}

// Charts: triangles joined through corners with the same position and the same UV (union-find
// with the smaller root kept, so the labels do not depend on any order but the triangles').
std::vector<int32_t> triangle_charts(const Mesh& lod) {
  std::vector<int32_t> parent(lod.triangles.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto root = [&](int32_t t) {
    while (parent[t] != t) t = parent[t] = parent[parent[t]];
    return t;
  };
  std::map<std::tuple<uint32_t, float, float>, int32_t> first_triangle;
  for (size_t t = 0; t < lod.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const uint32_t wedge = lod.triangles[t][k];
      const Vec2f& uv = lod.uvs[0][wedge];
      const auto [it, inserted] =
          first_triangle.emplace(std::make_tuple(lod.wedge_position[wedge], uv.x(), uv.y()), int32_t(t));
      if (inserted) continue;
      const int32_t a = root(it->second), b = root(int32_t(t));
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  for (size_t t = 0; t < parent.size(); ++t) parent[t] = root(int32_t(t));
  return parent;
}

void renormalize_normals(BakedMap& map) {
  tbb::parallel_for(size_t(0), size_t(map.width) * map.height, [&](size_t i) {
    float* p = &map.texels[i * 3];
    Vec3f n = 2 * Vec3f(p[0], p[1], p[2]).array() - 1;
    n = n.squaredNorm() > 0 ? n.normalized() : Vec3f(0, 0, 1);
    for (int k = 0; k < 3; ++k) p[k] = 0.5f * n[k] + 0.5f;
  });
}

// The samples of one band of texel rows in step 4, reused by each thread from band to band:
// the rays of all samples go to Embree together, outward ones first, then inward ones.
struct BandSamples {
  std::vector<size_t> texels;           // per texel with samples: its index
  std::vector<uint32_t> sample_points;  // per sample: its entry in points
  std::vector<LodPoint> points;         // distinct sample points
  std::vector<Ray> rays;
  std::vector<SurfacePoint> hits;
  std::vector<Correspondence> matches;  // per point
  std::vector<Vec3f> map_normals;       // per point: the normal as the normal map stores it
};

struct TexelCounts {
  size_t samples = 0, ray_hits = 0, fallbacks = 0, misses = 0, covered = 0;
};

}  // namespace

BakeResult bake(const Mesh& original, const Mesh& lod, const BakeOptions& options, const std::string& original_name,
                const std::string& lod_name) {
  const auto start = std::chrono::steady_clock::now();
  check_options(options);
  validate(lod, lod_name);
  validate(original, original_name);
  if (!lod.has_uvs(0)) throw InputError(lod_name, "the LOD has no texture coordinates to bake into");
  if (!lod.has_normals()) throw InputError(lod_name, "the LOD has no normals");
  const bool tangent_space = options.bake_normal && options.normal_space == NormalSpace::tangent;
  if (tangent_space && lod.tangents.size() != lod.wedge_count())
    throw InputError(lod_name, "tangent-space normals need the LOD's tangents");

  // Step 1.
  const OriginalSurface surface(original, original_name, options.bake_color);

  // Step 2.
  BakeResult result;
  const float diagonal = bounding_box(original).diagonal();
  double reach = options.max_distance;
  if (reach <= 0) reach = std::max(2.0 * estimate_hausdorff(original, surface.query(), lod), 1e-3 * diagonal);
  result.stats.max_distance = reach;
  result.stats.displacement_scale = reach;

  const auto sampling_start = std::chrono::steady_clock::now();
  result.stats.setup_seconds = std::chrono::duration<double>(sampling_start - start).count();

  // Step 3.
  const int size = options.size;
  const std::vector<uint32_t> owner = assign_texel_owners(lod, size);

  // Step 4.
  const size_t texels = size_t(size) * size;
  BakedMap normal_map{"normal", size, size, 3, {}}, color_map{"color", size, size, 4, {}},
      displacement_map{"displacement", size, size, 1, {}};
  if (options.bake_normal) normal_map.texels = huge_page_vector(texels * 3, 0.5f);
  if (options.bake_color) color_map.texels = huge_page_vector(texels * 4, 0.0f);
  if (options.bake_displacement) displacement_map.texels = huge_page_vector(texels, 0.5f);
  std::vector<uint8_t> covered = huge_page_vector<uint8_t>(texels, 0);
  const int n = options.supersample;
  // Where a texel's samples lie along each axis (texels from its corner) and what each of the
  // N x N weighs; the same for every texel.
  const bool tent = options.filter == SampleFilter::tent;
  std::array<float, 8> sample_offset, axis_weight;
  for (int s = 0; s < n; ++s) {
    const float stratum = (s + 0.5f) / n;  // in (0, 1)
    sample_offset[s] = tent ? 2 * stratum - 0.5f : stratum;
    axis_weight[s] = tent ? 1 - std::fabs(2 * stratum - 1) : 1;
  }
  std::array<float, 64> sample_weight;
  float weight_sum = 0;  // n * n for the box filter
  for (int q = 0; q < n * n; ++q) {
    sample_weight[q] = axis_weight[q % n] * axis_weight[q / n];
    weight_sum += sample_weight[q];
  }
  // The texels go column by column through bands of rows, so that Embree's packets of 16 rays
  // start from blocks of about 4 x 4 samples: a compact packet shares more of its traversal
  // than a row of 16 samples (the band of two rows at 2 x 2 samples took 5% off the bake).
  const int band_rows = std::max(1, 4 / n);
  const int bands = (size + band_rows - 1) / band_rows;
  std::vector<TexelCounts> band_counts(bands);
  const float min_hit_cos = static_cast<float>(std::cos(options.max_hit_angle_degrees * M_PI / 180.0));
  const float reach_f = static_cast<float>(reach);
  tbb::enumerable_thread_specific<BandSamples> band_samples;
  tbb::parallel_for(0, bands, [&](int b) {
    TexelCounts& counts = band_counts[b];
    BandSamples& band = band_samples.local();
    band.texels.clear();
    band.sample_points.clear();
    band.points.clear();
    std::optional<LodTriangle> triangle;
    uint32_t triangle_index = no_owner;
    std::array<Vec3f, 64> weights;  // of the texel's samples
    const int band_y0 = b * band_rows, band_y1 = std::min(size, band_y0 + band_rows);
    for (int x = 0; x < size; ++x)
      for (int y = band_y0; y < band_y1; ++y) {
        const size_t i = size_t(y) * size + x;
        const uint32_t t = owner[i];
        if (t == no_owner) continue;
        if (t != triangle_index) triangle.emplace(lod, triangle_index = t, size, tangent_space);
        band.texels.push_back(i);
        const size_t first_sample = band.sample_points.size();
        for (int sy = 0; sy < n; ++sy)
          for (int sx = 0; sx < n; ++sx) {
            // Samples beyond an edge are clamped onto it; beyond an edge along a texel axis (the
            // legs of the per-triangle atlas), two neighbours land on one point: it is searched once.
            const int k = sy * n + sx;
            weights[k] = triangle->weights(Vec2f(x + sample_offset[sx], y + sample_offset[sy]));
            auto same = [&](int other) { return (weights[k] - weights[other]).cwiseAbs().maxCoeff() < 1e-6f; };
            if (sx > 0 && same(k - 1)) {
              band.sample_points.push_back(band.sample_points[first_sample + k - 1]);
            } else if (sy > 0 && same(k - n)) {
              band.sample_points.push_back(band.sample_points[first_sample + k - n]);
            } else {
              band.sample_points.push_back(static_cast<uint32_t>(band.points.size()));
              band.points.push_back(triangle->at(weights[k]));
            }
          }
      }
    const size_t count = band.points.size();
    band.rays.resize(2 * count);
    band.hits.resize(2 * count);
    for (size_t k = 0; k < count; ++k) {
      const LodPoint& s = band.points[k];
      band.rays[k] = {s.point, s.normal, 0, reach_f};
      band.rays[count + k] = {s.point, -s.normal, 0, reach_f};
    }
    surface.query().raycast(band.rays.data(), band.rays.size(), band.hits.data());

    band.matches.resize(count);
    for (size_t k = 0; k < count; ++k) {
      constexpr size_t lookahead = 8;  // points
      if (k + lookahead < count) {
        surface.prefetch_normals(band.hits[k + lookahead]);
        surface.prefetch_normals(band.hits[count + k + lookahead]);
      }
      band.matches[k] =
          choose_correspondence(surface, band.points[k], band.hits[k], band.hits[count + k], reach_f, min_hit_cos);
    }
    // Once per point rather than per sample: the tangent frame is the costliest step after the
    // rays, and the samples clamped onto a leg share points.
    if (options.bake_normal) {
      band.map_normals.resize(count);
      for (size_t k = 0; k < count; ++k)
        band.map_normals[k] =
            tangent_space ? to_tangent_space(band.points[k], band.matches[k].normal) : band.matches[k].normal;
    }

    const int per_texel = n * n;
    for (size_t j = 0; j < band.texels.size(); ++j) {
      const size_t i = band.texels[j];
      Vec3f normal_sum = Vec3f::Zero();
      Vec4f color_sum = Vec4f::Zero();
      float displacement_sum = 0;
      for (int q = 0; q < per_texel; ++q) {
        const size_t k = j * per_texel + q;
        const float weight = sample_weight[q];
        const LodPoint& s = band.points[band.sample_points[k]];
        const Correspondence& match = band.matches[band.sample_points[k]];
        counts.ray_hits += match.answer == Answer::ray_hit;
        counts.fallbacks += match.answer == Answer::fallback;
        counts.misses += match.answer == Answer::miss;
        if (options.bake_normal) normal_sum += weight * band.map_normals[band.sample_points[k]];
        if (options.bake_color && match.point.valid()) color_sum += weight * surface.color(match.point);
        if (options.bake_displacement && match.answer != Answer::miss)
          displacement_sum += weight * (match.point.point - s.point).dot(s.normal);
      }
      counts.samples += per_texel;
      counts.covered += 1;
      covered[i] = 1;
      if (options.bake_normal) {
        const Vec3f encoded = 0.5f * unit(normal_sum).array() + 0.5f;
        std::copy(encoded.data(), encoded.data() + 3, &normal_map.texels[i * 3]);
      }
      if (options.bake_color) {
        const Vec4f average = color_sum / weight_sum;
        std::copy(average.data(), average.data() + 4, &color_map.texels[i * 4]);
      }
      if (options.bake_displacement)
        displacement_map.texels[i] = std::clamp(0.5f + 0.5f * displacement_sum / weight_sum / reach_f, 0.0f, 1.0f);
    }
  });

  // Step 5.
  result.stats.sampling_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - sampling_start).count();
  TexelCharts& charts = result.texel_charts;
  charts.width = charts.height = size;
  charts.chart = huge_page_vector(texels, TexelCharts::mixed_chart);
  {
    const std::vector<int32_t> chart_of = triangle_charts(lod);
    for (size_t i = 0; i < texels; ++i)
      if (covered[i]) charts.chart[i] = chart_of[owner[i] & 0xffffffffu];
  }
  charts.covered = covered;
  std::vector<BakedMap*> maps;
  for (BakedMap* map : {&normal_map, &color_map, &displacement_map})
    if (!map->texels.empty()) maps.push_back(map);
  std::vector<uint8_t> filled = covered;
  dilate_charts(maps, charts, filled, gutter_dilation_texels);
  for (BakedMap* map : maps) {
    fill_gutters(*map, filled);
    if (map == &normal_map) renormalize_normals(*map);
    result.maps.push_back(std::move(*map));
  }
  for (const TexelCounts& c : band_counts) {
    result.stats.samples += c.samples;
    result.stats.ray_hits += c.ray_hits;
    result.stats.fallbacks += c.fallbacks;
    result.stats.misses += c.misses;
    result.stats.covered_texels += c.covered;
  }
  result.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace meshlod
