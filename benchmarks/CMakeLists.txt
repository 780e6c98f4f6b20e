# Benchmarks against the peer libraries Debian ships. They read the scans in ../shared/data and
# skip (exit 0) when that directory is absent. `make bench` runs them through scripts/bench.sh.
find_package(CGAL REQUIRED)
find_package(assimp REQUIRED CONFIG)
find_package(VTK REQUIRED COMPONENTS IOPLY IOGeometry CommonCore CommonDataModel CommonExecutionModel)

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
