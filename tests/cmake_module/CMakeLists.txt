# A tiny engine-style project using meshlod_add_lods; test_build configures and builds it.
cmake_minimum_required(VERSION 3.20)
project(meshlod_module_test NONE)
include(${MESHLOD_SOURCE_DIR}/cmake/MeshLOD.cmake)
meshlod_add_lods(TARGET asset_lods INPUT ${ASSET} OUTPUT ${CMAKE_BINARY_DIR}/asset.glb OPTIONS ${LOD_OPTIONS})
