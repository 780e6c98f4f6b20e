// PLY and OFF through OpenMesh's readers. Instead of OpenMesh's half-edge mesh, which
// must reject or split non-manifold faces, a BaseImporter of our own receives the parsed
// vertices and faces as they are and stores them in meshlod's flat arrays: dirty scans keep
// every face, and nothing is built that the next stage would throw away.
#include "io_common.h"

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <iterator>
#include <limits>
#include <fstream>
#include <sstream>

namespace meshlod::detail {

namespace {

using OpenMesh::FaceHandle;
using OpenMesh::HalfedgeHandle;
using OpenMesh::VertexHandle;
namespace OMIO = OpenMesh::IO;

class FlatImporter final : public OMIO::BaseImporter {
 public:
  explicit FlatImporter(Mesh& mesh) : mesh_(mesh) {}

  size_t claimed_vertices = 0, claimed_faces = 0;
  bool saw_reserve = false;
  bool bad_face = false;  // a face index outside the vertices read so far
  size_t polygons = 0;
  std::vector<Vec3f> normals;
  std::vector<Vec2f> uvs;
  std::vector<Vec4f> colors;
  std::vector<char> has_normal, has_uv, has_color;

  VertexHandle add_vertex(const OpenMesh::Vec3f& p) override {
    mesh_.positions.emplace_back(p[0], p[1], p[2]);
    return VertexHandle(static_cast<int>(mesh_.positions.size() - 1));
  }
  VertexHandle add_vertex() override { return add_vertex(OpenMesh::Vec3f(0, 0, 0)); }
  void set_point(VertexHandle v, const OpenMesh::Vec3f& p) override {
    if (valid(v)) mesh_.positions[v.idx()] = Vec3f(p[0], p[1], p[2]);
  }
  FaceHandle add_face(const VHandles& corners) override {
    for (VertexHandle v : corners)
      if (!valid(v)) {
        bad_face = true;
        return FaceHandle();
      }
    ++faces_;
    if (corners.size() < 3) return FaceHandle(static_cast<int>(faces_ - 1));
    if (corners.size() > 3) ++polygons;
    for (size_t k = 1; k + 1 < corners.size(); ++k)
      mesh_.triangles.push_back({static_cast<uint32_t>(corners[0].idx()),
                                 static_cast<uint32_t>(corners[k].idx()),
                                 static_cast<uint32_t>(corners[k + 1].idx())});
    return FaceHandle(static_cast<int>(faces_ - 1));
  }
  void set_normal(VertexHandle v, const OpenMesh::Vec3f& n) override {
    if (valid(v)) store(normals, has_normal, v, Vec3f(n[0], n[1], n[2]));
  }
  void set_normal(VertexHandle v, const OpenMesh::Vec3d& n) override {
    set_normal(v, OpenMesh::Vec3f(n));
  }
  void set_color(VertexHandle v, const OpenMesh::Vec3uc& c) override {
    set_color(v, OpenMesh::Vec4f(c[0] / 255.f, c[1] / 255.f, c[2] / 255.f, 1.f));
  }
  void set_color(VertexHandle v, const OpenMesh::Vec4uc& c) override {
    set_color(v, OpenMesh::Vec4f(c[0] / 255.f, c[1] / 255.f, c[2] / 255.f, c[3] / 255.f));
  }
  void set_color(VertexHandle v, const OpenMesh::Vec3f& c) override {
    set_color(v, OpenMesh::Vec4f(c[0], c[1], c[2], 1.f));
  }
  void set_color(VertexHandle v, const OpenMesh::Vec4f& c) override {
    if (valid(v)) store(colors, has_color, v, Vec4f(c[0], c[1], c[2], c[3]));
  }
  void set_texcoord(VertexHandle v, const OpenMesh::Vec2f& t) override {
    if (valid(v)) store(uvs, has_uv, v, Vec2f(t[0], t[1]));
  }
  void reserve(unsigned int vertices, unsigned int, unsigned int faces) override {
    // The header's claims are recorded, not trusted: memory grows with what is actually read.
    saw_reserve = true;
    claimed_vertices = vertices;
    claimed_faces = faces;
  }
  size_t n_vertices() const override { return mesh_.positions.size(); }
  size_t n_faces() const override { return faces_; }
  size_t n_edges() const override { return 0; }

  // Everything below carries data meshlod does not keep (half-edge connectivity, status
  // bits, edge and face attributes, per-halfedge texture coordinates).
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<OpenMesh::Vec3f>&) override {}
  void set_face_texindex(FaceHandle, int) override {}
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_status(VertexHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(VertexHandle v, const OpenMesh::Vec3f& t) override {
    set_texcoord(v, OpenMesh::Vec2f(t[0], t[1]));
  }
  void set_texcoord(HalfedgeHandle, const OpenMesh::Vec3f&) override {}
  void set_status(HalfedgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3f&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4f&) override {}
  void set_status(OpenMesh::EdgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_normal(FaceHandle, const OpenMesh::Vec3d&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec3f&) override {}
  void set_color(FaceHandle, const OpenMesh::Vec4f&) override {}
  void set_status(FaceHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}

 private:
  bool valid(VertexHandle v) const {
    return v.idx() >= 0 && static_cast<size_t>(v.idx()) < mesh_.positions.size();
  }
  template <typename T>
  void store(std::vector<T>& values, std::vector<char>& present, VertexHandle v, const T& value) {
    if (values.size() < mesh_.positions.size()) {
      values.resize(mesh_.positions.size(), T::Zero());
      present.resize(mesh_.positions.size(), 0);
    }
    values[v.idx()] = value;
    present[v.idx()] = 1;
  }

  Mesh& mesh_;
  size_t faces_ = 0;
};

}  // namespace

bool is_number(const std::string& token) {
  if (token.empty()) return false;
  char* end = nullptr;
  std::strtod(token.c_str(), &end);
  return end == token.c_str() + token.size();
}

namespace {

// OpenMesh's readers trust their input: they loop over whatever counts a header declares and
// ignore failed number conversions (a garbage token in an ASCII PLY can make them allocate
// without bound). These checks run first and reject what the readers would mishandle:
// counts the file's size cannot hold and non-numeric tokens where numbers belong.

// Every token from the current position on must be a number; '#' starts a comment (OFF).
// One pass over the bytes with strtod: this runs before every ASCII PLY and OFF load.
void check_numeric_tokens(std::istream& in, const std::string& path, const char* format) {
  const std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const char* p = body.c_str();  // NUL-terminated, so strtod stops at the end
  size_t line = 1;
  while (*p) {
    if (*p == '\n') ++line;
    if (std::isspace(static_cast<unsigned char>(*p))) {
      ++p;
      continue;
    }
    if (*p == '#') {
      while (*p && *p != '\n') ++p;
      continue;
    }
    char* end = nullptr;
    std::strtod(p, &end);
    if (end == p || (*end && !std::isspace(static_cast<unsigned char>(*end)))) {
      const char* stop = p;
      while (*stop && !std::isspace(static_cast<unsigned char>(*stop)) && stop - p < 32) ++stop;
      throw InputError(path, fmt::format("malformed {} data: '{}' is not a number (line {} of the body)", format,
                                         std::string(p, stop), line));
    }
    p = end;
  }
}

// Bytes of a PLY scalar type in a binary file; 0 for a name that is not a PLY type.
size_t ply_type_bytes(const std::string& type) {
  static const std::pair<const char*, size_t> types[] = {
      {"char", 1},  {"uchar", 1},  {"int8", 1},  {"uint8", 1},   {"short", 2},   {"ushort", 2},
      {"int16", 2}, {"uint16", 2}, {"int", 4},   {"uint", 4},    {"int32", 4},   {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  for (const auto& [name, bytes] : types)
    if (type == name) return bytes;
  return 0;
}

void check_ply(const std::string& path, size_t file_size) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0) throw InputError(path, "not a PLY file (missing 'ply' magic)");
  size_t declared = 0;
  bool binary = false, ended = false, in_element = false;
  size_t element_count = 0, binary_body = 0;  // the least a binary body can take
  for (int lines = 0; lines < 10000 && std::getline(in, line); ++lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line == "end_header") {
      ended = true;
      break;
    }
    // The header's grammar, line by line: OpenMesh's reader crashes on some lines it does not
    // know (found by fuzz_load), so nothing else gets through.
    std::istringstream words(line);
    std::string keyword, name, extra;
    words >> keyword;
    auto malformed = [&] {
      std::string shown = line.substr(0, 64);
      for (char& c : shown)
        if (!std::isprint(static_cast<unsigned char>(c))) c = '?';
      return InputError(path, "malformed PLY header line: '" + shown + "'");
    };
    if (std::any_of(line.begin(), line.end(), [](char c) { return !std::isprint(static_cast<unsigned char>(c)) && c != '\t'; }))
      throw malformed();
    if (keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "format") {
      std::string version;
      words >> name >> version;
      if (version != "1.0" || (words >> extra) ||
          (name != "ascii" && name != "binary_little_endian" && name != "binary_big_endian"))
        throw malformed();
      binary = name != "ascii";
    } else if (keyword == "element") {
      long long count = -1;
      words >> name >> count;
      if (!words || count < 0 || (words >> extra)) throw malformed();
      declared += static_cast<size_t>(count);
      element_count = static_cast<size_t>(count);
      in_element = true;
    } else if (keyword == "property" && in_element) {
      std::string type;
      words >> type;
      size_t bytes = 0;  // at least, per element: a list may be empty, its count may not
      if (type == "list") {
        std::string count_type;
        words >> count_type >> type;
        bytes = ply_type_bytes(count_type);
        if (bytes == 0 || ply_type_bytes(type) == 0) throw malformed();
      } else {
        bytes = ply_type_bytes(type);
      }
      words >> name;
      if (bytes == 0 || name.empty() || (words >> extra)) throw malformed();
      if (element_count > 0 && bytes > (std::numeric_limits<size_t>::max() - binary_body) / element_count)
        throw InputError(path, "header declares more data than any file can hold");
      binary_body += element_count * bytes;
    } else {
      throw malformed();
    }
  }
  if (!ended) throw InputError(path, "malformed PLY header: no end_header");
  // Every element takes at least one byte in binary and two characters in ASCII.
  if (declared * (binary ? 1 : 2) > file_size)
    throw InputError(path, fmt::format("header declares {} elements, more than the {}-byte file can hold", declared,
                                       file_size));
  const size_t header_bytes = static_cast<size_t>(in.tellg());
  if (binary && binary_body > file_size - std::min(file_size, header_bytes))
    throw InputError(path, fmt::format("truncated binary PLY: the header's elements take at least {} bytes, the file "
                                       "has {} after its header", binary_body, file_size - std::min(file_size, header_bytes)));
  if (!binary) check_numeric_tokens(in, path, "ASCII PLY");
}

void check_off(const std::string& path, size_t file_size) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  while (std::getline(in, line) && (line.empty() || line[0] == '#')) {}
  const bool binary = line.find("BINARY") != std::string::npos;
  if (line.find("OFF") != std::string::npos)
    while (std::getline(in, line) && (line.empty() || line[0] == '#')) {}
  std::istringstream words(line);
  long long v = -1, f = -1;
  words >> v >> f;
  if (!words || v < 0 || f < 0) throw InputError(path, "malformed OFF header: no vertex and face counts");
  const size_t declared = static_cast<size_t>(v) + static_cast<size_t>(f);
  if (declared * (binary ? 1 : 2) > file_size)
    throw InputError(path, fmt::format("header declares {} elements, more than the {}-byte file can hold", declared,
                                       file_size));
  if (!binary) check_numeric_tokens(in, path, "OFF");
}

}  // namespace

void read_with_openmesh(const std::string& path, Mesh& mesh, LoadReport& report) {
  const std::string format = file_extension(path);
  std::ifstream probe(path, std::ios::binary | std::ios::ate);
  if (!probe) throw InputError(path, "cannot open the file");
  const size_t file_size = static_cast<size_t>(probe.tellg());
  if (file_size == 0) throw InputError(path, "the file is empty");
  if (format == "ply") check_ply(path, file_size);
  else check_off(path, file_size);

  // OpenMesh reports parse problems on its own streams; meshlod reports them itself.
  omerr().disable();
  omlog().disable();
  omout().disable();
  FlatImporter importer(mesh);
  OMIO::Options options = OMIO::Options::VertexNormal | OMIO::Options::VertexColor |
                          OMIO::Options::VertexTexCoord | OMIO::Options::ColorAlpha;
  const bool ok = OMIO::IOManager().read(path, importer, options);
  // A short file makes the reader take face data for vertices, so missing vertices explain a
  // failure or a bad index better than the symptom does; with all vertices present, a bad
  // index is the problem itself.
  const bool vertices_missing = importer.saw_reserve && mesh.positions.size() != importer.claimed_vertices;
  const bool faces_missing = importer.saw_reserve && importer.n_faces() != importer.claimed_faces;
  const std::string truncated = fmt::format("truncated or inconsistent: header declares {} vertices and {} faces, "
                                            "the file holds {} and {}", importer.claimed_vertices,
                                            importer.claimed_faces, mesh.positions.size(), importer.n_faces());
  if (vertices_missing || (importer.bad_face && !ok)) throw InputError(path, truncated);
  if (importer.bad_face) throw InputError(path, "a face refers to a vertex index out of range");
  if (faces_missing || (!ok && importer.saw_reserve)) throw InputError(path, truncated);
  if (!ok) throw InputError(path, fmt::format("OpenMesh could not parse this {} file", format));
  report.source_vertices = mesh.positions.size();
  report.source_faces = importer.n_faces();
  report.triangulated_polygons = importer.polygons;

  // One wedge per source vertex; attributes only if every vertex has them.
  const size_t n = mesh.positions.size();
  mesh.wedge_position.resize(n);
  for (size_t v = 0; v < n; ++v) mesh.wedge_position[v] = static_cast<uint32_t>(v);
  auto complete = [n](const std::vector<char>& present) {
    return present.size() == n && std::all_of(present.begin(), present.end(), [](char c) { return c; });
  };
  if ((options.vertex_has_normal() && complete(importer.has_normal))) mesh.normals = std::move(importer.normals);
  if ((options.vertex_has_texcoord() && complete(importer.has_uv))) {
    mesh.uvs[0] = std::move(importer.uvs);
    for (Vec2f& uv : mesh.uvs[0]) uv.y() = 1.0f - uv.y();  // PLY follows OpenGL's bottom-left origin
  }
  if ((options.vertex_has_color() && complete(importer.has_color))) mesh.colors = std::move(importer.colors);
}

}  // namespace meshlod::detail
