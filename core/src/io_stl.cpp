// STL through assimp, without post-processing: benchmarks/results/readers.md measured it
// about 20x faster than OpenMesh's STL reader, which also merges vertices itself and drops
// the faces that merging makes degenerate. meshlod welds positions in finish_load instead.
#include "io_common.h"

#include <assimp/Importer.hpp>
#include <assimp/scene.h>
#include <fmt/format.h>

#include <cstring>
#include <fstream>

namespace meshlod::detail {

namespace {

// Assimp accepts some damaged files; these checks give the clear answer first: a binary
// file's size must match its triangle count, an ASCII file's coordinates must be numbers.
void check_stl(const std::string& path, size_t file_size) {
  std::ifstream in(path, std::ios::binary);
  char header[84] = {};
  in.read(header, sizeof header);
  const size_t got = static_cast<size_t>(in.gcount());
  uint32_t triangles = 0;
  if (got == sizeof header) std::memcpy(&triangles, header + 80, 4);
  if (got == sizeof header && file_size == 84 + 50 * size_t(triangles)) return;
  if (std::string(header, std::min<size_t>(got, 5)) != "solid")
    throw InputError(path, fmt::format("truncated or malformed binary STL: header declares {} triangles ({} bytes), "
                                       "the file has {} bytes", triangles, 84 + 50 * size_t(triangles), file_size));
  in.clear();
  in.seekg(0);
  std::string token;
  while (in >> token) {
    if (token != "vertex" && token != "normal") continue;
    for (int k = 0; k < 3; ++k)
      if (!(in >> token) || !is_number(token))
        throw InputError(path, fmt::format("malformed ASCII STL: '{}' is not a number", token.substr(0, 32)));
  }
}

}  // namespace

void read_stl(const std::string& path, Mesh& mesh, LoadReport& report) {
  std::ifstream probe(path, std::ios::binary | std::ios::ate);
  if (!probe) throw InputError(path, "cannot open the file");
  const size_t file_size = static_cast<size_t>(probe.tellg());
  if (file_size == 0) throw InputError(path, "the file is empty");
  check_stl(path, file_size);

  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path, 0);
  if (!scene || !scene->mRootNode) {
    std::string why = importer.GetErrorString();
    std::replace(why.begin(), why.end(), '\n', ' ');
    throw InputError(path, why.empty() ? "assimp could not read this STL file" : why);
  }
  // One position and one wedge per corner; welding merges them.
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh& part = *scene->mMeshes[m];
    const uint32_t base = static_cast<uint32_t>(mesh.positions.size());
    for (unsigned v = 0; v < part.mNumVertices; ++v) {
      const aiVector3D& p = part.mVertices[v];
      mesh.positions.emplace_back(p.x, p.y, p.z);
      mesh.wedge_position.push_back(base + v);
    }
    for (unsigned f = 0; f < part.mNumFaces; ++f) {
      const aiFace& face = part.mFaces[f];
      if (face.mNumIndices != 3) continue;
      for (unsigned k = 0; k < 3; ++k)
        if (face.mIndices[k] >= part.mNumVertices) throw InputError(path, "a facet refers to a vertex out of range");
      mesh.triangles.push_back({base + face.mIndices[0], base + face.mIndices[1], base + face.mIndices[2]});
    }
    report.source_vertices += part.mNumVertices;
    report.source_faces += part.mNumFaces;
  }
}

}  // namespace meshlod::detail
