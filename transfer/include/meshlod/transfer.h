// meshlod transfer: attribute baking from an original surface onto a simplified one (Cignoni,
// Montani, Rocchini, Scopigno, "A general method for preserving attribute values on simplified
// meshes", IEEE Visualization 1998).
//
// For every texel of the LOD's texture: find the LOD surface point the texel covers (through
// the LOD's UVs), find the corresponding point of the original (a ray along the LOD normal,
// the exact closest point as the fallback), and store the original's attribute there: its
// normal (tangent or object space), its colour, its texture, its distance.
#pragma once

#include "meshlod/mesh.h"

#include <string>
#include <vector>

namespace meshlod {

// --- Tangents ---------------------------------------------------------------------------------

// MikkTSpace tangents (Mikkelsen 2008, the glTF-recommended basis) for every wedge, in glTF's
// convention: tangent.xyz is the unit direction of increasing u, tangent.w = ±1 and the
// bitangent is w * cross(normal, tangent). Requires normals and UV set 0 (throws InputError
// naming `name` otherwise). Wedges whose corners fall into different tangent groups (mirrored
// UVs meeting at a vertex) are split, so the mesh may gain wedges; fills mesh.tangents.
void compute_tangents(Mesh& mesh, const std::string& name = "");

// Area-weighted smooth normals per position, copied to every wedge (for meshes without
// normals, such as most scans). Replaces mesh.normals.
void compute_smooth_normals(Mesh& mesh);

// The same normals per position (unit; (0, 0, 1) where the areas cancel), for a caller that
// reads them through the position triangles and needs no copy of the mesh.
std::vector<Vec3f> smooth_position_normals(const Mesh& mesh);

// --- Texture atlas ----------------------------------------------------------------------------

// Replaces UV set 0 with a per-triangle packing for a `size` x `size` texture: every triangle
// gets its own three wedges; triangles are paired into square cells, each a right isosceles
// half-cell, at least 2 texels apart. Throws UsageError when the texture is too small for one
// texel-sized cell per triangle pair.
void pack_triangles(Mesh& mesh, int size);

// Replaces UV set 0 with a chart atlas for a `size` x `size` texture: charts grown over edge
// neighbours whose normals stay within `cone_degrees` of the chart's mean normal, each
// flattened by LSCM (CGAL), cut in two where LSCM folds or stretches it, and packed by their
// shapes with gutters (charts that are not topological disks become single triangles).
// Wedges are split only at chart borders. Returns the number of charts; throws UsageError
// when the texture cannot hold them.
size_t pack_charts(Mesh& mesh, int size, double cone_degrees = 60);

// --- Baking -----------------------------------------------------------------------------------

enum class NormalSpace { tangent, object };

// How a texel weighs its samples. box: N x N samples at the centres of equal strata of the
// texel, equal weights. tent: N x N strata of the 2 x 2-texel square centred on the texel,
// weighted (1 - |dx|)(1 - |dy|) by their offset from its centre in texels: as many rays, a
// smoother reconstruction (what a bilinear lookup of a finer map would give), less aliasing.
enum class SampleFilter { box, tent };

struct BakeOptions {
  int size = 2048;      // texture width and height, texels (16 .. 16384)
  int supersample = 2;  // N x N stratified samples per texel (1 .. 8)
  SampleFilter filter = SampleFilter::box;
  bool bake_normal = true;         // normal map
  bool bake_color = true;          // base colour (from the original's texture, else its colours)
  bool bake_displacement = false;  // signed distance along the LOD normal
  NormalSpace normal_space = NormalSpace::tangent;
  // Rays along the LOD normal search this far each way, model units; <= 0: twice the
  // Hausdorff distance between the two surfaces (estimated from the LOD's vertices and 4
  // points per triangle and up to 200k original vertices), at least 0.1% of the diagonal.
  double max_distance = 0;
  // A ray hit whose original normal turns more than this from the LOD normal is not trusted
  // (it hit a facing sheet or the back of a thin part); the closest point is used instead.
  double max_hit_angle_degrees = 80;
};

// A baked map: `channels` floats per texel, row-major, row 0 at the top (glTF v = 0).
// Normals are encoded as 0.5 * n + 0.5; displacement is distance / displacement_scale * 0.5 + 0.5.
struct BakedMap {
  std::string name;  // "normal", "color", "displacement"
  int width = 0, height = 0, channels = 0;
  std::vector<float> texels;
};

struct BakeStats {
  size_t samples = 0;    // N x N per covered texel
  size_t ray_hits = 0;   // samples answered by a ray along the normal
  size_t fallbacks = 0;  // answered by the exact closest point
  size_t misses = 0;     // nothing within reach: the LOD's own attribute is kept
  size_t covered_texels = 0;
  double max_distance = 0;        // the ray reach used, model units
  double displacement_scale = 0;  // model units that map to the full [0,1] range / 2
  double seconds = 0;             // the whole bake, of which:
  double setup_seconds = 0;       // the original's normals, textures, Embree scene, reach estimate
  double sampling_seconds = 0;    // texel ownership and the samples
};

// Where each texel of the maps came from, for mip chains (mips.h). Charts are the LOD's
// triangles connected through corners that share a position and a UV.
struct TexelCharts {
  int width = 0, height = 0;
  std::vector<uint8_t> covered;  // 1: a triangle owns the texel (baked from the original)
  // The chart the texel's value comes from: its owner's, or for gutter texels the one chart
  // the gutter dilation took it from; mixed_chart where it blended several (or push-pull).
  std::vector<int32_t> chart;
  static constexpr int32_t mixed_chart = -1;
};

// Gutter texels within this many texels of a chart take that chart's border values (a
// dilation, ring by ring); the rest is filled by push-pull. Twice the chart atlas padding, so
// the gap between two charts is filled from its two sides.
constexpr int gutter_dilation_texels = 16;

struct BakeResult {
  std::vector<BakedMap> maps;
  BakeStats stats;
  TexelCharts texel_charts;
};

// Bakes `original`'s attributes into textures over `lod`'s UV set 0 (prepare it with
// pack_triangles or keep its own). `lod` needs normals and, for tangent-space normals, the
// tangents of compute_tangents. `original` without normals gets smooth ones. The original's
// base-colour textures are decoded with OpenImageIO (from their path or their embedded bytes)
// and sampled bilinearly with their wrap mode. Multithreaded with oneTBB; the maps are the same
// for any thread count. Throws UsageError for options out of range, InputError when an input
// lacks what is needed (naming original_name / lod_name).
BakeResult bake(const Mesh& original, const Mesh& lod, const BakeOptions& options,
                const std::string& original_name = "original", const std::string& lod_name = "lod");

// Push-pull fill (Gortler et al. 1996) of the texels whose `covered` flag is 0, so that mip
// levels never average in background. Covered texels are left unchanged.
void fill_gutters(BakedMap& map, const std::vector<uint8_t>& covered);

// Grows every chart of `charts` into the gutter by `rings` texels: each ring's texels take the
// average of their filled 8-neighbours in every map (same size as `charts`), and that chart
// (mixed_chart where neighbours of several charts meet). Marks the grown texels covered in
// `filled`, which starts as charts.covered. Deterministic: each ring reads only the previous.
void dilate_charts(std::vector<BakedMap*> maps, TexelCharts& charts, std::vector<uint8_t>& filled, int rings);

enum class ImageBits { uint8, uint16, half_float };

// Writes a map through OpenImageIO (format from the extension: .png, .exr, ...), to a temporary
// name first and renamed when complete. 8-bit output is dithered. Throws InputError(path, ...).
void write_map(const BakedMap& map, const std::string& path, ImageBits bits);

// Reads an image through OpenImageIO as floats in [0,1] (for tests and benchmarks).
BakedMap read_map(const std::string& path);

// Bilinear lookup of a map at UV (glTF convention), clamped at the borders.
Vec4f sample_map(const BakedMap& map, const Vec2f& uv);

}  // namespace meshlod
