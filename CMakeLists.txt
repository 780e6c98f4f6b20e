cmake_minimum_required(VERSION 3.20)
project(meshlod VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(MESHLOD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MESHLOD_BUILD_TESTS "Build the GoogleTest suite" ON)
option(MESHLOD_BUILD_BENCHMARKS "Build the benchmarks against peer libraries" ON)

add_compile_options(-Wall -Wextra)
if(MESHLOD_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

include(cmake/Dependencies.cmake)

add_subdirectory(core)
add_subdirectory(lod)

if(MESHLOD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MESHLOD_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
