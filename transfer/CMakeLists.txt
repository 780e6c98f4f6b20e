add_library(meshlod_transfer src/tangents.cpp src/atlas.cpp src/images.cpp src/bake.cpp src/bake_files.cpp)
add_library(meshlod::transfer ALIAS meshlod_transfer)
target_include_directories(meshlod_transfer PUBLIC include)
target_link_libraries(meshlod_transfer PUBLIC meshlod::core PRIVATE fmt::fmt TBB::tbb meshlod::oiio nlohmann_json::nlohmann_json)
