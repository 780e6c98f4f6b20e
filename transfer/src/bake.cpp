// The baker (Cignoni, Montani, Rocchini, Scopigno 1998), in the order it runs:
//  1. the original's attribute sources: normals (smooth ones when it has none), decoded
//     base-colour textures, vertex colours; one Embree scene over it;
//  2. the ray reach: twice the Hausdorff distance between the surfaces, estimated Metro-style
//     from samples of both;
//  3. texel ownership: every texel whose centre lies within sqrt(2) texels of an LOD
//     triangle in UV space belongs to the nearest such triangle (inside beats near);
//  4. per owned texel, N x N stratified samples clamped onto the owner triangle: the LOD
//     point and normal, the corresponding original point (the nearest trusted ray hit along
//     +-normal, else the exact closest point), the original's attributes there; box filter;
//  5. gutters: every chart grown into the texels around it (a dilation), push-pull for the
//     rest, so that mip levels average only a chart's own values; normals renormalized.
// Every texel is computed on its own from the same inputs, so the maps do not depend on the
// thread count; ownership is an order-independent minimum.
#include "images.h"

#include "meshlod/closest_point.h"

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#include <Eigen/LU>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <optional>
#include <tuple>

namespace meshlod {

namespace {

// Texel centres this close to a triangle (in texels) are baked for it: a bilinear lookup at
// any point of the triangle then reads only texels baked for that triangle.
constexpr float texel_reach = 1.41422f;
constexpr uint64_t no_owner = UINT64_MAX;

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
  auto cross = [](const Vec2f& u, const Vec2f& v) { return u.x() * v.y() - u.y() * v.x(); };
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

// Step 3. Each texel keeps the smallest (distance, triangle) key; a minimum does not depend on
// the order in which the threads offer their candidates.
std::vector<uint64_t> assign_texel_owners(const Mesh& lod, int size) {
  std::vector<std::atomic<uint64_t>> owner(size_t(size) * size);
  for (auto& o : owner) o.store(no_owner, std::memory_order_relaxed);
  tbb::parallel_for(size_t(0), lod.triangles.size(), [&](size_t t) {
    const std::array<Vec2f, 3> c = texel_corners(lod, t, size);
    const Vec2f lo = c[0].cwiseMin(c[1]).cwiseMin(c[2]).array() - texel_reach;
    const Vec2f hi = c[0].cwiseMax(c[1]).cwiseMax(c[2]).array() + texel_reach;
    const int x0 = std::max(0, static_cast<int>(std::floor(lo.x()))), x1 = std::min(size - 1, static_cast<int>(hi.x()));
    const int y0 = std::max(0, static_cast<int>(std::floor(lo.y()))), y1 = std::min(size - 1, static_cast<int>(hi.y()));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const float distance = closest_on_triangle(Vec2f(x + 0.5f, y + 0.5f), c).distance;
        if (distance > texel_reach) continue;
        uint32_t bits;
        std::memcpy(&bits, &distance, sizeof bits);  // non-negative floats order like their bits
        const uint64_t key = (uint64_t(bits) << 32) | t;
        std::atomic<uint64_t>& slot = owner[size_t(y) * size + x];
        uint64_t current = slot.load(std::memory_order_relaxed);
        while (key < current && !slot.compare_exchange_weak(current, key, std::memory_order_relaxed)) {
        }
      }
  });
  std::vector<uint64_t> result(owner.size());
  for (size_t i = 0; i < owner.size(); ++i) result[i] = owner[i].load(std::memory_order_relaxed);
  return result;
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
  OriginalSurface(const Mesh& original, const std::string& name, bool need_color) : mesh_(original), query_(mesh_) {
    if (!mesh_.has_normals()) compute_smooth_normals(mesh_);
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

  Vec3f normal(const SurfacePoint& s) const { return interpolate(mesh_.normals, s).normalized(); }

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

  Mesh mesh_;
  SurfaceQuery query_;
  std::vector<std::optional<BakedMap>> textures_;  // decoded base colour per material
};

enum class Answer { ray_hit, fallback, miss };

struct Correspondence {
  SurfacePoint point;
  Answer answer;
};

// Step 4's search: the nearer of the two rays along +-normal whose hit faces the same way as
// the LOD, else the exact closest point (a miss when even that is beyond twice the reach).
Correspondence find_correspondence(const OriginalSurface& original, const Vec3f& p, const Vec3f& n, float reach,
                                   float min_hit_cos) {
  // Each direction's first hit is a candidate, the nearer one first. The inward ray is cast
  // only as far as the outward hit, and again beyond it only if the outward hit is rejected.
  auto trusted = [&](const SurfacePoint& hit) { return hit.valid() && original.normal(hit).dot(n) >= min_hit_cos; };
  const SurfacePoint outward = original.query().raycast(p, n, 0, reach);
  const float inward_limit = outward.valid() ? outward.distance : reach;
  const SurfacePoint inward = original.query().raycast(p, -n, 0, inward_limit);
  if (trusted(inward)) return {inward, Answer::ray_hit};
  if (trusted(outward)) return {outward, Answer::ray_hit};
  if (!inward.valid() && outward.valid()) {
    const SurfacePoint far_inward = original.query().raycast(p, -n, inward_limit, reach);
    if (trusted(far_inward)) return {far_inward, Answer::ray_hit};
  }
  const SurfacePoint closest = original.query().closest_point(p);
  return {closest, closest.valid() && closest.distance <= 2 * reach ? Answer::fallback : Answer::miss};
}

// The LOD's values at one sample.
struct LodPoint {
  Vec3f point, normal;
  Vec3f tangent;
  float sign;
};

LodPoint lod_point(const Mesh& lod, size_t t, const Vec3f& w, bool with_tangent) {
  LodPoint s{Vec3f::Zero(), Vec3f::Zero(), Vec3f::Zero(), 0};
  for (int k = 0; k < 3; ++k) {
    const uint32_t wedge = lod.triangles[t][k];
    s.point += w[k] * lod.positions[lod.wedge_position[wedge]];
    s.normal += w[k] * lod.normals[wedge];
    if (with_tangent) {
      s.tangent += w[k] * lod.tangents[wedge].head<3>();
      s.sign += w[k] * lod.tangents[wedge].w();
    }
  }
  s.normal.normalize();
  return s;
}

// A world normal in the LOD's per-sample tangent frame (t, b = sign * cross(n, t), n), as a
// glTF renderer decodes it: world = normalize(x t + y b + z n); x is solved exactly.
Vec3f to_tangent_space(const LodPoint& s, const Vec3f& world) {
  const Vec3f t = s.tangent.normalized();
  const Vec3f b = (s.sign < 0 ? -1.0f : 1.0f) * s.normal.cross(t);
  Eigen::Matrix3f frame;
  frame << t, b, s.normal;
  if (!t.allFinite() || std::fabs(frame.determinant()) < 1e-6f) return Vec3f(0, 0, 1);
  return (frame.inverse() * world).normalized();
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
  const std::vector<uint64_t> owner = assign_texel_owners(lod, size);

  // Step 4.
  const size_t texels = size_t(size) * size;
  BakedMap normal_map{"normal", size, size, 3, {}}, color_map{"color", size, size, 4, {}},
      displacement_map{"displacement", size, size, 1, {}};
  if (options.bake_normal) normal_map.texels.assign(texels * 3, 0.5f);
  if (options.bake_color) color_map.texels.assign(texels * 4, 0.0f);
  if (options.bake_displacement) displacement_map.texels.assign(texels, 0.5f);
  std::vector<uint8_t> covered(texels, 0);
  std::vector<TexelCounts> row_counts(size);
  const int n = options.supersample;
  const float min_hit_cos = static_cast<float>(std::cos(options.max_hit_angle_degrees * M_PI / 180.0));
  const float reach_f = static_cast<float>(reach);
  tbb::parallel_for(0, size, [&](int y) {
    TexelCounts& counts = row_counts[y];
    for (int x = 0; x < size; ++x) {
      const size_t i = size_t(y) * size + x;
      if (owner[i] == no_owner) continue;
      const size_t t = owner[i] & 0xffffffffu;
      const std::array<Vec2f, 3> corners = texel_corners(lod, t, size);
      Vec3f normal_sum = Vec3f::Zero();
      Vec4f color_sum = Vec4f::Zero();
      float displacement_sum = 0;
      for (int sy = 0; sy < n; ++sy)
        for (int sx = 0; sx < n; ++sx) {
          const Vec2f at(x + (sx + 0.5f) / n, y + (sy + 0.5f) / n);
          const LodPoint s = lod_point(lod, t, closest_on_triangle(at, corners).weights, tangent_space);
          const Correspondence match = find_correspondence(surface, s.point, s.normal, reach_f, min_hit_cos);
          const bool trusted = match.answer != Answer::miss;
          counts.ray_hits += match.answer == Answer::ray_hit;
          counts.fallbacks += match.answer == Answer::fallback;
          counts.misses += match.answer == Answer::miss;
          if (options.bake_normal) {
            const Vec3f world = trusted ? surface.normal(match.point) : s.normal;
            normal_sum += tangent_space ? to_tangent_space(s, world) : world;
          }
          if (options.bake_color && match.point.valid()) color_sum += surface.color(match.point);
          if (options.bake_displacement && trusted) displacement_sum += (match.point.point - s.point).dot(s.normal);
        }
      const float samples = static_cast<float>(n * n);
      counts.samples += n * n;
      counts.covered += 1;
      covered[i] = 1;
      if (options.bake_normal) {
        const Vec3f encoded = 0.5f * normal_sum.normalized().array() + 0.5f;
        std::copy(encoded.data(), encoded.data() + 3, &normal_map.texels[i * 3]);
      }
      if (options.bake_color) {
        const Vec4f average = color_sum / samples;
        std::copy(average.data(), average.data() + 4, &color_map.texels[i * 4]);
      }
      if (options.bake_displacement)
        displacement_map.texels[i] = std::clamp(0.5f + 0.5f * displacement_sum / samples / reach_f, 0.0f, 1.0f);
    }
  });

  // Step 5.
  result.stats.sampling_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - sampling_start).count();
  TexelCharts& charts = result.texel_charts;
  charts.width = charts.height = size;
  charts.chart.assign(texels, TexelCharts::mixed_chart);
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
  for (const TexelCounts& c : row_counts) {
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
