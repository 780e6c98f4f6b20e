// Embree 3 behind one RAII wrapper (see closest_point.h). Closest points follow Embree's
// point-query pattern: the BVH visits candidate triangles, the callback computes the exact
// closest point (in double precision, since scans may sit far from the origin) and shrinks
// the query radius so that farther subtrees are culled.
#include "meshlod/closest_point.h"

#include "meshlod/huge_pages.h"

#include <embree3/rtcore.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <mutex>

namespace meshlod {

namespace {

using Vec3d = Eigen::Vector3d;

void record_error(void* user, RTCError, const char* message) {
  auto* last = static_cast<std::string*>(user);
  *last = message ? message : "unknown Embree error";
}

// Closest point to p on segment ab, as the parameter t in [0, 1].
double closest_on_segment(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
  const Vec3d ab = b - a;
  const double length2 = ab.squaredNorm();
  return length2 > 0 ? std::clamp((p - a).dot(ab) / length2, 0.0, 1.0) : 0.0;
}

}  // namespace

// Ericson, Real-Time Collision Detection, 5.1.5.
Eigen::Vector2d closest_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {0, 0};
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return {d1 / (d1 - d3), 0};
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return {0, d2 / (d2 - d6)};
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {1 - w, w};
  }
  const double denominator = va + vb + vc;
  if (denominator > 0 && std::isfinite(denominator)) return {vb / denominator, vc / denominator};
  // Degenerate: the best of the three edges.
  const double tab = closest_on_segment(p, a, b), tac = closest_on_segment(p, a, c), tbc = closest_on_segment(p, b, c);
  const Eigen::Vector2d candidates[3] = {{tab, 0}, {0, tac}, {1 - tbc, tbc}};
  Eigen::Vector2d best = candidates[0];
  double best_distance = INFINITY;
  for (const Eigen::Vector2d& bc : candidates) {
    const double d = (a + bc[0] * ab + bc[1] * ac - p).squaredNorm();
    if (d < best_distance) {
      best_distance = d;
      best = bc;
    }
  }
  return best;
}

namespace {
// Each scene costs about 0.7 MB of Embree's blocks: chunks of 2^16 or 2^15 triangles had put
// the bunny (69k) in two or three, and the peak of the fit (then a tree of the whole input)
// up by 20 B per vertex.
constexpr uint32_t kChunkTriangles = 1u << 17;
}  // namespace

struct SurfaceQuery::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::string last_error;
  // The corners (padded for Embree's SIMD loads) and position triangles the scene reads, and
  // the closest-point math too, in double (exactly the floats it was given).
  std::vector<float> vertex_copy;
  std::vector<uint32_t> index_copy;
  const float* vertices = nullptr;
  const uint32_t* indices = nullptr;  // three position indices per triangle
  // The compact layout of a large mesh: one scene per chunk of kChunkTriangles triangles,
  // each an instance in `scene`, so that Embree's build holds its 32 B per triangle of
  // references for one chunk at a time. On the dragon (871k triangles, 7 chunks) the build
  // then peaks at what the tree holds, 103 B per vertex, where one scene peaked at 152; the
  // queries take as long. Hits through instance k name triangle first_triangle[k] + its index there.
  std::vector<RTCScene> chunks;
  std::vector<uint32_t> first_triangle{0};

  void check(const char* step) {
    if (rtcGetDeviceError(device) != RTC_ERROR_NONE || !last_error.empty())
      throw std::runtime_error(fmt::format("Embree {}: {}", step, last_error.empty() ? "failed" : last_error));
  }
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    for (RTCScene chunk : chunks) rtcReleaseScene(chunk);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {

// The triangle a hit through `instance` (or none) names.
uint32_t triangle_of(const std::vector<uint32_t>& first_triangle, uint32_t instance, uint32_t primitive) {
  return instance == RTC_INVALID_GEOMETRY_ID ? primitive : first_triangle[instance] + primitive;
}

struct PointQueryState {
  const float* vertices;
  const uint32_t* indices;
  const std::vector<uint32_t>* first_triangle;
  Vec3d query;
  SurfacePoint* result;
  double best_distance2;
};

bool point_query_callback(RTCPointQueryFunctionArguments* args) {
  auto* state = static_cast<PointQueryState*>(args->userPtr);
  const uint32_t triangle = triangle_of(*state->first_triangle, args->context->instID[0], args->primID);
  const uint32_t* t = state->indices + 3 * size_t(triangle);
  auto corner = [&](int k) {
    const float* v = state->vertices + 3 * size_t(t[k]);
    return Vec3d(v[0], v[1], v[2]);
  };
  const Vec3d a = corner(0), b = corner(1), c = corner(2);
  const Eigen::Vector2d bc = closest_on_triangle(state->query, a, b, c);
  const Vec3d point = a + bc[0] * (b - a) + bc[1] * (c - a);
  const double d2 = (point - state->query).squaredNorm();
  if (d2 >= state->best_distance2) return false;
  state->best_distance2 = d2;
  const double d = std::sqrt(d2);
  // Embree culls the tree's boxes with this radius in single precision: rounded up, and by a
  // margin over its rounding, it never culls a box that holds a nearer triangle, so that the
  // search finds the nearest one whatever the radius it started with (NearbyQueries, the
  // fit's bounded searches).
  args->query->radius = std::nextafter(static_cast<float>(d * (1 + 1e-6)), INFINITY);
  SurfacePoint& r = *state->result;
  r.point = point.cast<float>();
  r.triangle = triangle;
  r.barycentric = bc.cast<float>();
  r.distance = static_cast<float>(d);
  return true;
}

}  // namespace

SurfaceQuery::SurfaceQuery(const Mesh& mesh, Layout layout, Build build) : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.device = rtcNewDevice(nullptr);
  if (!s.device) throw std::runtime_error("Embree: cannot create a device");
  rtcSetDeviceErrorFunction(s.device, record_error, &s.last_error);

  reserve_on_huge_pages(s.vertex_copy, 3 * mesh.positions.size() + 1);
  s.vertex_copy.resize(3 * mesh.positions.size() + 1);  // one float more: the padding
  for (size_t v = 0; v < mesh.positions.size(); ++v)
    for (int k = 0; k < 3; ++k) s.vertex_copy[3 * v + k] = mesh.positions[v][k];
  s.vertices = s.vertex_copy.data();
  // The compact tree reads a mesh's own triangles where they index its positions (its wedges
  // are its positions: a scan without attributes), saving 12 B per triangle.
  bool wedges_are_positions =
      layout == Layout::compact && !mesh.triangles.empty() && mesh.wedge_position.size() == mesh.positions.size();
  for (size_t w = 0; w < mesh.wedge_position.size() && wedges_are_positions; ++w)
    wedges_are_positions = mesh.wedge_position[w] == w;
  if (wedges_are_positions) {
    static_assert(sizeof(Triangle) == 3 * sizeof(uint32_t));
    s.indices = reinterpret_cast<const uint32_t*>(mesh.triangles.data());
  } else {
    reserve_on_huge_pages(s.index_copy, 3 * mesh.triangles.size());
    s.index_copy.resize(3 * mesh.triangles.size());
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
      const Triangle t = mesh.position_triangle(f);
      for (int k = 0; k < 3; ++k) s.index_copy[3 * f + k] = t[k];
    }
    s.indices = s.index_copy.data();
  }

  // A scene of the triangles [first, first + count).
  auto triangle_scene = [&](uint32_t first, uint32_t count) {
    RTCScene scene = rtcNewScene(s.device);
    rtcSetSceneFlags(
        scene, layout == Layout::compact ? RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_COMPACT : RTC_SCENE_FLAG_ROBUST);
    const RTCBuildQuality quality = build == Build::quick ? RTC_BUILD_QUALITY_LOW : RTC_BUILD_QUALITY_HIGH;
    rtcSetSceneBuildQuality(scene, quality);
    RTCGeometry geometry = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, s.vertices, 0, 3 * sizeof(float),
                               mesh.positions.size());
    rtcSetSharedGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, s.indices,
                               3 * sizeof(uint32_t) * size_t(first), 3 * sizeof(uint32_t), count);
    rtcSetGeometryBuildQuality(geometry, quality);  // which decides the triangles' build, not the scene's
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(scene, geometry);
    rtcReleaseGeometry(geometry);
    rtcCommitScene(scene);
    return scene;
  };
  const uint32_t triangles = static_cast<uint32_t>(mesh.triangles.size());
  if (layout == Layout::fast || triangles <= kChunkTriangles) {
    s.scene = triangle_scene(0, triangles);
  } else {
    s.scene = rtcNewScene(s.device);
    rtcSetSceneFlags(s.scene, RTC_SCENE_FLAG_ROBUST);
    const float identity[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};  // 3x4, column major
    s.first_triangle.clear();
    for (uint32_t first = 0; first < triangles; first += kChunkTriangles) {
      s.first_triangle.push_back(first);
      s.chunks.push_back(triangle_scene(first, std::min(kChunkTriangles, triangles - first)));
      s.check("scene build");
      RTCGeometry instance = rtcNewGeometry(s.device, RTC_GEOMETRY_TYPE_INSTANCE);
      rtcSetGeometryInstancedScene(instance, s.chunks.back());
      rtcSetGeometryTransform(instance, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity);
      rtcCommitGeometry(instance);
      rtcAttachGeometryByID(s.scene, instance, static_cast<unsigned>(s.chunks.size() - 1));
      rtcReleaseGeometry(instance);
    }
    rtcCommitScene(s.scene);
  }
  s.check("scene build");
}

SurfaceQuery::~SurfaceQuery() = default;

SurfacePoint SurfaceQuery::closest_point(const Vec3f& query, float max_distance) const {
  SurfacePoint result;
  PointQueryState state{impl_->vertices,
                        impl_->indices,
                        &impl_->first_triangle,
                        query.cast<double>(),
                        &result,
                        std::isfinite(max_distance) ? double(max_distance) * max_distance : INFINITY};
  RTCPointQuery point_query;
  point_query.x = query.x();
  point_query.y = query.y();
  point_query.z = query.z();
  point_query.time = 0;
  point_query.radius = max_distance;
  RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(impl_->scene, &point_query, &context, point_query_callback, &state);
  return result;
}

SurfacePoint SurfaceQuery::closest_point_from_bound(const Vec3f& query, float bound) const {
  const SurfacePoint within = closest_point(query, bound);
  return within.valid() || !std::isfinite(bound) ? within : closest_point(query);
}

SurfacePoint SurfaceQuery::raycast(const Vec3f& origin, const Vec3f& direction, float t_min, float t_max) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit hit;
  hit.ray.org_x = origin.x();
  hit.ray.org_y = origin.y();
  hit.ray.org_z = origin.z();
  hit.ray.dir_x = direction.x();
  hit.ray.dir_y = direction.y();
  hit.ray.dir_z = direction.z();
  hit.ray.tnear = t_min;
  hit.ray.tfar = t_max;
  hit.ray.time = 0;
  hit.ray.mask = ~0u;
  hit.ray.id = 0;
  hit.ray.flags = 0;
  hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  hit.hit.primID = RTC_INVALID_GEOMETRY_ID;
  hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &context, &hit);
  SurfacePoint result;
  if (hit.hit.geomID == RTC_INVALID_GEOMETRY_ID) return result;
  result.triangle = triangle_of(impl_->first_triangle, hit.hit.instID[0], hit.hit.primID);
  result.barycentric = Vec2f(hit.hit.u, hit.hit.v);
  result.distance = hit.ray.tfar * direction.norm();
  result.point = origin + hit.ray.tfar * direction;
  return result;
}

void SurfaceQuery::raycast(const Ray* rays, size_t count, SurfacePoint* hits) const {
  constexpr size_t width = 16;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (size_t first = 0; first < count; first += width) {
    const size_t n = std::min(width, count - first);
    alignas(64) int valid[width];
    alignas(64) RTCRayHit16 packet;
    for (size_t i = 0; i < width; ++i) {
      valid[i] = i < n ? -1 : 0;
      const Ray& r = rays[first + std::min(i, n - 1)];
      packet.ray.org_x[i] = r.origin.x();
      packet.ray.org_y[i] = r.origin.y();
      packet.ray.org_z[i] = r.origin.z();
      packet.ray.dir_x[i] = r.direction.x();
      packet.ray.dir_y[i] = r.direction.y();
      packet.ray.dir_z[i] = r.direction.z();
      packet.ray.tnear[i] = r.t_min;
      packet.ray.tfar[i] = r.t_max;
      packet.ray.time[i] = 0;
      packet.ray.mask[i] = ~0u;
      packet.ray.id[i] = 0;
      packet.ray.flags[i] = 0;
      packet.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
      packet.hit.primID[i] = RTC_INVALID_GEOMETRY_ID;
      packet.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect16(valid, impl_->scene, &context, &packet);
    for (size_t i = 0; i < n; ++i) {
      SurfacePoint& result = hits[first + i];
      result = SurfacePoint();
      if (packet.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) continue;
      const Ray& r = rays[first + i];
      result.triangle = triangle_of(impl_->first_triangle, packet.hit.instID[0][i], packet.hit.primID[i]);
      result.barycentric = Vec2f(packet.hit.u[i], packet.hit.v[i]);
      result.distance = packet.ray.tfar[i] * r.direction.norm();
      result.point = r.origin + packet.ray.tfar[i] * r.direction;
    }
  }
}

}  // namespace meshlod
