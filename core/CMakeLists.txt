find_package(CGAL REQUIRED)  # repair: orient_polygon_soup

add_library(meshlod_core
  src/mesh.cpp
  src/io_load.cpp
  src/io_obj.cpp
  src/io_openmesh.cpp
  src/io_stl.cpp
  src/io_gltf.cpp
  src/io_save.cpp
  src/io_save_lod.cpp
  src/topology.cpp
  src/repair.cpp
  src/closest_point.cpp
  src/metrics.cpp
  src/huge_pages.cpp
  src/memory.cpp)
add_library(meshlod::core ALIAS meshlod_core)
target_include_directories(meshlod_core PUBLIC include)
target_link_libraries(meshlod_core
  PUBLIC Eigen3::Eigen
  PRIVATE CGAL::CGAL TinyGLTF::TinyGLTF fmt::fmt TBB::tbb embree OpenMeshCore tinyobjloader::tinyobjloader meshlod::oiio
  # Last: Debian's assimp pulls in libdraco, which exports a tinygltf of its own; the
  # dynamic linker must find libtinygltf's symbols first.
  assimp::assimp)
