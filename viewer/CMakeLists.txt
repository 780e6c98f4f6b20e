# The viewer is the only part of meshlod that uses VTK: these components and nothing else.
find_package(VTK 9 REQUIRED COMPONENTS
  CommonCore CommonDataModel CommonColor
  FiltersCore
  RenderingCore RenderingOpenGL2 RenderingFreeType RenderingAnnotation RenderingUI
  RenderingContext2D RenderingContextOpenGL2 ChartsCore
  InteractionStyle)

add_library(meshlod_viewer
  src/error_map.cpp
  src/session.cpp
  src/lod_asset.cpp
  src/vtk_scene.cpp
  src/level_scene.cpp
  src/montage.cpp
  src/image_output.cpp)
add_library(meshlod::viewer ALIAS meshlod_viewer)
target_include_directories(meshlod_viewer PUBLIC include)
target_link_libraries(meshlod_viewer
  PUBLIC meshlod::lod meshlod::core
  PRIVATE ${VTK_LIBRARIES} meshlod::oiio fmt::fmt TBB::tbb nlohmann_json::nlohmann_json)
# Registers VTK's OpenGL and FreeType implementations with its object factories.
vtk_module_autoinit(TARGETS meshlod_viewer MODULES ${VTK_LIBRARIES})

add_executable(meshlod-view src/main.cpp)
target_link_libraries(meshlod-view PRIVATE meshlod::viewer CLI11::CLI11 fmt::fmt TBB::tbb)
