// Reader benchmark for the foundation issue "Loading is never the bottleneck": for each format,
// every reader Debian ships loads the same large scan, side by side, and every reader also reads
// hostile files in a sandboxed child process. The Markdown it writes is
// benchmarks/results/readers.md (`make bench`).
//
// Usage: bench_readers [output.md [FORMAT...]]   (the report is also printed to stdout; FORMAT is
// PLY, OBJ, GLB, STL or OFF, all of them by default)

// OpenMesh's VectorT default constructor leaves its coordinates uninitialized on purpose; GCC
// reports that as -Wmaybe-uninitialized inside <vector> once TriMesh's property arrays are
// inlined. The pragma must precede every include for that location to be covered.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "machine_info.h"
#include "io_common.h"  // internal to core/: meshlod's reader steps without welding
#include "meshlod/io.h"

#include <OpenMesh/Core/System/config.h>
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <CGAL/IO/polygon_soup_io.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/version.h>

#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCompositeDataIterator.h>
#include <vtkExecutive.h>
#include <vtkGLTFReader.h>
#include <vtkMultiBlockDataSet.h>
#include <vtkNew.h>
#include <vtkOBJReader.h>
#include <vtkOutputWindow.h>
#include <vtkPLYReader.h>
#include <vtkPolyData.h>
#include <vtkSTLReader.h>
#include <vtkSmartPointer.h>
#include <vtkVersion.h>

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/version.h>
#include <assimp/Importer.hpp>

#include <tiny_gltf.h>
#include <tiny_obj_loader.h>

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using meshlod::bench::cpu_model;
using meshlod::bench::load_average;
using meshlod::bench::today;

namespace {

namespace fs = std::filesystem;

constexpr int kRuns = 5;
constexpr rlim_t kChildMemory = rlim_t{4} << 30;  // a huge allocation fails instead of swapping
constexpr unsigned kChildSeconds = 20;            // a reader looping over a lying header stops

// ---------------------------------------------------------------------------------------------
// Candidates: each reads a whole file and says what it produced.

struct Outcome {
  bool ok = false;       // the reader reported success
  size_t vertices = 0;   // as the reader delivers them (welded or one per corner)
  size_t triangles = 0;  // polygons counted as fans
  double ms = 0;         // the load alone: freeing the result happens after the clock stops
};

class Stopwatch {
 public:
  double ms() const { return std::chrono::duration<double, std::milli>(Clock::now() - start_).count(); }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_ = Clock::now();
};

using Reader = std::function<Outcome(const std::string& path)>;

size_t fan_triangles(size_t corners) {
  return corners >= 3 ? corners - 2 : 0;
}

Outcome read_meshlod(const std::string& path) {
  Stopwatch watch;
  const meshlod::Mesh mesh = meshlod::load_mesh(path);
  return {true, mesh.positions.size(), mesh.triangles.size(), watch.ms()};
}

// load_mesh's reader step alone (no welding, no validation), so that the parser can be compared
// with the other parsers and meshlod's own work shows as the difference.
using MeshlodStep = void (*)(const std::string&, meshlod::Mesh&, meshlod::LoadReport&);
Reader meshlod_step(MeshlodStep step) {
  return [step](const std::string& path) {
    Stopwatch watch;
    meshlod::Mesh mesh;
    meshlod::LoadReport report;
    step(path, mesh, report);
    return Outcome{true, mesh.positions.size(), mesh.triangles.size(), watch.ms()};
  };
}

Outcome read_openmesh(const std::string& path) {
  Stopwatch watch;
  OpenMesh::TriMesh_ArrayKernelT<> mesh;
  const bool ok = OpenMesh::IO::read_mesh(mesh, path);
  return {ok, mesh.n_vertices(), mesh.n_faces(), watch.ms()};
}

using CgalPoint = CGAL::Simple_cartesian<double>::Point_3;
using CgalPolygons = std::vector<std::vector<std::size_t>>;

Outcome read_cgal(const std::string& path) {
  Stopwatch watch;
  std::vector<CgalPoint> points;
  CgalPolygons polygons;
  const bool ok = CGAL::IO::read_polygon_soup(path, points, polygons);
  size_t triangles = 0;
  for (const auto& polygon : polygons) triangles += fan_triangles(polygon.size());
  return {ok, points.size(), triangles, watch.ms()};
}

size_t vtk_triangles(vtkPolyData* data) {
  if (!data || !data->GetPolys()) return 0;
  vtkCellArray* polys = data->GetPolys();
  size_t triangles = 0;
  for (vtkIdType cell = 0; cell < polys->GetNumberOfCells(); ++cell)
    triangles += fan_triangles(static_cast<size_t>(polys->GetCellSize(cell)));
  return triangles;
}

size_t vtk_points(vtkPolyData* data) {
  return data ? static_cast<size_t>(data->GetNumberOfPoints()) : 0;
}

// VTK readers mostly report bad input through an ErrorEvent, not a return value: success means
// the pipeline update succeeded and the reader raised no error.
bool update_vtk(vtkAlgorithm* reader) {
  bool failed = false;
  vtkNew<vtkCallbackCommand> on_error;
  on_error->SetClientData(&failed);
  on_error->SetCallback([](vtkObject*, unsigned long, void* flag, void*) { *static_cast<bool*>(flag) = true; });
  reader->AddObserver(vtkCommand::ErrorEvent, on_error);
  const bool updated = reader->GetExecutive()->Update();
  return updated && !failed && reader->GetErrorCode() == 0;
}

template <typename VtkReader>
Outcome read_vtk(const std::string& path) {
  Stopwatch watch;
  vtkNew<VtkReader> reader;
  reader->SetFileName(path.c_str());
  const bool ok = update_vtk(reader);
  return {ok, vtk_points(reader->GetOutput()), vtk_triangles(reader->GetOutput()), watch.ms()};
}

Outcome read_vtk_gltf(const std::string& path) {
  Stopwatch watch;
  vtkNew<vtkGLTFReader> reader;
  reader->SetFileName(path.c_str());
  Outcome outcome{update_vtk(reader), 0, 0, 0};
  if (vtkMultiBlockDataSet* blocks = reader->GetOutput()) {
    vtkSmartPointer<vtkCompositeDataIterator> it;
    it.TakeReference(blocks->NewIterator());
    for (it->InitTraversal(); !it->IsDoneWithTraversal(); it->GoToNextItem()) {
      vtkPolyData* part = vtkPolyData::SafeDownCast(it->GetCurrentDataObject());
      outcome.vertices += vtk_points(part);
      outcome.triangles += vtk_triangles(part);
    }
  }
  outcome.ms = watch.ms();
  return outcome;
}

constexpr unsigned kAssimpJoin = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices;

// INCOMPLETE is assimp's way of saying the scene lacks the meshes a mesh file promises.
bool assimp_ok(const aiScene* scene) {
  return scene && !(scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE);
}

Reader assimp_reader(unsigned flags) {
  return [flags](const std::string& path) {
    Stopwatch watch;
    Assimp::Importer importer;
    const aiScene* scene = importer.ReadFile(path, flags);
    Outcome outcome{assimp_ok(scene), 0, 0, 0};
    for (unsigned m = 0; scene && m < scene->mNumMeshes; ++m) {
      outcome.vertices += scene->mMeshes[m]->mNumVertices;
      for (unsigned f = 0; f < scene->mMeshes[m]->mNumFaces; ++f)
        outcome.triangles += fan_triangles(scene->mMeshes[m]->mFaces[f].mNumIndices);
    }
    outcome.ms = watch.ms();
    return outcome;
  };
}

// assimp's meshes in meshlod's flat arrays, one wedge per vertex, as meshlod's readers hand
// them to finish_load. PLY, OBJ, STL and OFF import into untransformed nodes, so node
// transforms are not applied.
meshlod::Mesh flat_mesh(const aiScene& scene) {
  meshlod::Mesh mesh;
  for (unsigned m = 0; m < scene.mNumMeshes; ++m) {
    const aiMesh& part = *scene.mMeshes[m];
    const uint32_t base = static_cast<uint32_t>(mesh.positions.size());
    for (unsigned v = 0; v < part.mNumVertices; ++v) {
      mesh.positions.emplace_back(part.mVertices[v].x, part.mVertices[v].y, part.mVertices[v].z);
      mesh.wedge_position.push_back(base + v);
    }
    for (unsigned f = 0; f < part.mNumFaces; ++f) {
      const aiFace& face = part.mFaces[f];
      for (unsigned k = 1; k + 1 < face.mNumIndices; ++k)
        mesh.triangles.push_back({base + face.mIndices[0], base + face.mIndices[k], base + face.mIndices[k + 1]});
    }
  }
  return mesh;
}

// What load_mesh would cost with assimp as its reader: assimp without post-processing, then
// meshlod's own welding and validation (the step after every meshlod reader).
Outcome read_assimp_then_weld(const std::string& path) {
  Stopwatch watch;
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path, 0);
  if (!assimp_ok(scene)) return {false, 0, 0, watch.ms()};
  meshlod::Mesh mesh = flat_mesh(*scene);
  meshlod::LoadReport report;
  meshlod::detail::finish_load(mesh, path, {}, report);
  return {true, mesh.positions.size(), mesh.triangles.size(), watch.ms()};
}

Outcome read_tinyobj(const std::string& path) {
  Stopwatch watch;
  tinyobj::ObjReaderConfig config;
  config.triangulate = false;  // as in meshlod, which fans polygons itself
  tinyobj::ObjReader reader;
  Outcome outcome{reader.ParseFromFile(path, config), reader.GetAttrib().vertices.size() / 3, 0, 0};
  for (const tinyobj::shape_t& shape : reader.GetShapes())
    for (unsigned int corners : shape.mesh.num_face_vertices) outcome.triangles += fan_triangles(corners);
  outcome.ms = watch.ms();
  return outcome;
}

// Leaves images undecoded: meshlod keeps them encoded too, so decoding is not part of loading.
bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;
}

Outcome read_tinygltf(const std::string& path) {
  Stopwatch watch;
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(skip_image, nullptr);
  tinygltf::Model model;
  std::string error, warning;
  Outcome outcome{loader.LoadBinaryFromFile(&model, &error, &warning, path), 0, 0, 0};
  auto count = [&model](int accessor) -> size_t {
    return accessor >= 0 && static_cast<size_t>(accessor) < model.accessors.size() ? model.accessors[accessor].count
                                                                                   : 0;
  };
  for (const tinygltf::Mesh& mesh : model.meshes)
    for (const tinygltf::Primitive& primitive : mesh.primitives) {
      const auto position = primitive.attributes.find("POSITION");
      const size_t vertices = position == primitive.attributes.end() ? 0 : count(position->second);
      outcome.vertices += vertices;
      if (primitive.mode == TINYGLTF_MODE_TRIANGLES)
        outcome.triangles += (primitive.indices >= 0 ? count(primitive.indices) : vertices) / 3;
    }
  outcome.ms = watch.ms();
  return outcome;
}

// ---------------------------------------------------------------------------------------------
// What is benchmarked.

// How a row takes part in the verdict.
enum class Role {
  pipeline,      // meshlod::load_mesh: the reference for "× load_mesh"
  choice,        // load_mesh's reader step: meshlod's current choice of reader
  same_library,  // meshlod's library called directly: shows what meshlod's own conversion costs
  alternative,   // another library that could replace meshlod's choice
  what_if,       // an alternative wired into meshlod's welding: what load_mesh would cost with it
};

struct Candidate {
  std::string name;
  std::string library;
  Role role;
  Reader read;
  std::string note;            // what the row measures, when the name does not say it
  std::string builds_on = "";  // what-if rows: the name of the row whose library they use
};

struct Hostile {
  std::string file;   // in MESHLOD_MALFORMED_DIR
  std::string label;  // short name for the table
  // Damage in values (NaN) that no parser has to notice: meshlod's validate() rejects them
  // after whatever reader, so accepting the file silently does not count against a reader.
  bool checked_after_reading = false;
};

struct Format {
  std::string name;           // "PLY"
  std::string path;           // the benchmark file
  std::string origin;         // where the file comes from, for the report
  size_t file_triangles = 0;  // as stored, after fanning polygons
  std::string meshlod_uses;   // the library behind load_mesh for this format
  std::vector<Hostile> hostile;
  std::vector<Candidate> candidates;  // load_mesh first
  std::vector<std::string> absent;    // readers that do not exist for this format
};

Format make_format(std::string name, std::string path, std::string origin, size_t file_triangles,
                   std::string meshlod_uses) {
  Format format;
  format.name = std::move(name);
  format.path = std::move(path);
  format.origin = std::move(origin);
  format.file_triangles = file_triangles;
  format.meshlod_uses = std::move(meshlod_uses);
  return format;
}

Candidate meshlod_pipeline(const std::string& reader) {
  return {"**meshlod** `load_mesh`", "meshlod", Role::pipeline, read_meshlod, reader + ", then weld and validate"};
}

Candidate meshlod_choice(MeshlodStep step, const std::string& library, const std::string& what) {
  return {"meshlod reader step", library, Role::choice, meshlod_step(step), what + ", no weld or validation"};
}

Candidate openmesh_trimesh(Role role) {
  return {"OpenMesh `read_mesh` → TriMesh", "OpenMesh", role, read_openmesh, "builds the half-edge mesh"};
}

Candidate cgal_soup() {
  return {"CGAL `read_polygon_soup`", "CGAL", Role::alternative, read_cgal, "double points + polygons"};
}

void add_assimp(Format& format, bool what_if) {
  format.candidates.push_back({"assimp (Triangulate + JoinIdenticalVertices)", "assimp", Role::alternative,
                               assimp_reader(kAssimpJoin), "indexed by assimp"});
  format.candidates.push_back(
      {"assimp (no post-processing)", "assimp", Role::alternative, assimp_reader(0), "assimp's raw output"});
  if (what_if)
    format.candidates.push_back({"assimp (no post-processing) → meshlod weld", "assimp", Role::what_if,
                                 read_assimp_then_weld, "load_mesh as it would be with assimp as its reader",
                                 "assimp (no post-processing)"});
}

const char* const kOpenMeshPath = "OpenMesh's reader feeding meshlod's flat importer";

// Triangle counts of the three scans are those of ../shared/data/README.md.
Format ply_format(const std::string& data) {
  Format f = make_format("PLY", data + "/stanford_dragon/dragon_vrip.ply",
                         "`stanford_dragon/dragon_vrip.ply` (binary little-endian)", 871414, kOpenMeshPath);
  f.hostile = {{"ply_bin_truncated_vertices.ply", "truncated", false},
               {"ply_huge_vertex_count.ply", "huge count", false},
               {"ply_bin_nan.ply", "NaN", true}};
  f.candidates = {meshlod_pipeline("OpenMesh reader → flat importer"),
                  meshlod_choice(meshlod::detail::read_with_openmesh, "OpenMesh", "OpenMesh reader → flat importer"),
                  openmesh_trimesh(Role::same_library),
                  cgal_soup(),
                  {"VTK `vtkPLYReader`", "VTK", Role::alternative, read_vtk<vtkPLYReader>, ""}};
  add_assimp(f, true);
  return f;
}

Format obj_format(const std::string& data) {
  Format f = make_format("OBJ", data + "/stanford_armadillo_libigl/armadillo.obj",
                         "`stanford_armadillo_libigl/armadillo.obj`", 86482, "tinyobjloader");
  f.hostile = {{"obj_face_index_out_of_range.obj", "index range", false}};
  f.candidates = {meshlod_pipeline("tinyobjloader"),
                  meshlod_choice(meshlod::detail::read_obj, "tinyobjloader", "tinyobjloader → wedges"),
                  {"tinyobjloader `ObjReader`", "tinyobjloader", Role::same_library, read_tinyobj,
                   "triangulate off, as in meshlod"},
                  openmesh_trimesh(Role::alternative),
                  cgal_soup(),
                  {"VTK `vtkOBJReader`", "VTK", Role::alternative, read_vtk<vtkOBJReader>, ""}};
  add_assimp(f, true);
  return f;
}

Format glb_format(const std::string& data) {
  Format f = make_format("GLB", data + "/smithsonian_usnm1145291/usnm_1145291.glb",
                         "`smithsonian_usnm1145291/usnm_1145291.glb` (3 embedded 2048² JPEGs)", 100000, "tinygltf");
  f.hostile = {{"glb_truncated.glb", "truncated", false}};
  f.candidates = {
      meshlod_pipeline("tinygltf (images kept encoded), OpenImageIO opens each texture"),
      meshlod_choice(meshlod::detail::read_gltf, "tinygltf", "tinygltf → wedges, no texture check"),
      {"tinygltf `LoadBinaryFromFile`", "tinygltf", Role::same_library, read_tinygltf,
       "no-op image loader; data left in glTF buffers"},
      {"VTK `vtkGLTFReader`", "VTK", Role::alternative, read_vtk_gltf, "not in the issue's list, but VTK ships it"}};
  add_assimp(f, false);
  f.absent = {"OpenMesh and CGAL have no glTF reader."};
  return f;
}

// STL and OFF read the dragon as write_derived_files converts it; their counts are set there.
Format stl_format(const std::string& dir) {
  Format f = make_format("STL", dir + "/dragon.stl",
                         "the dragon written as binary STL by `CGAL::IO::write_polygon_soup`", 0,
                         "assimp's STL reader (no post-processing) feeding meshlod's flat arrays");
  f.hostile = {{"stl_bin_truncated.stl", "truncated", false}};
  f.candidates = {meshlod_pipeline("assimp reader → flat arrays"),
                  meshlod_choice(meshlod::detail::read_stl, "assimp", "assimp reader → flat arrays, with meshlod's checks"),
                  openmesh_trimesh(Role::alternative),
                  cgal_soup(),
                  {"VTK `vtkSTLReader`", "VTK", Role::alternative, read_vtk<vtkSTLReader>, "merges points (default)"}};
  add_assimp(f, false);
  return f;
}

Format off_format(const std::string& dir) {
  Format f = make_format("OFF", dir + "/dragon.off",
                         "the dragon written as ASCII OFF by `CGAL::IO::write_polygon_soup` (9 significant digits)", 0,
                         kOpenMeshPath);
  f.hostile = {{"off_counts_lie.off", "counts lie", false}};
  f.candidates = {meshlod_pipeline("OpenMesh reader → flat importer"),
                  meshlod_choice(meshlod::detail::read_with_openmesh, "OpenMesh", "OpenMesh reader → flat importer"),
                  openmesh_trimesh(Role::same_library), cgal_soup()};
  add_assimp(f, true);
  f.absent = {"VTK has no OFF reader."};
  return f;
}

// The dragon as binary STL and ASCII OFF, so that those formats are timed on the same scan.
// Nine significant digits make the OFF text round-trip float32 coordinates exactly. Returns the
// number of triangles written.
size_t write_derived_files(const std::string& dragon, const std::string& dir) {
  std::vector<CgalPoint> points;
  CgalPolygons polygons;
  if (!CGAL::IO::read_polygon_soup(dragon, points, polygons)) throw std::runtime_error("cannot read " + dragon);
  if (!CGAL::IO::write_polygon_soup(dir + "/dragon.stl", points, polygons, CGAL::parameters::use_binary_mode(true)) ||
      !CGAL::IO::write_polygon_soup(dir + "/dragon.off", points, polygons, CGAL::parameters::stream_precision(9)))
    throw std::runtime_error("cannot write the STL and OFF copies to " + dir);
  return polygons.size();  // the dragon has triangles only
}

// ---------------------------------------------------------------------------------------------
// Robustness: each candidate reads each hostile file in a forked child, so that a crash, a
// runaway allocation or an endless loop is observed instead of taking the benchmark down.

enum ChildExit { kChildSucceeded = 70, kChildFailed = 71, kChildOutOfMemory = 72 };  // unlike any library's exit()

[[noreturn]] void run_child(const Reader& read, const std::string& path) {
  // The libraries' complaints about the file would garble the report.
  const int null = open("/dev/null", O_WRONLY);
  dup2(null, STDOUT_FILENO);
  dup2(null, STDERR_FILENO);
  const rlimit memory{kChildMemory, kChildMemory};
  setrlimit(RLIMIT_AS, &memory);
  alarm(kChildSeconds);
  int code = kChildFailed;
  try {
    code = read(path).ok ? kChildSucceeded : kChildFailed;
  } catch (const std::bad_alloc&) {
    code = kChildOutOfMemory;
  } catch (...) {
    code = kChildFailed;
  }
  _exit(code);  // no atexit handlers or stream flushes inherited from the parent
}

std::string signal_name(int signal) {
  const char* abbreviation = sigabbrev_np(signal);  // glibc: "SEGV" for SIGSEGV
  return abbreviation ? std::string("SIG") + abbreviation : "signal " + std::to_string(signal);
}

std::string isolated_verdict(const Reader& read, const std::string& path) {
  if (!fs::exists(path)) return "file missing";
  std::cout.flush();
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid < 0) return "fork failed";
  if (pid == 0) run_child(read, path);
  int status = 0;
  pid_t waited = 0;
  do waited = waitpid(pid, &status, 0);
  while (waited < 0 && errno == EINTR);
  if (WIFEXITED(status)) {
    switch (WEXITSTATUS(status)) {
      case kChildSucceeded:
        return "silent";
      case kChildFailed:
        return "error";
      case kChildOutOfMemory:
        return "oom";
      default:
        return "crash (exit " + std::to_string(WEXITSTATUS(status)) + ")";
    }
  }
  if (WTERMSIG(status) == SIGALRM) return "timeout";
  return "crash (" + signal_name(WTERMSIG(status)) + ")";
}

// ---------------------------------------------------------------------------------------------
// Timing.

struct Measurement {
  std::vector<double> ms;
  size_t vertices = 0, triangles = 0;
  std::string failure;  // empty while the candidate loads the file

  double median() const {
    if (ms.empty()) return std::numeric_limits<double>::quiet_NaN();
    std::vector<double> sorted = ms;
    std::sort(sorted.begin(), sorted.end());
    return sorted[sorted.size() / 2];
  }
  double fastest() const { return *std::min_element(ms.begin(), ms.end()); }
  double slowest() const { return *std::max_element(ms.begin(), ms.end()); }
};

std::vector<Measurement> time_candidates(const std::vector<Candidate>& candidates, const std::string& path) {
  std::vector<Measurement> results(candidates.size());
  for (int run = 0; run < kRuns; ++run)
    for (size_t k = 0; k < candidates.size(); ++k) {
      // Every repetition runs every candidate once, starting one further along each time, so
      // that noise and any effect of the previous candidate fall on all of them alike.
      const size_t i = (k + run) % candidates.size();
      Measurement& m = results[i];
      if (!m.failure.empty()) continue;
      try {
        const Outcome outcome = candidates[i].read(path);
        m.vertices = outcome.vertices;
        m.triangles = outcome.triangles;
        if (outcome.ok)
          m.ms.push_back(outcome.ms);
        else
          m.failure = "reported failure";
      } catch (const std::exception& e) {
        m.failure = e.what();
      }
    }
  return results;
}

// Reads the file once so that every candidate finds it in the page cache.
void warm_page_cache(const std::string& path) {
  meshlod::detail::read_file(path);
}

// ---------------------------------------------------------------------------------------------
// Report.

struct Row {
  const Candidate* candidate;
  Measurement timing;
  std::vector<std::string> verdicts;  // one per hostile file
};

struct FormatResult {
  const Format* format;
  std::vector<Row> rows;

  const Row& with_role(Role role) const {
    return *std::find_if(rows.begin(), rows.end(), [role](const Row& r) { return r.candidate->role == role; });
  }
  double meshlod_ms() const { return with_role(Role::pipeline).timing.median(); }
};

std::string with_commas(size_t n) {
  std::string digits = std::to_string(n), out;
  for (size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

std::string fixed(double value, int decimals) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(decimals) << value;
  return s.str();
}

std::string ms_text(double ms) {
  return fixed(ms, ms < 100 ? 1 : 0) + " ms";
}

// Why a row does not count as robust; empty when it does. Robust: loads the scan with every
// triangle and reports an error for every hostile file whose damage only a parser can see.
std::vector<std::string> weaknesses(const Format& format, const Row& row) {
  std::vector<std::string> found;
  if (!row.timing.failure.empty())
    found.push_back("fails on the scan");
  else if (row.timing.triangles != format.file_triangles)
    found.push_back(row.timing.triangles < format.file_triangles
                        ? "drops " + with_commas(format.file_triangles - row.timing.triangles) + " triangles"
                        : "adds " + with_commas(row.timing.triangles - format.file_triangles) + " triangles");
  for (size_t h = 0; h < format.hostile.size(); ++h) {
    const std::string& verdict = row.verdicts[h];
    if (verdict == "error" || (verdict == "silent" && format.hostile[h].checked_after_reading)) continue;
    found.push_back(verdict + " on " + format.hostile[h].label);
  }
  return found;
}

std::string joined(const std::vector<std::string>& parts, const std::string& separator) {
  std::string out;
  for (size_t i = 0; i < parts.size(); ++i) out += (i ? separator : "") + parts[i];
  return out;
}

std::string robustness_cell(const Format& format, const Row& row) {
  std::vector<std::string> parts;
  for (size_t h = 0; h < format.hostile.size(); ++h) parts.push_back(format.hostile[h].label + ": " + row.verdicts[h]);
  return joined(parts, " · ");
}

std::string notes_cell(const Format& format, const Row& row) {
  std::vector<std::string> parts;
  if (!row.candidate->note.empty()) parts.push_back(row.candidate->note);
  if (!row.timing.failure.empty())
    parts.push_back("**failed on the scan:** " + row.timing.failure);
  else if (row.timing.triangles != format.file_triangles)
    parts.push_back("**" + weaknesses(format, row).front() + "**");
  return joined(parts, "; ");
}

void write_table(std::ostream& out, const FormatResult& result) {
  const Format& format = *result.format;
  out << "### " << format.name << ": " << format.origin << ", " << with_commas(format.file_triangles) << " triangles, "
      << fixed(fs::file_size(format.path) / 1e6, 1) << " MB\n\n";
  out << "| reader | ms | range | Mtri/s | × load_mesh | vertices | triangles | robustness | notes |\n";
  out << "|---|---:|---:|---:|---:|---:|---:|---|---|\n";
  for (const Row& row : result.rows) {
    const Measurement& t = row.timing;
    out << "| " << row.candidate->name << " | ";
    if (t.ms.empty()) {
      out << "– | – | – | – | ";
    } else {
      out << fixed(t.median(), 1) << " | " << fixed(t.fastest(), 1) << "–" << fixed(t.slowest(), 1) << " | "
          << fixed(format.file_triangles / (t.median() * 1e3), 2) << " | " << fixed(t.median() / result.meshlod_ms(), 2)
          << " | ";
    }
    out << with_commas(t.vertices) << " | " << with_commas(t.triangles) << " | " << robustness_cell(format, row)
        << " | " << notes_cell(format, row) << " |\n";
  }
  std::vector<std::string> hostile;
  for (const Hostile& h : format.hostile) hostile.push_back(h.label + " = `" + h.file + "`");
  out << "\nHostile files: " << joined(hostile, ", ") << ".\n";
  for (const std::string& absent : format.absent) out << "\n" << absent << "\n";
  out << "\n";
}

const Row* fastest_robust(const FormatResult& result, const std::vector<Role>& roles) {
  const Row* best = nullptr;
  for (const Row& row : result.rows) {
    if (std::find(roles.begin(), roles.end(), row.candidate->role) == roles.end()) continue;
    if (!weaknesses(*result.format, row).empty()) continue;
    if (!best || row.timing.median() < best->timing.median()) best = &row;
  }
  return best;
}

// Hostile files the library accepted silently and only meshlod's validation of the result
// rejected: luck of the particular file, since a subtler corruption yields a valid-looking mesh.
std::vector<std::string> caught_only_by_validation(const FormatResult& result, const Row& what_if) {
  const Format& format = *result.format;
  std::vector<std::string> labels;
  for (const Row& base : result.rows) {
    if (base.candidate->name != what_if.candidate->builds_on) continue;
    for (size_t h = 0; h < format.hostile.size(); ++h)
      if (!format.hostile[h].checked_after_reading && base.verdicts[h] == "silent" && what_if.verdicts[h] == "error")
        labels.push_back(format.hostile[h].label);
  }
  return labels;
}

// load_mesh with another library as its reader, as measured by the what-if rows.
void write_what_if(std::ostream& out, const FormatResult& result) {
  for (const Row& row : result.rows) {
    if (row.candidate->role != Role::what_if) continue;
    const std::vector<std::string> weak = weaknesses(*result.format, row);
    out << " With " << row.candidate->library << " as its reader, load_mesh would take " << ms_text(row.timing.median())
        << " against " << ms_text(result.meshlod_ms()) << " (row `" << row.candidate->name << "`"
        << (weak.empty() ? ", robust on these files" : ", but it would " + joined(weak, ", ")) << ").";
    const std::vector<std::string> lucky = caught_only_by_validation(result, row);
    if (!lucky.empty())
      out << " On the hostile file `" << joined(lucky, "`, `") << "`, " << row.candidate->library
          << " itself returned success and only "
          << "meshlod's validation rejected the result; a subtler corruption would pass.";
  }
}

// The verdict the issue asks for: the fastest robust reader, meshlod's reader step standing
// for meshlod's choice against the other libraries.
void write_conclusion(std::ostream& out, const FormatResult& result) {
  const Format& format = *result.format;
  const Row& choice = result.with_role(Role::choice);
  const double choice_ms = choice.timing.median();
  out << "- **" << format.name << "**: load_mesh reads it with " << format.meshlod_uses << " and takes "
      << ms_text(result.meshlod_ms()) << ", of which the reader step is " << ms_text(choice_ms) << ". ";
  const std::vector<std::string> weak = weaknesses(format, choice);
  if (!weak.empty()) out << "**meshlod's reader step is not robust: it " << joined(weak, ", ") << ".** ";

  const Row* best = fastest_robust(result, {Role::choice, Role::alternative});
  if (!best) {
    out << "No reader is robust by this rule.\n";
    return;
  }
  if (best == &choice) {
    const Row* next = fastest_robust(result, {Role::alternative});
    out << "It is the fastest robust reader";
    if (next) out << " (next: " << next->candidate->name << ", " << ms_text(next->timing.median()) << ")";
    out << ".";
    write_what_if(out, result);
    out << "\n";
    return;
  }
  out << "**meshlod's choice is not the fastest robust reader: " << best->candidate->name << " takes "
      << ms_text(best->timing.median()) << " against " << ms_text(choice_ms) << "**";
  if (weak.empty() && best->timing.slowest() >= choice.timing.fastest())
    out << " (their " << kRuns << "-run ranges overlap: within this machine's noise)";
  out << ".";
  for (const Row& row : result.rows)
    if (row.candidate->role == Role::same_library && row.timing.median() < best->timing.median())
      out << " " << row.candidate->library << " called directly takes " << ms_text(row.timing.median())
          << ", so the gap is meshlod's own work around the library (conversion, checks), not the library.";
  write_what_if(out, result);
  out << "\n";
}

void write_report(std::ostream& out, const std::vector<FormatResult>& results, const std::string& load_before,
                  const std::string& load_after) {
  out << "# Mesh readers: speed and robustness\n\n"
      << "Written by `benchmarks/bench_readers.cpp` (`make bench`) on " << today() << ". Machine: " << cpu_model()
      << ", " << std::thread::hardware_concurrency() << " cores, shared with other work (1-minute load average "
      << load_before << " before the timings, " << load_after << " after), RelWithDebInfo build (-O2). "
      << "Libraries as Debian ships them: OpenMesh " << OM_GET_VER << "." << OM_GET_MAJ << ", CGAL "
      << CGAL_STRINGIZE(CGAL_VERSION) << ", VTK " << vtkVersion::GetVTKVersion() << ", assimp " << aiGetVersionMajor()
      << "." << aiGetVersionMinor() << "." << aiGetVersionPatch() << ", tinyobjloader, tinygltf.\n\n"
      << "**What is measured.** For each format every candidate loads the same file from the page cache. A "
      << "repetition runs every candidate once, in an order rotated between repetitions; `ms` is the median of "
      << kRuns << " repetitions (`range`: fastest and slowest), wall clock, from the call until the data is in "
      << "memory (freeing it is not timed). `Mtri/s` is the file's triangles over that time. `× load_mesh` "
      << "compares with `meshlod::load_mesh`, which also welds exact duplicates and validates; `meshlod reader "
      << "step` is load_mesh's parsing stage alone (meshlod's choice of reader, with meshlod's own checks). "
      << "`vertices` and `triangles` are what the candidate delivered: a reader with fewer triangles than the file "
      << "dropped faces. STL and OFF are the dragon converted at start-up by `CGAL::IO::write_polygon_soup`. "
      << "On a shared machine absolute times vary between runs (see `range`): compare rows within one table.\n\n"
      << "**Robustness.** Each candidate reads hostile files from `tests/data/malformed/` in a forked child "
      << "(RLIMIT_AS 4 GB, alarm " << kChildSeconds << " s): `error` = it reported the failure (returned false or "
      << "threw), `silent` = it returned success (partial or garbage data), `crash` = killed by a signal (under "
      << "the memory cap this can be an unchecked allocation failure), `timeout` = still running after "
      << kChildSeconds << " s, `oom` = std::bad_alloc under the cap.\n\n"
      << "## Conclusions\n\n"
      << "A reader is *robust* here when it loads every triangle of the scan and reports an error for every "
      << "hostile file. Accepting NaN coordinates silently is not held against a reader: a parser has no reason "
      << "to reject them, and load_mesh's validate() rejects them after any reader.\n\n";
  for (const FormatResult& result : results) write_conclusion(out, result);
  out << "\n## Results\n\n";
  for (const FormatResult& result : results) write_table(out, result);
}

// ---------------------------------------------------------------------------------------------

// Readers that talk on their own streams would interleave with the report.
void quiet_libraries() {
  omerr().disable();
  omlog().disable();
  omout().disable();
  vtkOutputWindow::GetInstance()->SetDisplayModeToNever();  // error events still reach observers
}

class TemporaryDirectory {
 public:
  TemporaryDirectory() {
    std::string pattern = (fs::temp_directory_path() / "bench_readers.XXXXXX").string();
    if (!mkdtemp(pattern.data())) throw std::runtime_error("cannot create a temporary directory");
    path_ = pattern;
  }
  ~TemporaryDirectory() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

std::vector<Row> robustness_rows(const Format& format) {
  std::vector<Row> rows;
  for (const Candidate& candidate : format.candidates) {
    Row row{&candidate, {}, {}};
    for (const Hostile& hostile : format.hostile)
      row.verdicts.push_back(isolated_verdict(candidate.read, std::string(MESHLOD_MALFORMED_DIR) + "/" + hostile.file));
    rows.push_back(std::move(row));
  }
  return rows;
}

// All formats, or those named on the command line ("PLY", "OFF", ...).
std::vector<Format> chosen_formats(const std::string& data, const std::string& temporary,
                                   const std::vector<std::string>& names) {
  std::vector<Format> all = {ply_format(data), obj_format(data), glb_format(data), stl_format(temporary),
                             off_format(temporary)};
  if (names.empty()) return all;
  std::vector<Format> chosen;
  for (Format& format : all)
    if (std::find(names.begin(), names.end(), format.name) != names.end()) chosen.push_back(std::move(format));
  if (chosen.empty()) throw std::runtime_error("no such format; expected PLY, OBJ, GLB, STL or OFF");
  return chosen;
}

int run(const std::string& output, const std::vector<std::string>& format_names) {
  quiet_libraries();
  const std::string data = MESHLOD_SHARED_DATA_DIR;
  TemporaryDirectory temporary;
  std::vector<Format> formats = chosen_formats(data, temporary.path(), format_names);

  // Hostile files first, while this process has started no threads: fork() copies only the
  // calling thread, and a lock held by another one would hang the child.
  std::vector<std::vector<Row>> rows;
  for (const Format& format : formats) {
    std::cerr << "bench_readers: " << format.name << ": hostile files\n";
    rows.push_back(robustness_rows(format));
  }

  const size_t dragon_triangles = write_derived_files(data + "/stanford_dragon/dragon_vrip.ply", temporary.path());
  for (Format& format : formats)
    if (format.file_triangles == 0) format.file_triangles = dragon_triangles;

  const std::string load_before = load_average();
  std::vector<FormatResult> results;
  for (size_t f = 0; f < formats.size(); ++f) {
    std::cerr << "bench_readers: " << formats[f].name << ": timing " << kRuns << " repetitions\n";
    warm_page_cache(formats[f].path);
    const std::vector<Measurement> timings = time_candidates(formats[f].candidates, formats[f].path);
    for (size_t i = 0; i < timings.size(); ++i) rows[f][i].timing = timings[i];
    results.push_back({&formats[f], rows[f]});
    if (!results.back().with_role(Role::pipeline).timing.failure.empty())
      throw std::runtime_error("load_mesh failed on " + formats[f].path + ": " +
                               results.back().with_role(Role::pipeline).timing.failure);
  }

  std::ostringstream report;
  write_report(report, results, load_before, load_average());
  std::cout << report.str();
  if (!output.empty()) {
    std::ofstream file(output);
    file << report.str();
    if (!file) throw std::runtime_error("cannot write " + output);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // Without the shared scans there is nothing to measure; that is not a failure (exit 0).
  const std::string data = MESHLOD_SHARED_DATA_DIR;
  const std::vector<std::string> needed = {data, data + "/stanford_dragon/dragon_vrip.ply",
                                           data + "/stanford_armadillo_libigl/armadillo.obj",
                                           data + "/smithsonian_usnm1145291/usnm_1145291.glb"};
  for (const std::string& path : needed)
    if (!fs::exists(path)) {
      std::cout << "bench_readers: skipped: " << path
                << " not found (the benchmark reads the scans in ../shared/data)\n";
      return 0;
    }
  try {
    return run(argc > 1 ? argv[1] : "", std::vector<std::string>(argv + std::min(argc, 2), argv + argc));
  } catch (const std::exception& e) {
    std::cerr << "bench_readers: " << e.what() << "\n";
    return 1;
  }
}
