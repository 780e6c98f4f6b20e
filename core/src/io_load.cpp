// Shared loading steps: dispatch by extension, welding, compaction, texture checks.
#include "io_common.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <sstream>

namespace meshlod {

std::string file_extension(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

namespace detail {

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open the file");
  std::ostringstream contents;
  contents << in.rdbuf();
  return std::move(contents).str();
}

namespace {

// Bit pattern of a float with -0 folded into +0, so that welding compares values exactly.
uint32_t float_bits(float value) {
  if (value == 0.0f) value = 0.0f;
  uint32_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  return bits;
}

// Assigns each distinct row of `stride` words an id in first-seen order. An open-addressing
// table of row indices (linear probing, power-of-two size, at most half full): welding is most
// of load_mesh's time on big scans, and this is several times faster than a node-based map.
std::vector<uint32_t> weld_rows(const std::vector<uint32_t>& rows, size_t stride, size_t& unique) {
  const size_t count = stride ? rows.size() / stride : 0;
  size_t capacity = 16;
  while (capacity < 2 * count) capacity *= 2;
  constexpr uint32_t empty = UINT32_MAX;
  std::vector<uint32_t> slot_row(capacity, empty);  // the first row seen with this content
  std::vector<uint32_t> id(count);
  const size_t bytes = stride * sizeof(uint32_t);
  unique = 0;
  for (size_t i = 0; i < count; ++i) {
    const uint32_t* row = rows.data() + i * stride;
    uint64_t hash = 0x9e3779b97f4a7c15ull;
    for (size_t k = 0; k < stride; ++k) hash = (hash ^ row[k]) * 0xff51afd7ed558ccdull;
    hash ^= hash >> 32;
    for (size_t s = hash & (capacity - 1);; s = (s + 1) & (capacity - 1)) {
      const uint32_t other = slot_row[s];
      if (other == empty) {
        slot_row[s] = static_cast<uint32_t>(i);
        id[i] = static_cast<uint32_t>(unique++);
        break;
      }
      if (std::memcmp(rows.data() + size_t(other) * stride, row, bytes) == 0) {
        id[i] = id[other];
        break;
      }
    }
  }
  return id;
}

template <typename T>
std::vector<T> gather(const std::vector<T>& values, const std::vector<uint32_t>& first_of_id) {
  if (values.empty()) return {};
  std::vector<T> out(first_of_id.size());
  for (size_t i = 0; i < first_of_id.size(); ++i) out[i] = values[first_of_id[i]];
  return out;
}

bool is_degenerate(const Mesh& mesh, size_t t) {
  const Triangle p = mesh.position_triangle(t);
  if (p[0] == p[1] || p[1] == p[2] || p[0] == p[2]) return true;
  return triangle_area_vector(mesh, t).squaredNorm() == 0.0f;
}

}  // namespace

void finish_load(Mesh& mesh, const std::string& path, const LoadOptions& options,
                 LoadReport& report) {
  // Validate before welding so that out-of-range indices and NaNs are reported as such.
  validate(mesh, path);

  // 1. Positions: only those referenced by a face survive, welded by exact value.
  std::vector<char> referenced(mesh.positions.size(), 0);
  for (const Triangle& t : mesh.triangles)
    for (uint32_t w : t) referenced[mesh.wedge_position[w]] = 1;
  std::vector<uint32_t> position_rows;
  std::vector<uint32_t> kept_positions;
  for (size_t p = 0; p < mesh.positions.size(); ++p) {
    if (!referenced[p]) continue;
    kept_positions.push_back(static_cast<uint32_t>(p));
    for (int k = 0; k < 3; ++k) position_rows.push_back(float_bits(mesh.positions[p][k]));
  }
  report.unreferenced_positions = mesh.positions.size() - kept_positions.size();
  size_t unique_positions = 0;
  const std::vector<uint32_t> position_id = weld_rows(position_rows, 3, unique_positions);
  report.welded_positions = kept_positions.size() - unique_positions;
  std::vector<uint32_t> new_position(mesh.positions.size(), UINT32_MAX);
  std::vector<Vec3f> positions(unique_positions);
  for (size_t i = 0; i < kept_positions.size(); ++i) {
    new_position[kept_positions[i]] = position_id[i];
    positions[position_id[i]] = mesh.positions[kept_positions[i]];
  }

  // 2. Wedges: welded by (position, attributes), only referenced ones, in first-use order.
  std::vector<uint32_t> wedge_rows;
  std::vector<uint32_t> used_wedges;
  std::vector<uint32_t> wedge_slot(mesh.wedge_count(), UINT32_MAX);
  for (const Triangle& t : mesh.triangles)
    for (uint32_t w : t) {
      if (wedge_slot[w] != UINT32_MAX) continue;
      wedge_slot[w] = static_cast<uint32_t>(used_wedges.size());
      used_wedges.push_back(w);
      wedge_rows.push_back(new_position[mesh.wedge_position[w]]);
      if (mesh.has_normals())
        for (int k = 0; k < 3; ++k) wedge_rows.push_back(float_bits(mesh.normals[w][k]));
      for (int set = 0; set < 2; ++set)
        if (mesh.has_uvs(set))
          for (int k = 0; k < 2; ++k) wedge_rows.push_back(float_bits(mesh.uvs[set][w][k]));
      if (mesh.has_colors())
        for (int k = 0; k < 4; ++k) wedge_rows.push_back(float_bits(mesh.colors[w][k]));
    }
  const size_t stride = used_wedges.empty() ? 1 : wedge_rows.size() / used_wedges.size();
  size_t unique_wedges = 0;
  const std::vector<uint32_t> wedge_id = weld_rows(wedge_rows, stride, unique_wedges);
  report.welded_wedges = used_wedges.size() - unique_wedges;
  std::vector<uint32_t> first_source_wedge(unique_wedges, UINT32_MAX);
  for (size_t i = 0; i < used_wedges.size(); ++i)
    if (first_source_wedge[wedge_id[i]] == UINT32_MAX) first_source_wedge[wedge_id[i]] = used_wedges[i];

  Mesh out;
  out.positions = std::move(positions);
  out.wedge_position.resize(unique_wedges);
  for (size_t i = 0; i < unique_wedges; ++i)
    out.wedge_position[i] = new_position[mesh.wedge_position[first_source_wedge[i]]];
  out.normals = gather(mesh.normals, first_source_wedge);
  out.uvs[0] = gather(mesh.uvs[0], first_source_wedge);
  out.uvs[1] = gather(mesh.uvs[1], first_source_wedge);
  out.colors = gather(mesh.colors, first_source_wedge);
  out.materials = std::move(mesh.materials);
  out.triangles.reserve(mesh.triangles.size());
  for (const Triangle& t : mesh.triangles)
    out.triangles.push_back({wedge_id[wedge_slot[t[0]]], wedge_id[wedge_slot[t[1]]],
                             wedge_id[wedge_slot[t[2]]]});
  out.triangle_material = std::move(mesh.triangle_material);

  // 3. Degenerate faces, only when asked: they are data, and `meshlod info` reports them.
  if (options.drop_degenerate) {
    size_t kept = 0;
    for (size_t t = 0; t < out.triangles.size(); ++t) {
      if (is_degenerate(out, t)) continue;
      out.triangles[kept] = out.triangles[t];
      if (!out.triangle_material.empty()) out.triangle_material[kept] = out.triangle_material[t];
      ++kept;
    }
    report.dropped_degenerate = out.triangles.size() - kept;
    out.triangles.resize(kept);
    if (!out.triangle_material.empty()) out.triangle_material.resize(kept);
  }
  validate(out, path);
  mesh = std::move(out);
}

namespace {

void check_texture(const Texture& texture, const std::string& mesh_path, const char* role) {
  if (texture.empty()) return;
  std::unique_ptr<OIIO::ImageInput> input;
  OIIO::Filesystem::IOMemReader memory(texture.encoded.data(), texture.encoded.size());
  if (!texture.encoded.empty()) {
    const std::string ext = texture.mime_type == "image/png" ? "png" : "jpg";
    input = OIIO::ImageInput::open("embedded." + ext, nullptr, &memory);
  } else {
    input = OIIO::ImageInput::open(texture.path);
  }
  const std::string which = texture.encoded.empty() ? texture.path : "(embedded)";
  if (!input) {
    std::string why = OIIO::geterror();
    if (why.empty()) why = "cannot be read";
    std::replace(why.begin(), why.end(), '\n', ' ');
    throw InputError(mesh_path, fmt::format("{} texture {} unreadable: {}", role, which, why));
  }
  const OIIO::ImageSpec& spec = input->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
    throw InputError(mesh_path, fmt::format("{} texture {} has no pixels", role, which));
}

}  // namespace

void check_textures(const Mesh& mesh, const std::string& path) {
  for (const Material& m : mesh.materials) {
    check_texture(m.base_color_texture, path, "base color");
    check_texture(m.normal_texture, path, "normal");
  }
}

}  // namespace detail

Mesh load_mesh(const std::string& path, const LoadOptions& options, LoadReport* report) {
  LoadReport local;
  LoadReport& r = report ? *report : local;
  r = LoadReport{};
  r.format = file_extension(path);
  Mesh mesh;
  if (r.format == "obj") {
    detail::read_obj(path, mesh, r);
  } else if (r.format == "ply" || r.format == "off") {
    detail::read_with_openmesh(path, mesh, r);
  } else if (r.format == "stl") {
    detail::read_stl(path, mesh, r);
  } else if (r.format == "gltf" || r.format == "glb") {
    detail::read_gltf(path, mesh, r);
  } else {
    throw InputError(path, "unknown mesh format (expected .obj, .ply, .off, .stl, .gltf or .glb)");
  }
  detail::finish_load(mesh, path, options, r);
  if (options.check_textures) detail::check_textures(mesh, path);
  return mesh;
}

}  // namespace meshlod
