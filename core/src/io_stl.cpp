// STL through assimp, without post-processing: benchmarks/results/readers.md measured it
// about 20x faster than OpenMesh's STL reader, which also merges vertices itself and drops
// the faces that merging makes degenerate. meshlod welds positions in finish_load instead.
#include "io_common.h"

#include <assimp/Importer.hpp>
#include <assimp/scene.h>
#include <fmt/format.h>

#include <cstring>
#include <fstream>
#include <sstream>

namespace meshlod::detail {

namespace {

// An ASCII STL line by line against its grammar: solid, then per facet "facet normal x y z",
// "outer loop", three or more "vertex x y z", "endloop", "endfacet"; then endsolid. Assimp
// leaks memory on some lines it does not know (found by fuzz_load), so nothing else gets
// through.
void check_ascii_stl(std::istream& in, const std::string& path) {
  enum class Expect { solid, facet_or_end, outer_loop, vertex, vertex_or_endloop, endfacet, nothing };
  Expect expect = Expect::solid;
  int vertices = 0;
  std::string line;
  for (size_t number = 1; std::getline(in, line); ++number) {
    std::istringstream words(line);
    std::string keyword, word;
    if (!(words >> keyword)) continue;  // blank line
    auto malformed = [&] {
      return InputError(path, fmt::format("malformed ASCII STL line {}: '{}'", number, line.substr(0, 48)));
    };
    auto three_numbers = [&] {
      for (int k = 0; k < 3; ++k)
        if (!(words >> word) || !is_number(word))
          throw InputError(path, fmt::format("malformed ASCII STL line {}: '{}' is not a number", number, word.substr(0, 32)));
      if (words >> word) throw malformed();
    };
    switch (expect) {
      case Expect::solid:
        if (keyword != "solid") throw malformed();
        expect = Expect::facet_or_end;
        break;
      case Expect::facet_or_end:
        if (keyword == "endsolid") {
          expect = Expect::nothing;
        } else if (keyword == "facet" && (words >> word) && word == "normal") {
          three_numbers();
          expect = Expect::outer_loop;
        } else {
          throw malformed();
        }
        break;
      case Expect::outer_loop:
        if (keyword != "outer" || !(words >> word) || word != "loop" || (words >> word)) throw malformed();
        expect = Expect::vertex, vertices = 0;
        break;
      case Expect::vertex:
      case Expect::vertex_or_endloop:
        if (keyword == "vertex") {
          three_numbers();
          expect = ++vertices >= 3 ? Expect::vertex_or_endloop : Expect::vertex;
        } else if (keyword == "endloop" && expect == Expect::vertex_or_endloop && !(words >> word)) {
          expect = Expect::endfacet;
        } else {
          throw malformed();
        }
        break;
      case Expect::endfacet:
        if (keyword != "endfacet" || (words >> word)) throw malformed();
        expect = Expect::facet_or_end;
        break;
      case Expect::nothing:
        // Some exporters write several solids in one file.
        if (keyword != "solid") throw malformed();
        expect = Expect::facet_or_end;
        break;
    }
  }
  if (expect != Expect::nothing) throw InputError(path, "truncated ASCII STL: no endsolid");
}

// Assimp accepts some damaged files; these checks give the clear answer first: a binary
// file's size must match its triangle count, an ASCII file must follow the grammar above.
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
  check_ascii_stl(in, path);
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
