// Simplifier benchmark for the issue "meshlod's simplifier against its peers": on every scan in
// ../shared/data with at least 30k triangles, at ratios 0.1 and 0.01, meshlod::simplify runs
// side by side with meshopt_simplify, meshopt_simplifySloppy, CGAL edge_collapse (Lindstrom–Turk,
// Garland–Heckbert plane and triangle policies), OpenMesh's Decimater and VTK's
// vtkQuadricDecimation, at the same output triangle count. Each simplification runs in a forked
// child, which times it, measures its peak memory and measures the result's distance to the
// original with meshlod::measure_distance. The Markdown it writes is benchmarks/results/simplify.md
// (`make bench`), with a PNG chart of error against triangle count beside it.
//
// Usage: bench_simplify [output.md] [--quick] [--fit N] [--allow-topology-change] [MODEL...]
//   --quick  only bunny and dragon_vrip, at ratio 0.1 (MODEL names replace the models)
//   --fit N  meshlod's rows fit their vertices to the input for N rounds (SimplifyOptions::
//            fit_iterations, the CLI's --fit) inside the timed call
//   --allow-topology-change  meshlod's rows may close holes and drop small components
// The report is also printed to stdout. The chart needs an X display (Debian's VTK renders
// offscreen through X only): scripts/bench.sh runs this under xvfb-run when there is none.

// OpenMesh's VectorT default constructor leaves its coordinates uninitialized on purpose; GCC
// reports that as -Wmaybe-uninitialized once TriMesh's property arrays are inlined. The pragma
// must precede every include for that location to be covered.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "machine_info.h"
#include "meshlod/io.h"
#include "meshlod/metrics.h"
#include "meshlod/repair.h"
#include "meshlod/simplify.h"

#include <meshoptimizer.h>

#include <OpenMesh/Core/System/config.h>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_plane_policies.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_triangle_policies.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>
#include <CGAL/version.h>

#include <vtkAxis.h>
#include <vtkCellArray.h>
#include <vtkChartLegend.h>
#include <vtkChartXY.h>
#include <vtkContextScene.h>
#include <vtkContextView.h>
#include <vtkFloatArray.h>
#include <vtkIdTypeArray.h>
#include <vtkLogger.h>
#include <vtkNew.h>
#include <vtkOutputWindow.h>
#include <vtkPNGWriter.h>
#include <vtkPen.h>
#include <vtkPlot.h>
#include <vtkPlotPoints.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkQuadricDecimation.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>
#include <vtkVersion.h>
#include <vtkWindowToImageFilter.h>

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/version.h>

#include <fcntl.h>
#include <malloc.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

using meshlod::bench::cpu_model;
using meshlod::bench::load_average;
using meshlod::bench::PeakMemory;
using meshlod::bench::today;

namespace {

namespace fs = std::filesystem;

constexpr int kRuns = 3;                  // median of 3 for the fast tools
constexpr double kSlowMs = 5000;          // a tool slower than this runs once
constexpr double kCountTolerance = 0.01;  // the "same output triangle count (±1%)"
constexpr int kCalibrations = 10;         // attempts to bring a peer within the tolerance
// A peer stuck on a model stops instead of the run (CGAL's triangle policies looped forever on
// dragon_vrip_res2): 2 minutes plus 8 per million input triangles, several times what the
// slowest child (simplification, calibration and measuring) needs on a busy 2-core machine.
constexpr double kChildSeconds = 120, kChildSecondsPerTriangle = 480e-6;
constexpr double kAccuracyAim = 0.9;      // "aim for 10% better than the best"
constexpr double kAllCoresSpeedup = 1.6;  // all cores vs meshopt_simplify, largest model
constexpr double kBytesPerVertex = 160;   // peak working memory per input vertex
constexpr size_t kMinTriangles = 30000;   // the "at least 30k triangles"
const std::vector<double> kRatios = {0.1, 0.01};
const std::vector<std::string> kPlotted = {"dragon_vrip", "bunny"};

// ---------------------------------------------------------------------------------------------
// Inputs.

struct Model {
  std::string name;  // as the command line and the report name it
  std::string path;  // below ../shared/data
};

// Every scan in ../shared/data with at least 30k triangles (see its README). The Draco GLB is
// the same scan as usnm_1145291.glb and meshlod does not decode Draco.
std::vector<Model> all_models() {
  return {{"bunny", "stanford_bunny/bun_zipper.ply"},
          {"dragon_vrip", "stanford_dragon/dragon_vrip.ply"},
          {"dragon_vrip_res2", "stanford_dragon/dragon_vrip_res2.ply"},
          {"armadillo", "stanford_armadillo_libigl/armadillo.obj"},
          {"lucy", "stanford_lucy_100k/lucy.ply"},
          {"horse", "cyberware_horse/horse.ply"},
          {"angel", "ggg_angel/Angel.ply"},
          {"usnm_1145291", "smithsonian_usnm1145291/usnm_1145291.glb"},
          {"usnm_1145291_vcolor", "smithsonian_usnm1145291/usnm_1145291_vcolor_DERIVED.ply"}};
}

// A mesh of positions and triangles only, one wedge per position: the input every tool gets, so
// that all of them solve the same problem. Positions no triangle uses are left out.
meshlod::Mesh indexed_mesh(const std::vector<meshlod::Vec3f>& points, const std::vector<meshlod::Triangle>& triangles) {
  constexpr uint32_t kUnused = UINT32_MAX;
  std::vector<uint32_t> remap(points.size(), kUnused);
  meshlod::Mesh mesh;
  mesh.triangles.reserve(triangles.size());
  for (const meshlod::Triangle& t : triangles) {
    meshlod::Triangle out;
    for (int c = 0; c < 3; ++c) {
      if (remap[t[c]] == kUnused) {
        remap[t[c]] = static_cast<uint32_t>(mesh.positions.size());
        mesh.positions.push_back(points[t[c]]);
      }
      out[c] = remap[t[c]];
    }
    mesh.triangles.push_back(out);
  }
  mesh.wedge_position.resize(mesh.positions.size());
  for (uint32_t i = 0; i < mesh.wedge_position.size(); ++i) mesh.wedge_position[i] = i;
  return mesh;
}

meshlod::Mesh geometry_only(const meshlod::Mesh& mesh) {
  std::vector<meshlod::Triangle> triangles(mesh.triangles.size());
  for (size_t t = 0; t < triangles.size(); ++t) triangles[t] = mesh.position_triangle(t);
  return indexed_mesh(mesh.positions, triangles);
}

bool has_attributes(const meshlod::Mesh& mesh) {
  return mesh.has_normals() || mesh.has_uvs(0) || mesh.has_uvs(1) || mesh.has_colors() ||
         mesh.wedge_count() != mesh.positions.size();
}

// FNV-1a over the output's geometry: equal hashes mean identical output, which is how the two
// meshlod runs show the promised "same output for any thread count".
uint64_t geometry_hash(const meshlod::Mesh& mesh) {
  uint64_t hash = 1469598103934665603ull;
  auto mix = [&hash](const void* data, size_t bytes) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) hash = (hash ^ p[i]) * 1099511628211ull;
  };
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int c = 0; c < 3; ++c) mix(mesh.corner_position(t, c).data(), 3 * sizeof(float));
  return hash;
}

// ---------------------------------------------------------------------------------------------
// Tools. Each one builds its own structure from the input outside the timed region, then
// simplify() is the timed call, then output() converts the result back for measuring.

class Simplification {
 public:
  virtual ~Simplification() = default;
  virtual void simplify() = 0;
  virtual meshlod::Mesh output() = 0;
  // Triangles in the tool's own structure: a peer that cannot represent a face drops it.
  virtual size_t input_triangles() const = 0;
};

// The input and the triangle count to ask for.
using Factory = std::function<std::unique_ptr<Simplification>(const meshlod::Mesh& input, size_t request)>;

// SimplifyOptions::fit_iterations and allow_topology_change of every meshlod row (--fit,
// --allow-topology-change), set once before any row runs.
int fit_iterations = 0;
bool allow_topology_change = false;

class MeshlodSimplification : public Simplification {
 public:
  // The copy is meshlod's "own structure", made before the clock like every peer's (the CLI
  // repairs the mesh it loaded in place).
  MeshlodSimplification(const meshlod::Mesh& input, size_t request, bool one_thread) : mesh_(input) {
    options_.target_triangles = request;
    options_.fit_iterations = fit_iterations;
    options_.allow_topology_change = allow_topology_change;
    if (one_thread) limit_.emplace(tbb::global_control::max_allowed_parallelism, 1);
  }
  // The repair the CLI runs first (dropping duplicate faces, splitting non-manifold spots)
  // is part of the timed call.
  void simplify() override {
    meshlod::repair_mesh(mesh_);
    result_ = meshlod::simplify(mesh_, options_);
  }
  meshlod::Mesh output() override { return std::move(result_.mesh); }
  size_t input_triangles() const override { return mesh_.triangles.size(); }

 private:
  meshlod::Mesh mesh_;
  meshlod::SimplifyOptions options_;
  std::optional<tbb::global_control> limit_;  // for this object's lifetime: its worker threads and the call
  meshlod::SimplifyResult result_;
};

class MeshoptSimplification : public Simplification {
 public:
  MeshoptSimplification(const meshlod::Mesh& input, size_t request, bool sloppy)
      : request_(request), sloppy_(sloppy), input_triangles_(input.triangles.size()) {
    for (const meshlod::Vec3f& p : input.positions) coordinates_.insert(coordinates_.end(), {p.x(), p.y(), p.z()});
    for (const meshlod::Triangle& t : input.triangles) indices_.insert(indices_.end(), t.begin(), t.end());
  }
  // The destination buffer is allocated in the call (and so counts in its time and memory):
  // meshopt needs one as large as the input index buffer.
  void simplify() override {
    result_.assign(indices_.size(), 0);
    const size_t vertices = coordinates_.size() / 3;
    const size_t target = request_ * 3;
    const float unbounded = 1.0f;  // relative to the mesh extent: no error bound
    const size_t count =
        sloppy_ ? meshopt_simplifySloppy(result_.data(), indices_.data(), indices_.size(), coordinates_.data(),
                                         vertices, 3 * sizeof(float), target, unbounded, nullptr)
                : meshopt_simplify(result_.data(), indices_.data(), indices_.size(), coordinates_.data(), vertices,
                                   3 * sizeof(float), target, unbounded, 0, nullptr);
    result_.resize(count);
  }
  meshlod::Mesh output() override {
    std::vector<meshlod::Vec3f> points;
    for (size_t i = 0; i < coordinates_.size(); i += 3)
      points.emplace_back(coordinates_[i], coordinates_[i + 1], coordinates_[i + 2]);
    std::vector<meshlod::Triangle> triangles;
    for (size_t i = 0; i + 2 < result_.size(); i += 3)
      triangles.push_back({result_[i], result_[i + 1], result_[i + 2]});
    return indexed_mesh(points, triangles);
  }
  size_t input_triangles() const override { return input_triangles_; }

 private:
  size_t request_;
  bool sloppy_;
  size_t input_triangles_;
  std::vector<float> coordinates_;
  std::vector<unsigned int> indices_;
  std::vector<unsigned int> result_;
};

using CgalKernel = CGAL::Simple_cartesian<double>;
using CgalMesh = CGAL::Surface_mesh<CgalKernel::Point_3>;
namespace SMS = CGAL::Surface_mesh_simplification;

// CGAL 5.5's Count_stop_predicate counts edges, and on a mesh with holes the edge count does not
// fix the face count; Surface_mesh counts its live faces in O(1), so the stop is on faces.
class FaceCountStop {
 public:
  FaceCountStop(const CgalMesh& mesh, size_t target) : mesh_(&mesh), target_(target) {}
  template <typename Cost, typename Profile>
  bool operator()(const Cost&, const Profile&, std::size_t, std::size_t) const {
    return mesh_->number_of_faces() <= target_;
  }

 private:
  const CgalMesh* mesh_;
  size_t target_;
};

enum class CgalPolicy { lindstrom_turk, gh_plane, gh_triangle };

class CgalSimplification : public Simplification {
 public:
  CgalSimplification(const meshlod::Mesh& input, size_t request, CgalPolicy policy)
      : request_(request), policy_(policy) {
    namespace PMP = CGAL::Polygon_mesh_processing;
    std::vector<CgalKernel::Point_3> points;
    for (const meshlod::Vec3f& p : input.positions) points.emplace_back(p.x(), p.y(), p.z());
    std::vector<std::array<size_t, 3>> polygons;
    for (const meshlod::Triangle& t : input.triangles) polygons.push_back({t[0], t[1], t[2]});
    // Surface_mesh must be manifold: orienting the soup first duplicates the points of
    // non-manifold edges and vertices, so that no face of a raw scan is lost.
    if (!PMP::is_polygon_soup_a_polygon_mesh(polygons)) PMP::orient_polygon_soup(points, polygons);
    PMP::polygon_soup_to_polygon_mesh(points, polygons, mesh_);
    input_triangles_ = mesh_.number_of_faces();
  }
  void simplify() override {
    const FaceCountStop stop(mesh_, request_);
    switch (policy_) {
      case CgalPolicy::lindstrom_turk:
        SMS::edge_collapse(mesh_, stop);  // Lindstrom–Turk cost and placement are the defaults
        break;
      case CgalPolicy::gh_plane: {
        SMS::GarlandHeckbert_plane_policies<CgalMesh, CgalKernel> gh(mesh_);
        SMS::edge_collapse(mesh_, stop, CGAL::parameters::get_cost(gh.get_cost()).get_placement(gh.get_placement()));
        break;
      }
      case CgalPolicy::gh_triangle: {
        SMS::GarlandHeckbert_triangle_policies<CgalMesh, CgalKernel> gh(mesh_);
        SMS::edge_collapse(mesh_, stop, CGAL::parameters::get_cost(gh.get_cost()).get_placement(gh.get_placement()));
        break;
      }
    }
  }
  meshlod::Mesh output() override {
    std::vector<meshlod::Vec3f> points(mesh_.num_vertices());  // indexed by vertex index, removed ones too
    for (CgalMesh::Vertex_index v : mesh_.vertices()) {
      const CgalKernel::Point_3& p = mesh_.point(v);
      points[v.idx()] = meshlod::Vec3f(float(p.x()), float(p.y()), float(p.z()));
    }
    std::vector<meshlod::Triangle> triangles;
    for (CgalMesh::Face_index f : mesh_.faces()) {
      meshlod::Triangle t;
      int corner = 0;
      for (CgalMesh::Vertex_index v : CGAL::vertices_around_face(mesh_.halfedge(f), mesh_))
        if (corner < 3) t[corner++] = static_cast<uint32_t>(v.idx());
      triangles.push_back(t);
    }
    return indexed_mesh(points, triangles);
  }
  size_t input_triangles() const override { return input_triangles_; }

 private:
  CgalMesh mesh_;
  size_t request_;
  CgalPolicy policy_;
  size_t input_triangles_ = 0;
};

using OmMesh = OpenMesh::TriMesh_ArrayKernelT<>;

class OpenMeshSimplification : public Simplification {
 public:
  OpenMeshSimplification(const meshlod::Mesh& input, size_t request) : request_(request) {
    std::vector<OmMesh::VertexHandle> vertices;
    for (const meshlod::Vec3f& p : input.positions)
      vertices.push_back(mesh_.add_vertex(OmMesh::Point(p.x(), p.y(), p.z())));
    for (const meshlod::Triangle& t : input.triangles) {
      // A face OpenMesh refuses (non-manifold edge or vertex) gets its own copies of its
      // vertices, as OpenMesh's own readers do, so that no triangle is lost.
      if (mesh_.add_face(vertices[t[0]], vertices[t[1]], vertices[t[2]]).is_valid()) continue;
      std::array<OmMesh::VertexHandle, 3> copies;
      for (int c = 0; c < 3; ++c) copies[c] = mesh_.add_vertex(mesh_.point(vertices[t[c]]));
      mesh_.add_face(copies[0], copies[1], copies[2]);
    }
    input_triangles_ = mesh_.n_faces();
  }
  // Setting up the decimater computes the quadrics: part of the simplification.
  void simplify() override {
    decimater_ = std::make_unique<Decimater>(mesh_);
    Quadric quadric;
    NormalFlipping flipping;
    decimater_->add(quadric);
    decimater_->add(flipping);
    decimater_->module(quadric).unset_max_err();  // priority only, no error bound
    decimater_->initialize();
    decimater_->decimate_to_faces(0, request_);
  }
  meshlod::Mesh output() override {
    mesh_.garbage_collection();
    std::vector<meshlod::Vec3f> points;
    for (const OmMesh::VertexHandle v : mesh_.vertices()) {
      const OmMesh::Point& p = mesh_.point(v);
      points.emplace_back(p[0], p[1], p[2]);
    }
    std::vector<meshlod::Triangle> triangles;
    for (const OmMesh::FaceHandle f : mesh_.faces()) {
      meshlod::Triangle t;
      int corner = 0;
      for (const OmMesh::VertexHandle v : mesh_.fv_range(f))
        if (corner < 3) t[corner++] = static_cast<uint32_t>(v.idx());
      triangles.push_back(t);
    }
    return indexed_mesh(points, triangles);
  }
  size_t input_triangles() const override { return input_triangles_; }

 private:
  using Decimater = OpenMesh::Decimater::DecimaterT<OmMesh>;
  using Quadric = OpenMesh::Decimater::ModQuadricT<OmMesh>::Handle;
  using NormalFlipping = OpenMesh::Decimater::ModNormalFlippingT<OmMesh>::Handle;
  OmMesh mesh_;
  size_t request_;
  size_t input_triangles_ = 0;
  std::unique_ptr<Decimater> decimater_;  // freed after the clock stops
};

class VtkSimplification : public Simplification {
 public:
  VtkSimplification(const meshlod::Mesh& input, size_t request) {
    vtkNew<vtkPoints> points;
    points->SetDataTypeToFloat();
    points->SetNumberOfPoints(static_cast<vtkIdType>(input.positions.size()));
    for (size_t i = 0; i < input.positions.size(); ++i) {
      const meshlod::Vec3f& p = input.positions[i];
      points->SetPoint(static_cast<vtkIdType>(i), p.x(), p.y(), p.z());
    }
    vtkNew<vtkIdTypeArray> offsets, connectivity;
    for (size_t t = 0; t <= input.triangles.size(); ++t) offsets->InsertNextValue(static_cast<vtkIdType>(3 * t));
    for (const meshlod::Triangle& t : input.triangles)
      for (uint32_t v : t) connectivity->InsertNextValue(v);
    vtkNew<vtkCellArray> cells;
    cells->SetData(offsets, connectivity);
    input_->SetPoints(points);
    input_->SetPolys(cells);
    reduction_ = 1.0 - double(request) / double(input.triangles.size());
  }
  void simplify() override {
    decimation_->SetInputData(input_);
    decimation_->SetTargetReduction(reduction_);
    decimation_->Update();
  }
  meshlod::Mesh output() override {
    vtkPolyData* out = decimation_->GetOutput();
    std::vector<meshlod::Vec3f> points(static_cast<size_t>(out->GetNumberOfPoints()));
    for (size_t i = 0; i < points.size(); ++i) {
      double p[3];
      out->GetPoint(static_cast<vtkIdType>(i), p);
      points[i] = meshlod::Vec3f(float(p[0]), float(p[1]), float(p[2]));
    }
    std::vector<meshlod::Triangle> triangles;
    vtkCellArray* polys = out->GetPolys();
    vtkIdType size = 0;
    const vtkIdType* ids = nullptr;
    for (polys->InitTraversal(); polys->GetNextCell(size, ids);)
      if (size == 3)
        triangles.push_back(
            {static_cast<uint32_t>(ids[0]), static_cast<uint32_t>(ids[1]), static_cast<uint32_t>(ids[2])});
    return indexed_mesh(points, triangles);
  }
  size_t input_triangles() const override { return static_cast<size_t>(input_->GetNumberOfPolys()); }

 private:
  vtkNew<vtkPolyData> input_;
  vtkNew<vtkQuadricDecimation> decimation_;
  double reduction_ = 0;
};

// How a row takes part in the verdicts.
enum class Role {
  meshlod_one_thread,  // accuracy, 1-thread speed and memory verdicts
  meshlod_all_cores,   // all-cores speed and memory verdicts
  meshlod_attributes,  // meshlod on the mesh as loaded, seams and attributes kept: shown only
  reference,           // meshopt_simplify: the speed and memory reference, and a peer
  peer,                // in "the best of" the issue lists
  extra_peer,          // shown, not a contender (meshopt_simplifySloppy is not in the list)
};

struct Tool {
  std::string name;
  std::string what;
  Role role;
  Factory make;
  bool uses_loaded_mesh = false;  // meshlod_attributes: the mesh as loaded, not the geometry
};

bool is_meshlod(Role role) {
  return role == Role::meshlod_one_thread || role == Role::meshlod_all_cores || role == Role::meshlod_attributes;
}
bool is_contender(Role role) {
  return role == Role::reference || role == Role::peer;
}

std::vector<Tool> all_tools() {
  auto meshlod = [](bool one_thread) {
    return [one_thread](const meshlod::Mesh& m, size_t n) {
      return std::make_unique<MeshlodSimplification>(m, n, one_thread);
    };
  };
  auto meshopt = [](bool sloppy) {
    return [sloppy](const meshlod::Mesh& m, size_t n) { return std::make_unique<MeshoptSimplification>(m, n, sloppy); };
  };
  auto cgal = [](CgalPolicy policy) {
    return [policy](const meshlod::Mesh& m, size_t n) { return std::make_unique<CgalSimplification>(m, n, policy); };
  };
  return {
      {"meshlod 1 thread",
       "`meshlod::repair_mesh` (in place, on a copy made before the clock), then `meshlod::simplify`, TBB limited to 1 "
       "thread",
       Role::meshlod_one_thread, meshlod(true)},
      {"meshlod all cores",
       "`meshlod::repair_mesh` (in place, on a copy made before the clock), then `meshlod::simplify`, all cores",
       Role::meshlod_all_cores, meshlod(false)},
      {"meshlod with attributes", "`meshlod::simplify` on the mesh as loaded (seams and attributes kept), all cores",
       Role::meshlod_attributes, meshlod(false), true},
      {"meshopt", "`meshopt_simplify`, target_error 1 (unbounded)", Role::reference, meshopt(false)},
      {"meshopt_sloppy",
       "`meshopt_simplifySloppy`, target_error 1; its counts come in steps (on the bunny at 0.1, 6,831 or 7,172 "
       "triangles for every request from 6,945 to 7,299), so it cannot always land within ±1%: the closest count "
       "found is kept",
       Role::extra_peer, meshopt(true)},
      {"cgal_lt", "CGAL `edge_collapse`, Lindstrom–Turk (default policies)", Role::peer,
       cgal(CgalPolicy::lindstrom_turk)},
      {"cgal_gh_plane", "CGAL `edge_collapse`, `GarlandHeckbert_plane_policies`", Role::peer,
       cgal(CgalPolicy::gh_plane)},
      {"cgal_gh_tri", "CGAL `edge_collapse`, `GarlandHeckbert_triangle_policies`", Role::peer,
       cgal(CgalPolicy::gh_triangle)},
      {"openmesh", "OpenMesh `DecimaterT`, ModQuadric (no error bound) + ModNormalFlipping", Role::peer,
       [](const meshlod::Mesh& m, size_t n) { return std::make_unique<OpenMeshSimplification>(m, n); }},
      {"vtk", "`vtkQuadricDecimation`, SetTargetReduction", Role::peer,
       [](const meshlod::Mesh& m, size_t n) { return std::make_unique<VtkSimplification>(m, n); }},
  };
}

// ---------------------------------------------------------------------------------------------
// Measuring one tool, in a forked child.

class Stopwatch {
 public:
  double ms() const { return std::chrono::duration<double, std::milli>(Clock::now() - start_).count(); }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_ = Clock::now();
};

// What a child reports through its pipe: plain data only.
struct Outcome {
  char failure[256] = {};
  size_t request = 0;  // the triangle count asked for (peers: after calibration)
  size_t tool_input_triangles = 0;
  size_t output_triangles = 0;
  bool counts_varied = false;  // the runs did not all give the same triangle count
  int runs = 0;
  double ms[kRuns] = {};  // each call on memory returned to the system first (see attempt)
  int warm_runs = 0;
  double warm_ms[kRuns] = {};  // each call right after another, on the heap it left
  // The largest over the measured calls, which follow a warm-up (see warm_up).
  double peak_bytes = 0;
  double warm_up_peak_bytes = 0, warm_up_paged_in_bytes = 0;
  double measured_paged_in_bytes = 0;       // the most code a measured call paged in (within its peak)
  double hausdorff = 0, mean = 0, rms = 0;  // % of the original's diagonal
  uint64_t output_hash = 0;
  bool errors_reused = false;  // the output equals an earlier row's, whose errors it takes
  double child_seconds = 0;    // the whole child, calibration and measuring included

  double median_ms() const { return median(ms, runs); }
  double median_warm_ms() const { return median(warm_ms, warm_runs); }
  static double median(const double* times, int count) {
    std::vector<double> sorted(times, times + count);
    std::sort(sorted.begin(), sorted.end());
    return count ? sorted[count / 2] : std::nan("");
  }
  bool ok() const { return failure[0] == '\0'; }
};
static_assert(std::is_trivially_copyable_v<Outcome>, "an Outcome goes through a pipe as bytes");

bool within_tolerance(size_t count, size_t target) {
  return std::abs(double(count) - double(target)) <= kCountTolerance * double(target);
}

struct CallMemory {
  double peak_bytes = 0;
  double paged_in_bytes = 0;  // file-backed pages brought in, within peak_bytes
};

struct Attempt {
  double ms = 0;
  CallMemory memory;
  meshlod::Mesh output;
  size_t tool_input_triangles = 0;
};

// TBB starts its worker threads, and glibc their malloc arenas, on the first parallel call: that
// is process start-up, so it happens before the memory baseline (within the thread limit, if any).
void start_worker_threads() {
  tbb::parallel_for(0, 1024, [](int) {
    void* scratch = std::malloc(256);  // the volatile write keeps the compiler from eliding it
    static_cast<volatile char*>(scratch)[0] = 1;
    std::free(scratch);
    std::this_thread::sleep_for(std::chrono::microseconds(20));
  });
}

// With `measure_memory`, the call starts on memory returned to the system (PeakMemory trims the
// heap), so it also pays for the pages it touches first; without, on the heap as the last call
// left it.
Attempt attempt(const Tool& tool, const meshlod::Mesh& input, size_t request, bool measure_memory = true) {
  std::unique_ptr<Simplification> run = tool.make(input, request);
  start_worker_threads();
  Attempt a;
  a.tool_input_triangles = run->input_triangles();
  {
    std::optional<PeakMemory> memory;
    if (measure_memory) memory.emplace();
    const Stopwatch watch;
    run->simplify();
    a.ms = watch.ms();
    if (memory) a.memory = {memory->increase(), memory->files_paged_in()};
  }
  a.output = run->output();
  return a;
}

// Peers are asked again until their output is within the tolerance of the target: first with
// the request scaled by how far they landed, then by bisection once one request is known to give
// too few triangles and another too many. meshlod is asked for the target once, as a user would.
// Returns the attempt closest to the target and sets `request` to what produced it.
Attempt calibrated_attempt(const Tool& tool, const meshlod::Mesh& input, size_t target, size_t& request) {
  const auto miss = [target](const Attempt& a) { return std::abs(double(a.output.triangles.size()) - double(target)); };
  request = target;
  Attempt best = attempt(tool, input, request);
  if (is_meshlod(tool.role)) return best;
  size_t last_request = request, last_count = best.output.triangles.size();
  size_t too_few = 0, too_many = SIZE_MAX;  // requests known to undershoot and overshoot
  for (int i = 1; i < kCalibrations && !within_tolerance(last_count, target) && last_count > 0; ++i) {
    (last_count < target ? too_few : too_many) = last_request;
    size_t next = size_t(std::llround(double(last_request) * double(target) / double(last_count)));
    if (too_few > 0 && too_many != SIZE_MAX) next = too_few + (too_many - too_few) / 2;
    if (next <= too_few || next >= too_many) break;  // no request left between the two
    Attempt a = attempt(tool, input, next);
    const size_t count = a.output.triangles.size();
    if (miss(a) < miss(best)) best = std::move(a), request = next;
    // Still above a smaller request than before: the tool stops on its own limits, and asking for
    // fewer triangles again would not help. (Sloppy's counts come in steps, so a repeated count
    // below the request only means the step is not reached yet.)
    if (count == last_count && count > next && next < last_request) break;
    last_request = next, last_count = count;
  }
  return best;
}

// One tool on one model at one ratio.
struct Job {
  const Tool* tool;
  const meshlod::Mesh* original;  // the geometry every tool gets
  const meshlod::Mesh* loaded;    // as loaded, for meshlod_attributes
  size_t target;
  std::vector<Outcome> earlier;  // this case's rows so far
};

// Measuring the distance takes far longer than most simplifications; an output identical to an
// earlier row's (meshlod's two thread counts) takes that row's errors.
void measure_errors(Outcome& out, const Job& job, const meshlod::Mesh& output) {
  for (const Outcome& e : job.earlier)
    if (e.ok() && e.output_hash == out.output_hash && e.output_triangles == out.output_triangles) {
      out.hausdorff = e.hausdorff, out.mean = e.mean, out.rms = e.rms, out.errors_reused = true;
      return;
    }
  const meshlod::SurfaceDistance d = meshlod::measure_distance(*job.original, output);
  out.hausdorff = d.percent(d.symmetric.max);
  out.mean = d.percent(d.symmetric.mean);
  out.rms = d.percent(std::max(d.a_to_b.stats.rms, d.b_to_a.stats.rms));
}

// A tool's first call in a process also pays for what happens once per process: its code paged
// in from its binary (RssFile grows by 0.1-2.3 MB in that call), static tables, the deeper
// stacks and caches of its threads. That is not working memory, which grows with the input:
// each child first has its tool simplify, by half, a patch of the first faces of the mesh it
// is given (with their wedges and attributes), unmeasured but for the notes, then measures its
// calls on the whole mesh.
constexpr size_t kWarmUpTriangles = 2000;

CallMemory warm_up(const Tool& tool, const meshlod::Mesh& input) {
  meshlod::Mesh patch;
  patch.materials = input.materials;
  std::unordered_map<uint32_t, uint32_t> new_position, new_wedge;  // a few thousand entries
  for (size_t t = 0; t < std::min(kWarmUpTriangles, input.triangles.size()); ++t) {
    meshlod::Triangle triangle = input.triangles[t];
    for (uint32_t& w : triangle) {
      const auto [p, new_p] = new_position.try_emplace(input.wedge_position[w], uint32_t(patch.positions.size()));
      if (new_p) patch.positions.push_back(input.positions[p->first]);
      const auto [q, new_w] = new_wedge.try_emplace(w, uint32_t(patch.wedge_position.size()));
      if (new_w) {
        patch.wedge_position.push_back(p->second);
        if (input.has_normals()) patch.normals.push_back(input.normals[w]);
        for (int s = 0; s < 2; ++s)
          if (input.has_uvs(s)) patch.uvs[s].push_back(input.uvs[s][w]);
        if (input.has_colors()) patch.colors.push_back(input.colors[w]);
      }
      w = q->second;
    }
    patch.triangles.push_back(triangle);
    if (!input.triangle_material.empty()) patch.triangle_material.push_back(input.triangle_material[t]);
  }
  try {
    return attempt(tool, patch, patch.triangles.size() / 2).memory;
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("warm-up: ") + e.what());
  }
}

void fill_outcome(Outcome& out, const Job& job) {
  const Tool& tool = *job.tool;
  const meshlod::Mesh& input = tool.uses_loaded_mesh ? *job.loaded : *job.original;
  const CallMemory warm = warm_up(tool, input);
  out.warm_up_peak_bytes = warm.peak_bytes;
  out.warm_up_paged_in_bytes = warm.paged_in_bytes;
  Attempt first = calibrated_attempt(tool, input, job.target, out.request);
  out.tool_input_triangles = first.tool_input_triangles;
  out.ms[0] = first.ms;
  out.peak_bytes = first.memory.peak_bytes;
  out.measured_paged_in_bytes = first.memory.paged_in_bytes;
  out.runs = 1;
  meshlod::Mesh output = std::move(first.output);
  for (; out.runs < kRuns && out.ms[0] <= kSlowMs; ++out.runs) {
    Attempt a = attempt(tool, input, out.request);
    out.ms[out.runs] = a.ms;
    out.peak_bytes = std::max(out.peak_bytes, a.memory.peak_bytes);
    out.measured_paged_in_bytes = std::max(out.measured_paged_in_bytes, a.memory.paged_in_bytes);
    if (a.output.triangles.size() != output.triangles.size()) out.counts_varied = true;
  }
  // Calls on a warm heap, as in a process that simplifies one mesh after another: a tool then
  // reuses pages the last call touched, where each call above paid for touching its pages
  // first (on the bunny at 10%, in a driver on 2026-12-25, meshopt took 18 ms warm and 32 ms
  // with the heap trimmed before each call; meshlod on one thread 193 and 195 ms). glibc would
  // still hand large blocks back to the system (mmap'd ones on free, the heap's top above a
  // threshold): fixed thresholds keep blocks up to 32 MiB, and an unmeasured call first
  // touches the pages the measured ones reuse. No memory is measured after this.
  if (out.ms[0] <= kSlowMs) {
    if (!mallopt(M_MMAP_THRESHOLD, 32 << 20) || !mallopt(M_TRIM_THRESHOLD, INT_MAX))  // 32 MiB: glibc's largest
      throw std::runtime_error("mallopt refused the warm runs' thresholds");
    attempt(tool, input, out.request, false);
    for (; out.warm_runs < kRuns; ++out.warm_runs) {
      const Attempt a = attempt(tool, input, out.request, false);
      out.warm_ms[out.warm_runs] = a.ms;
      if (a.output.triangles.size() != output.triangles.size()) out.counts_varied = true;
    }
  }
  out.output_triangles = output.triangles.size();
  out.output_hash = geometry_hash(output);
  measure_errors(out, job, output);
}

void write_all(int fd, const void* data, size_t bytes) {
  const auto* p = static_cast<const char*>(data);
  while (bytes > 0) {
    const ssize_t n = write(fd, p, bytes);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    p += n, bytes -= size_t(n);
  }
}

// Reads until `bytes` arrived or the writer is gone; returns how many arrived.
size_t read_all(int fd, void* data, size_t bytes) {
  auto* p = static_cast<char*>(data);
  size_t received = 0;
  while (received < bytes) {
    const ssize_t n = read(fd, p + received, bytes - received);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    received += size_t(n);
  }
  return received;
}

unsigned child_seconds(const meshlod::Mesh& input) {
  return unsigned(kChildSeconds + kChildSecondsPerTriangle * double(input.triangles.size()));
}

[[noreturn]] void run_child(int fd, const Job& job) {
  // The peers' progress chatter would garble the report on stdout.
  const int null = open("/dev/null", O_WRONLY);
  dup2(null, STDOUT_FILENO);
  alarm(child_seconds(*job.original));
  const Stopwatch watch;
  Outcome out;
  try {
    fill_outcome(out, job);
  } catch (const std::exception& e) {
    std::snprintf(out.failure, sizeof out.failure, "%s", e.what());
  }
  out.child_seconds = watch.ms() / 1000;
  write_all(fd, &out, sizeof out);
  _exit(0);  // no atexit handlers or stream flushes inherited from the parent
}

std::string signal_name(int signal) {
  const char* abbreviation = sigabbrev_np(signal);  // glibc: "SEGV" for SIGSEGV
  return abbreviation ? std::string("SIG") + abbreviation : "signal " + std::to_string(signal);
}

// Runs the tool in a child: a crash, a hang or a runaway allocation in a peer is recorded as
// that tool's failure. The parent never starts a thread (TBB and Embree run in the children
// only), so every child starts with a working TBB.
Outcome isolated(const Job& job) {
  Outcome out;
  int fds[2];
  if (pipe(fds) != 0) {
    std::snprintf(out.failure, sizeof out.failure, "pipe failed");
    return out;
  }
  std::cout.flush();
  std::cerr.flush();
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    run_child(fds[1], job);
  }
  close(fds[1]);
  const size_t received = pid > 0 ? read_all(fds[0], &out, sizeof out) : 0;
  close(fds[0]);
  int status = 0;
  if (pid > 0)
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
  if (pid < 0)
    std::snprintf(out.failure, sizeof out.failure, "fork failed");
  else if (WIFSIGNALED(status))
    std::snprintf(out.failure, sizeof out.failure, "%s",
                  (WTERMSIG(status) == SIGALRM ? "timeout after " + std::to_string(child_seconds(*job.original)) + " s"
                                               : "crashed (" + signal_name(WTERMSIG(status)) + ")")
                      .c_str());
  else if (received != sizeof out)
    std::snprintf(out.failure, sizeof out.failure, "exited (code %d) without a result", WEXITSTATUS(status));
  return out;
}

// ---------------------------------------------------------------------------------------------
// Results and verdicts.

struct Row {
  const Tool* tool;
  Outcome outcome;
  size_t target = 0;
  bool on_target() const { return outcome.ok() && within_tolerance(outcome.output_triangles, target); }
};

struct Case {
  std::string model;
  size_t input_vertices = 0, input_triangles = 0;
  double ratio = 0;
  size_t target = 0;
  std::vector<Row> rows;

  const Row* with_role(Role role) const {
    for (const Row& row : rows)
      if (row.tool->role == role) return &row;
    return nullptr;
  }
  // The contender with the smallest value among those that reached the target count.
  const Row* best_peer(double Outcome::*metric) const {
    const Row* best = nullptr;
    for (const Row& row : rows)
      if (is_contender(row.tool->role) && row.on_target() && (!best || row.outcome.*metric < best->outcome.*metric))
        best = &row;
    return best;
  }
  double bytes_per_vertex(const Row& row) const { return row.outcome.peak_bytes / double(input_vertices); }
};

struct Verdict {
  Verdict(std::string cell, int pass, std::string detail = "")
      : cell(std::move(cell)), pass(pass), detail(std::move(detail)) {}
  std::string cell;    // what the summary shows
  int pass;            // 1 pass, 0 FAIL, -1 not a target here
  std::string detail;  // the numbers behind it
};

std::string fixed(double value, int decimals) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(decimals) << value;
  return s.str();
}

std::string with_commas(size_t n) {
  std::string digits = std::to_string(n), out;
  for (size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

std::string joined(const std::vector<std::string>& parts, const std::string& separator) {
  std::string out;
  for (size_t i = 0; i < parts.size(); ++i) out += (i ? separator : "") + parts[i];
  return out;
}

std::string pct(double value) {
  return fixed(value, value < 0.1 ? 4 : 3);
}

std::string pass_text(bool pass) {
  return pass ? "pass" : "**FAIL**";
}

Verdict accuracy_verdict(const Case& c, double Outcome::*metric) {
  const Row* meshlod = c.with_role(Role::meshlod_one_thread);
  const Row* best = c.best_peer(metric);
  if (!meshlod || !meshlod->outcome.ok()) return {"**FAIL**: meshlod failed", 0};
  if (!best) return {"no peer reached the target count", -1};
  const double ratio = meshlod->outcome.*metric / (best->outcome.*metric);
  std::string cell = fixed(ratio, 2) + "× " + best->tool->name + " (" + pct(meshlod->outcome.*metric) + "% vs " +
                     pct(best->outcome.*metric) + "%)";
  if (!meshlod->on_target())
    return {"**FAIL**: meshlod stopped at " + with_commas(meshlod->outcome.output_triangles) +
                " triangles, outside ±1% of the target; " + cell,
            0};
  const bool pass = ratio <= 1.0;
  return {pass_text(pass) + " " + cell + (ratio <= kAccuracyAim ? ", aim met" : ", aim (≤0.90×) missed"), pass};
}

// Speed of a meshlod row against meshopt_simplify: `needed` = how many times faster it must be.
Verdict speed_verdict(const Case& c, Role role, double needed) {
  const Row* meshlod = c.with_role(role);
  const Row* meshopt = c.with_role(Role::reference);
  if (!meshlod || !meshopt) return {"–", -1};
  if (!meshlod->outcome.ok()) return {"**FAIL**: meshlod failed", 0};
  if (!meshopt->outcome.ok()) return {"meshopt failed", -1};
  // Both ways of calling must be fast enough: from a fresh heap and from a warm one.
  const double cold = meshopt->outcome.median_ms() / meshlod->outcome.median_ms();
  const double warm = meshopt->outcome.median_warm_ms() / meshlod->outcome.median_warm_ms();
  const bool pass = cold >= needed && !(warm < needed);  // a slow tool has no warm runs (NaN)
  std::string detail = fixed(cold, 2) + "× as fast (" + fixed(meshlod->outcome.median_ms(), 0) + " vs " +
                       fixed(meshopt->outcome.median_ms(), 0) + " ms)";
  if (!std::isnan(warm))
    detail += ", warm " + fixed(warm, 2) + "× (" + fixed(meshlod->outcome.median_warm_ms(), 0) + " vs " +
              fixed(meshopt->outcome.median_warm_ms(), 0) + " ms)";
  else
    detail += ", no warm runs (a call over " + fixed(kSlowMs / 1000, 0) + " s)";
  return {pass_text(pass) + " " + detail, pass, detail};
}

Verdict memory_verdict(const Case& c) {
  const Row* one = c.with_role(Role::meshlod_one_thread);
  const Row* all = c.with_role(Role::meshlod_all_cores);
  if (!one || !all || !one->outcome.ok() || !all->outcome.ok()) return {"**FAIL**: meshlod failed", 0};
  const double worst = std::max(c.bytes_per_vertex(*one), c.bytes_per_vertex(*all));
  const Row* meshopt = c.with_role(Role::reference);
  const std::string reference =
      meshopt && meshopt->outcome.ok() ? ", meshopt " + fixed(c.bytes_per_vertex(*meshopt), 0) : "";
  return {pass_text(worst <= kBytesPerVertex) + " " + fixed(c.bytes_per_vertex(*one), 0) + " / " +
              fixed(c.bytes_per_vertex(*all), 0) + " B/vertex" + reference,
          worst <= kBytesPerVertex};
}

// ---------------------------------------------------------------------------------------------
// Report.

std::string ratio_text(double ratio) {
  return fixed(ratio, ratio < 0.1 ? 2 : 1);
}

std::string notes(const Case& c, const Row& row) {
  const Outcome& o = row.outcome;
  if (!o.ok()) return std::string("**failed: ") + o.failure + "**";
  std::vector<std::string> parts;
  if (!row.on_target())
    parts.push_back("**" + fixed(100.0 * (double(o.output_triangles) / double(c.target) - 1.0), 1) +
                    "% off the target: not a contender**");
  if (o.request != c.target) parts.push_back("asked for " + with_commas(o.request));
  if (o.tool_input_triangles != c.input_triangles && !row.tool->uses_loaded_mesh)
    parts.push_back("its structure holds " + with_commas(o.tool_input_triangles) + " input triangles");
  if (o.counts_varied) parts.push_back("**the runs gave different counts**");
  if (o.errors_reused) parts.push_back("output identical to an earlier row's: errors taken from it");
  parts.push_back("warm-up " + fixed(o.warm_up_peak_bytes / 1e6, 1) + " MB, " +
                  fixed(o.warm_up_paged_in_bytes / 1e6, 1) + " MB of it code paged in; measured calls paged in " +
                  fixed(o.measured_paged_in_bytes / 1e6, 1) + " MB");
  return joined(parts, "; ");
}

void write_row(std::ostream& out, const Case& c, const Row& row) {
  const Outcome& o = row.outcome;
  out << "| " << ratio_text(c.ratio) << " | "
      << (is_meshlod(row.tool->role) ? "**" + row.tool->name + "**" : row.tool->name) << " | ";
  if (!o.ok()) {
    out << "– | – | – | – | – | – | – | – | – | – | – | – | – | " << notes(c, row) << " |\n";
    return;
  }
  const Row* meshopt = c.with_role(Role::reference);
  const Row* best = c.best_peer(&Outcome::hausdorff);
  const double ms = o.median_ms(), warm_ms = o.median_warm_ms();
  const auto milliseconds = [](double t) { return std::isnan(t) ? std::string("–") : fixed(t, t < 100 ? 1 : 0); };
  const bool has_meshopt = meshopt && meshopt->outcome.ok();
  const double meshopt_warm_ms = has_meshopt ? meshopt->outcome.median_warm_ms() : std::nan("");
  out << with_commas(o.output_triangles) << " | " << milliseconds(ms) << " | " << milliseconds(warm_ms) << " | "
      << o.runs << " | " << fixed(double(c.input_triangles) / (ms * 1e3), 2) << " | "
      << (has_meshopt ? fixed(ms / meshopt->outcome.median_ms(), 2) : "–") << " | "
      << (std::isnan(warm_ms) || std::isnan(meshopt_warm_ms) ? "–" : fixed(warm_ms / meshopt_warm_ms, 2)) << " | "
      << pct(o.hausdorff) << " | " << pct(o.mean) << " | " << pct(o.rms) << " | "
      << (best ? fixed(o.hausdorff / best->outcome.hausdorff, 2) : "–") << " | " << fixed(o.peak_bytes / 1e6, 1)
      << " | " << fixed(c.bytes_per_vertex(row), 0) << " | " << notes(c, row) << " |\n";
}

void write_model_table(std::ostream& out, const std::vector<const Case*>& cases) {
  const Case& first = *cases.front();
  out << "### " << first.model << ": " << with_commas(first.input_triangles) << " triangles, "
      << with_commas(first.input_vertices) << " vertices\n\n";
  out << "| ratio | tool | out tris | ms | warm ms | runs | input Mtri/s | × meshopt time | × meshopt warm | H max % | "
         "H mean % | RMS % | H vs best peer | peak MB | B/vertex | notes |\n";
  out << "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n";
  for (const Case* c : cases)
    for (const Row& row : c->rows) write_row(out, *c, row);
  out << "\n";
}

struct Tally {
  int pass = 0, fail = 0;
  void add(const Verdict& v) { v.pass == 1 ? ++pass : v.pass == 0 ? ++fail : 0; }
};

void write_summary(std::ostream& out, const std::vector<Case>& cases, const std::string& largest) {
  out << "| model | ratio | target tris | Hausdorff: meshlod / best peer | RMS: meshlod / best peer | "
         "1 thread vs meshopt (≥1×, cold and warm) | all cores vs meshopt (≥"
      << fixed(kAllCoresSpeedup, 1) << "×, cold and warm, largest model) | memory 1 thread / all cores (≤"
      << kBytesPerVertex << " B/vertex) |\n|---|---:|---:|---|---|---|---|---|\n";
  const std::vector<std::string> targets = {"Hausdorff ≤ best peer", "RMS ≤ best peer", "1 thread at least as fast",
                                            "all cores 1.6× as fast (largest model)", "memory ≤ 160 B/vertex"};
  std::map<std::string, Tally> tallies;
  int aims = 0, aim_cases = 0;
  for (const Case& c : cases) {
    const Verdict h = accuracy_verdict(c, &Outcome::hausdorff), rms = accuracy_verdict(c, &Outcome::rms);
    const Verdict one = speed_verdict(c, Role::meshlod_one_thread, 1.0);
    Verdict all = speed_verdict(c, Role::meshlod_all_cores, kAllCoresSpeedup);
    if (c.model != largest) all = {all.detail.empty() ? "–" : "not a target here: " + all.detail, -1, all.detail};
    const Verdict memory = memory_verdict(c);
    const std::vector<const Verdict*> verdicts = {&h, &rms, &one, &all, &memory};
    for (size_t i = 0; i < targets.size(); ++i) tallies[targets[i]].add(*verdicts[i]);
    for (const Verdict* v : {&h, &rms})
      if (v->pass >= 0) ++aim_cases, aims += v->cell.find("aim met") != std::string::npos;
    out << "| " << c.model << " | " << ratio_text(c.ratio) << " | " << with_commas(c.target) << " | " << h.cell << " | "
        << rms.cell << " | " << one.cell << " | " << all.cell << " | " << memory.cell << " |\n";
  }
  out << "\n";
  for (const std::string& target : targets) {
    const Tally& tally = tallies[target];
    out << "- **" << target << "**: " << (tally.fail == 0 ? "met" : "**not met**") << ", pass in " << tally.pass
        << " of " << tally.pass + tally.fail << " cases.\n";
  }
  out << "- **Aim** (errors 10% below the best peer's): met in " << aims << " of " << aim_cases << " comparisons.\n";
}

// What deserves a second look, one line per case: failures, counts off the target, runs that
// disagree, meshlod's thread counts disagreeing.
void write_observations(std::ostream& out, const std::vector<Case>& cases) {
  bool any = false;
  for (const Case& c : cases) {
    std::vector<std::string> failed, off, varied;
    for (const Row& row : c.rows) {
      const Outcome& o = row.outcome;
      if (!o.ok())
        failed.push_back(row.tool->name + " (" + o.failure + ")");
      else if (!row.on_target())
        off.push_back(row.tool->name + " " + with_commas(o.output_triangles));
      if (o.ok() && o.counts_varied) varied.push_back(row.tool->name);
    }
    std::vector<std::string> parts;
    const Row* one = c.with_role(Role::meshlod_one_thread);
    const Row* all = c.with_role(Role::meshlod_all_cores);
    if (one && all && one->outcome.ok() && all->outcome.ok() && one->outcome.output_hash != all->outcome.output_hash)
      parts.push_back(
          "**meshlod's output differs between 1 thread and all cores**, although simplify.h promises "
          "the same output for any thread count");
    if (!failed.empty()) parts.push_back("**failed**: " + joined(failed, ", "));
    if (!off.empty())
      parts.push_back("outside ±1% of the target (contenders among them are left out of the best peer): " +
                      joined(off, ", "));
    if (!varied.empty()) parts.push_back("different counts between runs: " + joined(varied, ", "));
    if (parts.empty()) continue;
    any = true;
    out << "- " << c.model << " at " << ratio_text(c.ratio) << " (target " << with_commas(c.target)
        << "): " << joined(parts, "; ") << ".\n";
  }
  if (!any) out << "- Every tool reached every target within ±1% and nothing failed.\n";
}

void write_report(std::ostream& out, const std::vector<Case>& cases, const std::vector<std::string>& plots,
                  const std::string& load_before, const std::string& load_after, double minutes) {
  const std::string largest = std::max_element(cases.begin(), cases.end(), [](const Case& a, const Case& b) {
                                return a.input_triangles < b.input_triangles;
                              })->model;
  out << "# Simplification: meshlod against its peers\n\n"
      << "Written by `benchmarks/bench_simplify.cpp` (`make bench`) on " << today() << " in " << fixed(minutes, 1)
      << " minutes. Machine: " << cpu_model() << ", " << std::thread::hardware_concurrency()
      << " cores, shared with other work (1-minute load average " << load_before << " before, " << load_after
      << " after), RelWithDebInfo build (-O2; meshlod's simplifier library -O3). Libraries as Debian ships them: "
         "meshoptimizer "
      << MESHOPTIMIZER_VERSION / 1000 << "." << MESHOPTIMIZER_VERSION % 1000 / 10 << ", CGAL "
      << CGAL_STRINGIZE(CGAL_VERSION) << ", OpenMesh " << OM_GET_VER << "." << OM_GET_MAJ << ", VTK "
      << vtkVersion::GetVTKVersion() << ", oneTBB " << TBB_VERSION_STRING << ".\n\n"
      << (fit_iterations > 0 ? "**meshlod's rows fit their vertices to the input after the collapses** ("
                               "`--fit " +
                                   std::to_string(fit_iterations) + "`, inside the timed call).\n\n"
                             : std::string())
      << (allow_topology_change ? "**meshlod's rows may change the topology** (`--allow-topology-change`: holes "
                                  "shrunk to a triangle close, debris and small components go).\n\n"
                                : std::string())
      << "**What is measured.** Each scan in `../shared/data` with at least 30k triangles is loaded with "
      << "`meshlod::load_mesh` (degenerate faces dropped) and reduced to its positions and triangles, the input "
      << "of every tool; each tool converts it to its own structure before the clock starts. The target is ratio × "
      << "input triangles; peers that miss it by more than ±1% are asked again with a scaled request (`asked for`). "
      << "`ms` is the simplification call alone, median of " << kRuns << " runs (1 run when the first takes over "
      << fixed(kSlowMs / 1000, 0) << " s), each call on a heap trimmed just before (as the memory measurement "
      << "needs), so that it also pays for touching its pages first, like a fresh process's first call (code and "
      << "threads aside); `warm ms` is the median of " << kRuns << " more calls after those and one unmeasured "
      << "call, with glibc's mmap and trim thresholds fixed so that freed memory stays in the process, as in a "
      << "process that simplifies one mesh after another (none for a tool slower than " << fixed(kSlowMs / 1000, 0)
      << " s). Where page faults are costly, as on this virtual machine, the "
      << "fastest tools differ most between the two; the speed targets must hold both ways. "
      << "`input Mtri/s` = input triangles / ms. Each tool runs in a forked child: "
      << "`peak MB` is the child's peak resident memory during the call above its resident memory just before "
      << "(freed heap returned with malloc_trim, VmHWM reset through /proc/self/clear_refs), the largest over the "
      << "child's measured calls; `B/vertex` divides it by the input vertices. A tool's first call in a process also "
      << "pays for what happens once per process (its code paged in from its binary, `RssFile` growing by 0.1-2.3 "
      << "MB; static tables; the deeper stacks and caches of its threads, which start before every baseline), "
      << "which is not working memory: each child first has its tool simplify by half a patch of the first "
      << with_commas(kWarmUpTriangles) << " faces of its input, unmeasured (its peak, what it paged in and what "
      << "the measured calls still paged in are in the notes). meshopt's destination buffer is allocated in the call "
      << "and counted. Errors: `meshlod::measure_distance(original, simplified)` with default options "
      << "(all vertices + 10 × faces area samples per surface, exact closest points): `H max` = symmetric "
      << "Hausdorff, `H mean` = symmetric mean, `RMS` = the larger one-sided RMS, all in % of the original's "
      << "bounding-box diagonal. `H vs best peer` = H / the smallest H among the contenders (meshopt_simplify, the "
      << "three CGAL policies, OpenMesh, VTK) that reached the target ±1%; meshopt_simplifySloppy is shown but is "
      << "not a contender. A child still running after " << fixed(kChildSeconds / 60, 0) << " minutes + "
      << fixed(kChildSecondsPerTriangle * 1e6 / 60, 0) << " per million input triangles is stopped (`timeout`). "
      << "`meshlod with attributes` (models with normals, UVs or colours) keeps seams and "
      << "attributes as the CLI does; it is shown only. On a shared machine absolute times vary by about 1.5×: "
      << "compare rows within one table.\n\n"
      << "## Summary\n\n"
      << "Computed from the tables below. Accuracy and the 1-thread speed compare `meshlod 1 thread`; all cores "
      << "`meshlod all cores`, as a target only on the largest model (" << largest << "); memory is the larger of "
      << "the two meshlod rows.\n\n";
  write_summary(out, cases, largest);
  out << "\n## Observations\n\n";
  write_observations(out, cases);
  out << "\n## Tools\n\n";
  for (const Tool& tool : all_tools()) out << "- `" << tool.name << "`: " << tool.what << "\n";
  out << "\n## Results\n\n";
  for (size_t i = 0; i < cases.size();) {  // cases come grouped by model
    std::vector<const Case*> same_model;
    const std::string model = cases[i].model;
    for (; i < cases.size() && cases[i].model == model; ++i) same_model.push_back(&cases[i]);
    write_model_table(out, same_model);
  }
  if (!plots.empty()) out << "## Error against triangle count\n\n";
  for (const std::string& plot : plots) out << "![" << plot << "](" << plot << ")\n\n";
}

// ---------------------------------------------------------------------------------------------
// Chart: Hausdorff error against output triangles, one line per tool, log-log.

const std::array<std::array<unsigned char, 3>, 10> kColors = {{{214, 39, 40},
                                                               {255, 127, 14},
                                                               {148, 103, 189},
                                                               {31, 119, 180},
                                                               {174, 199, 232},
                                                               {44, 160, 44},
                                                               {152, 223, 138},
                                                               {23, 190, 207},
                                                               {140, 86, 75},
                                                               {127, 127, 127}}};

bool meshlod_output_independent_of_threads(const std::vector<Case>& cases, const std::string& model) {
  for (const Case& c : cases) {
    const Row* one = c.with_role(Role::meshlod_one_thread);
    const Row* all = c.with_role(Role::meshlod_all_cores);
    if (c.model == model && one && all && one->outcome.output_hash != all->outcome.output_hash) return false;
  }
  return true;
}

void plot_model(const std::vector<Case>& cases, const std::string& model, const std::string& path) {
  vtkNew<vtkContextView> view;
  view->GetRenderWindow()->SetOffScreenRendering(1);
  view->GetRenderWindow()->SetSize(1000, 700);
  view->GetRenderer()->SetBackground(1, 1, 1);
  vtkNew<vtkChartXY> chart;
  view->GetScene()->AddItem(chart);
  chart->SetTitle(model + ": symmetric Hausdorff distance against output triangles");
  chart->GetTitleProperties()->SetFontSize(18);
  chart->SetShowLegend(true);
  // Errors fall with the triangle count, so the lower left corner stays empty.
  chart->GetLegend()->SetHorizontalAlignment(vtkChartLegend::LEFT);
  chart->GetLegend()->SetVerticalAlignment(vtkChartLegend::BOTTOM);
  chart->GetAxis(vtkAxis::BOTTOM)->SetTitle("output triangles");
  chart->GetAxis(vtkAxis::LEFT)->SetTitle("Hausdorff max, % of diagonal");
  chart->GetAxis(vtkAxis::BOTTOM)->SetLogScale(true);
  chart->GetAxis(vtkAxis::LEFT)->SetLogScale(true);

  const std::vector<Tool> tools = all_tools();
  const bool same_meshlod = meshlod_output_independent_of_threads(cases, model);
  for (size_t t = 0; t < tools.size(); ++t) {
    if (same_meshlod && tools[t].role == Role::meshlod_all_cores) continue;  // the same line twice
    const std::string label = same_meshlod && tools[t].role == Role::meshlod_one_thread ? "meshlod" : tools[t].name;
    std::vector<std::pair<double, double>> points;
    for (const Case& c : cases)
      for (const Row& row : c.rows)
        if (c.model == model && row.tool->name == tools[t].name && row.outcome.ok())
          points.emplace_back(double(row.outcome.output_triangles), row.outcome.hausdorff);
    if (points.empty()) continue;
    std::sort(points.begin(), points.end());
    vtkNew<vtkTable> table;
    vtkNew<vtkFloatArray> x, y;
    x->SetName("triangles");
    y->SetName(label.c_str());
    table->AddColumn(x);
    table->AddColumn(y);
    table->SetNumberOfRows(static_cast<vtkIdType>(points.size()));
    for (size_t i = 0; i < points.size(); ++i) {
      table->SetValue(static_cast<vtkIdType>(i), 0, points[i].first);
      table->SetValue(static_cast<vtkIdType>(i), 1, points[i].second);
    }
    // A line needs two points (with --quick each tool has one): then a marker alone.
    vtkPlot* line = chart->AddPlot(points.size() > 1 ? vtkChart::LINE : vtkChart::POINTS);
    line->SetInputData(table, 0, 1);
    line->SetColor(kColors[t][0], kColors[t][1], kColors[t][2], 255);
    line->SetWidth(is_meshlod(tools[t].role) ? 4.0f : 2.0f);
    if (auto* marked = vtkPlotPoints::SafeDownCast(line)) {
      marked->SetMarkerStyle(vtkPlotPoints::CIRCLE);
      marked->SetMarkerSize(8);
    }
  }
  view->GetRenderWindow()->Render();
  vtkNew<vtkWindowToImageFilter> image;
  image->SetInput(view->GetRenderWindow());
  image->Update();
  vtkNew<vtkPNGWriter> writer;
  writer->SetFileName(path.c_str());
  writer->SetInputConnection(image->GetOutputPort());
  writer->Write();
}

// Rendering needs an X display and can abort without one, so it too runs in a child.
bool plot_isolated(const std::vector<Case>& cases, const std::string& model, const std::string& path) {
  std::cout.flush();
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    try {
      plot_model(cases, model, path);
    } catch (...) {
      _exit(1);
    }
    _exit(fs::exists(path) ? 0 : 1);
  }
  int status = 0;
  if (pid < 0) return false;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

// ---------------------------------------------------------------------------------------------

struct Choice {
  std::vector<Model> models;
  std::vector<double> ratios = kRatios;
};

Choice choose(const std::vector<std::string>& args) {
  Choice choice;
  std::vector<std::string> names;
  bool quick = false;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "--quick")
      quick = true;
    else if (arg == "--fit" && i + 1 < args.size())
      fit_iterations = std::stoi(args[++i]);
    else if (arg == "--allow-topology-change")
      allow_topology_change = true;
    else
      names.push_back(arg);
  }
  if (quick) {
    choice.ratios = {0.1};
    if (names.empty()) names = {"bunny", "dragon_vrip"};
  }
  const std::vector<Model> models = all_models();
  for (const std::string& name : names)
    if (std::none_of(models.begin(), models.end(), [&](const Model& m) { return m.name == name; })) {
      std::string known;
      for (const Model& model : models) known += " " + model.name;
      throw meshlod::UsageError("", "unknown model " + name + "; the models are:" + known);
    }
  for (const Model& model : models)
    if (names.empty() || std::find(names.begin(), names.end(), model.name) != names.end())
      choice.models.push_back(model);
  return choice;
}

void quiet_libraries() {
  omerr().disable();
  omlog().disable();
  omout().disable();
  vtkOutputWindow::GetInstance()->SetDisplayModeToNever();
  vtkLogger::SetStderrVerbosity(vtkLogger::VERBOSITY_OFF);
}

std::string plot_name(const std::string& output, const std::string& model) {
  const fs::path path(output.empty() ? "simplify.md" : output);
  return path.stem().string() + "_" + model + ".png";
}

int run(const std::string& output, const std::vector<std::string>& args) {
  quiet_libraries();
  const Choice choice = choose(args);
  const std::string data = MESHLOD_SHARED_DATA_DIR;
  const std::vector<Tool> tools = all_tools();
  const std::string load_before = load_average();
  const Stopwatch total;
  std::vector<Case> cases;
  for (const Model& model : choice.models) {
    meshlod::LoadOptions load;
    load.drop_degenerate = true;  // the same faces for every tool; meshlod would drop them anyway
    load.check_textures = false;  // textures play no part, and OpenImageIO could start threads
    const meshlod::Mesh loaded = meshlod::load_mesh(data + "/" + model.path, load);
    const meshlod::Mesh original = geometry_only(loaded);
    if (original.triangles.size() < kMinTriangles) {
      std::cerr << "bench_simplify: " << model.name << ": skipped, fewer than 30k triangles\n";
      continue;
    }
    for (double ratio : choice.ratios) {
      Case c{model.name,
             original.positions.size(),
             original.triangles.size(),
             ratio,
             size_t(std::llround(ratio * double(original.triangles.size()))),
             {}};
      for (const Tool& tool : tools) {
        if (tool.uses_loaded_mesh && !has_attributes(loaded)) continue;
        std::cerr << "bench_simplify: " << model.name << " " << ratio_text(ratio) << " " << tool.name << ": ";
        Job job{&tool, &original, &loaded, c.target, {}};
        for (const Row& earlier : c.rows) job.earlier.push_back(earlier.outcome);
        Row row{&tool, isolated(job), c.target};
        const Outcome& o = row.outcome;
        if (o.ok())
          std::cerr << with_commas(o.output_triangles) << " triangles, " << fixed(o.median_ms(), 0) << " ms"
                    << (o.warm_runs ? " (warm " + fixed(o.median_warm_ms(), 0) + " ms)" : std::string()) << ", H "
                    << pct(o.hausdorff) << "%, RMS " << pct(o.rms) << "%, " << fixed(o.peak_bytes / 1e6, 1) << " MB ("
                    << fixed(o.child_seconds, 1) << " s)\n";
        else
          std::cerr << "failed: " << o.failure << "\n";
        c.rows.push_back(row);
      }
      cases.push_back(std::move(c));
    }
  }
  if (cases.empty()) throw std::runtime_error("no model to run");

  const fs::path directory = output.empty() ? fs::path(".") : fs::path(output).parent_path();
  std::vector<std::string> plots;
  for (const std::string& model : kPlotted) {
    if (std::none_of(cases.begin(), cases.end(), [&](const Case& c) { return c.model == model; })) continue;
    const std::string name = plot_name(output, model);
    if (plot_isolated(cases, model, (directory / name).string()))
      plots.push_back(name);
    else
      std::cerr << "bench_simplify: the chart " << name << " was not written (no X display? run under xvfb-run -a)\n";
  }

  std::ostringstream report;
  write_report(report, cases, plots, load_before, load_average(), total.ms() / 60000);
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
  for (const Model& model : all_models())
    if (!fs::exists(data + "/" + model.path)) {
      std::cout << "bench_simplify: skipped: " << data << "/" << model.path
                << " not found (the benchmark reads the scans in ../shared/data)\n";
      return 0;
    }
  try {
    return run(argc > 1 ? argv[1] : "", std::vector<std::string>(argv + std::min(argc, 2), argv + argc));
  } catch (const meshlod::UsageError& e) {
    std::cerr << "bench_simplify: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "bench_simplify: " << e.what() << "\n";
    return 1;
  }
}
