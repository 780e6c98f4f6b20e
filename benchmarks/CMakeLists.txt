# Benchmarks against the peer libraries Debian ships. They read the scans in ../shared/data and
# skip (exit 0) when that directory is absent. `make bench` runs them through scripts/bench.sh.
find_package(CGAL REQUIRED)
find_package(assimp REQUIRED CONFIG)
find_package(VTK REQUIRED COMPONENTS IOPLY IOGeometry CommonCore CommonDataModel CommonExecutionModel
  FiltersCore ChartsCore ViewsContext2D RenderingContext2D RenderingContextOpenGL2 RenderingOpenGL2
  RenderingFreeType InteractionStyle IOImage)
find_package(meshoptimizer REQUIRED CONFIG)

# Reader speed and robustness, per format: benchmarks/results/readers.md.
add_executable(bench_readers bench_readers.cpp)
target_link_libraries(bench_readers PRIVATE
  meshlod::core OpenMeshCore CGAL::CGAL assimp::assimp tinyobjloader::tinyobjloader TinyGLTF::TinyGLTF
  VTK::IOPLY VTK::IOGeometry VTK::CommonCore VTK::CommonDataModel VTK::CommonExecutionModel)
# core/src for io_common.h: the benchmark times load_mesh's reader step without the welding.
target_include_directories(bench_readers PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
target_compile_definitions(bench_readers PRIVATE
  MESHLOD_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
  MESHLOD_MALFORMED_DIR="${PROJECT_SOURCE_DIR}/tests/data/malformed")

# Simplifier against its peers, accuracy, speed and memory: benchmarks/results/simplify.md and
# simplify_<model>.png (VTK charts, rendered offscreen through X: scripts/bench.sh provides xvfb).
add_executable(bench_simplify bench_simplify.cpp)
target_link_libraries(bench_simplify PRIVATE
  meshlod::simplify meshlod::core CGAL::CGAL OpenMeshCore OpenMeshTools meshoptimizer::meshoptimizer TBB::tbb
  VTK::FiltersCore VTK::CommonCore VTK::CommonDataModel VTK::ChartsCore VTK::ViewsContext2D
  VTK::RenderingContext2D VTK::RenderingContextOpenGL2 VTK::RenderingOpenGL2 VTK::RenderingFreeType
  VTK::InteractionStyle VTK::IOImage)
# Registers VTK's OpenGL and font back ends; without it the chart has nothing to render with.
vtk_module_autoinit(TARGETS bench_simplify MODULES
  VTK::RenderingContextOpenGL2 VTK::RenderingOpenGL2 VTK::RenderingFreeType VTK::InteractionStyle)
target_compile_definitions(bench_simplify PRIVATE MESHLOD_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

# The simplifier on a 14M-triangle subdivided scan: time and peak memory, benchmarks/results/scale.md.
add_executable(bench_scale bench_scale.cpp)
target_link_libraries(bench_scale PRIVATE meshlod::simplify meshlod::core fmt::fmt TBB::tbb)
target_compile_definitions(bench_scale PRIVATE MESHLOD_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

# Baking against MeshLab, appearance and speed: benchmarks/results/bake.md (meshlabserver runs
# under xvfb-run, installed by scripts/install-deps.sh --bench).
add_executable(bench_bake bench_bake.cpp)
target_link_libraries(bench_bake PRIVATE meshlod::transfer meshlod::simplify meshlod::core fmt::fmt TBB::tbb)
target_compile_definitions(bench_bake PRIVATE MESHLOD_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

# `meshlod build` against the sum of its stages alone: benchmarks/results/build.md.
add_executable(bench_build bench_build.cpp)
target_link_libraries(bench_build PRIVATE meshlod::transfer meshlod::simplify meshlod::core fmt::fmt nlohmann_json::nlohmann_json)
target_compile_definitions(bench_build PRIVATE
  MESHLOD_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data" MESHLOD_BINARY="$<TARGET_FILE:meshlod>")
add_dependencies(bench_build meshlod)

# Mip chains and block compression of baked maps, and the appearance at a distance:
# benchmarks/results/textures.md.
add_executable(bench_textures bench_textures.cpp)
target_link_libraries(bench_textures PRIVATE meshlod::transfer meshlod::simplify meshlod::core fmt::fmt TBB::tbb)
target_compile_definitions(bench_textures PRIVATE MESHLOD_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
