// meshlod core: the mesh type every stage shares.
//
// Positions and render vertices ("wedges") are separate, as glTF and game engines see them:
// a wedge is a position plus its per-corner attributes (normal, up to two UV sets, RGBA color).
// A UV or normal seam is a position referenced by several wedges, explicit in the data, so the
// simplifier can keep seams closed and the baker can find the corresponding original point.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace meshlod {

using Vec2f = Eigen::Vector2f;
using Vec3f = Eigen::Vector3f;
using Vec4f = Eigen::Vector4f;
using Triangle = std::array<uint32_t, 3>;

// A texture as a material references it: a file, or the encoded image bytes (PNG, JPEG, ...)
// when the source embedded them (GLB). Pixels are decoded only by the stages that need them.
struct Texture {
  std::string path;              // resolved path on disk; empty when embedded
  std::vector<uint8_t> encoded;  // encoded file contents; empty when only `path` is known
  std::string mime_type;         // "image/png", "image/jpeg", ... when known
  // The same image block-compressed with its mip chain, as a DDS file; GLB output references it
  // through MSFT_texture_dds, the image above staying the fallback. Empty: none.
  std::vector<uint8_t> dds;

  bool empty() const { return path.empty() && encoded.empty(); }
};

enum class WrapMode { repeat, clamp_to_edge, mirrored_repeat };

struct Material {
  std::string name;
  Vec4f base_color_factor{1.0f, 1.0f, 1.0f, 1.0f};  // linear RGBA, as glTF
  Texture base_color_texture;
  Texture normal_texture;  // tangent-space, +Y up (glTF convention)
  WrapMode wrap_s = WrapMode::repeat;
  WrapMode wrap_t = WrapMode::repeat;
};

// Indexed triangles over wedges. Invariants (checked by validate()):
//  - wedge_position has one entry per wedge, each < positions.size();
//  - each optional attribute array is empty or has one entry per wedge;
//  - triangle indices are < wedge count;
//  - triangle_material is empty (all faces use material 0, if any) or has one entry per
//    triangle, each < materials.size().
// UVs use the glTF convention: (0,0) is the top-left corner of the image.
struct Mesh {
  std::vector<Vec3f> positions;
  std::vector<uint32_t> wedge_position;
  std::vector<Vec3f> normals;
  std::array<std::vector<Vec2f>, 2> uvs;
  std::vector<Vec4f> colors;  // RGBA in [0,1], as stored by the source (not linearized)
  // glTF tangents (xyz unit, w = ±1 bitangent sign) for UV set 0. Only transfer's
  // compute_tangents fills them; readers and the simplifier leave them empty.
  std::vector<Vec4f> tangents;
  std::vector<Triangle> triangles;
  std::vector<uint32_t> triangle_material;
  std::vector<Material> materials;

  size_t wedge_count() const { return wedge_position.size(); }
  bool has_normals() const { return !normals.empty(); }
  bool has_uvs(int set = 0) const { return !uvs[set].empty(); }
  bool has_colors() const { return !colors.empty(); }

  const Vec3f& corner_position(size_t triangle, int corner) const {
    return positions[wedge_position[triangles[triangle][corner]]];
  }
  // Triangle as three position indices.
  Triangle position_triangle(size_t triangle) const {
    const Triangle& t = triangles[triangle];
    return {wedge_position[t[0]], wedge_position[t[1]], wedge_position[t[2]]};
  }
};

// Errors carry the file they concern and the problem, so that every message reads
// "<file>: <problem>". InputError is bad data (exit code 1), UsageError bad options (exit 2).
class Error : public std::runtime_error {
 public:
  Error(std::string file, const std::string& problem)
      : std::runtime_error(file.empty() ? problem : file + ": " + problem), file_(std::move(file)) {}
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

class InputError : public Error {
  using Error::Error;
};

class UsageError : public Error {
  using Error::Error;
};

// Throws InputError(name, ...) when an invariant above is broken or a coordinate or attribute
// is NaN/Inf.
void validate(const Mesh& mesh, const std::string& name);

struct BoundingBox {
  Vec3f min{0, 0, 0};
  Vec3f max{0, 0, 0};
  float diagonal() const { return (max - min).norm(); }
};

// Box of the positions referenced by triangles (unreferenced positions do not count).
BoundingBox bounding_box(const Mesh& mesh);

// Twice the area's vector: cross product of two edges.
Vec3f triangle_area_vector(const Mesh& mesh, size_t triangle);

}  // namespace meshlod
