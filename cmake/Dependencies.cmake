# Finds every third-party library meshlod uses and exposes each as an imported target.
# scripts/install-deps.sh installs the Debian packages behind them.

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 QUIET CONFIG)
find_package(embree 3 REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(assimp REQUIRED)

# CGAL ships a FindOpenMesh module that can shadow OpenMesh's own config file.
find_package(OpenMesh REQUIRED CONFIG)

# Debian's OpenImageIO config lists an absent /usr/include/opencv4 in its interface, so
# the headers and libraries are found directly.
find_path(OIIO_INCLUDE_DIR OpenImageIO/imageio.h REQUIRED)
find_library(OIIO_LIBRARY OpenImageIO REQUIRED)
find_library(OIIO_UTIL_LIBRARY OpenImageIO_Util REQUIRED)
add_library(meshlod_oiio INTERFACE)
target_include_directories(meshlod_oiio SYSTEM INTERFACE ${OIIO_INCLUDE_DIR})
target_link_libraries(meshlod_oiio INTERFACE ${OIIO_LIBRARY} ${OIIO_UTIL_LIBRARY})
add_library(meshlod::oiio ALIAS meshlod_oiio)

if(NOT TARGET CLI11::CLI11)
  find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
  add_library(meshlod_cli11 INTERFACE)
  target_include_directories(meshlod_cli11 SYSTEM INTERFACE ${CLI11_INCLUDE_DIR})
  add_library(CLI11::CLI11 ALIAS meshlod_cli11)
endif()

# NVIDIA Texture Tools 2 (Debian's libnvtt-dev) ships neither a config file nor a pkg-config one.
find_path(NVTT_INCLUDE_DIR nvtt/nvtt.h REQUIRED)
find_library(NVTT_LIBRARY nvtt REQUIRED)
add_library(meshlod_nvtt INTERFACE)
target_include_directories(meshlod_nvtt SYSTEM INTERFACE ${NVTT_INCLUDE_DIR})
target_link_libraries(meshlod_nvtt INTERFACE ${NVTT_LIBRARY})
add_library(meshlod::nvtt ALIAS meshlod_nvtt)
