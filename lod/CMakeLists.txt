add_library(meshlod_lod src/reports.cpp src/pipeline.cpp)
add_library(meshlod::lod ALIAS meshlod_lod)
target_include_directories(meshlod_lod PUBLIC include)
target_link_libraries(meshlod_lod PUBLIC meshlod::core meshlod::simplify meshlod::transfer nlohmann_json::nlohmann_json PRIVATE fmt::fmt)

add_executable(meshlod src/main.cpp src/build_command.cpp)
target_link_libraries(meshlod PRIVATE meshlod::lod meshlod::transfer CLI11::CLI11 fmt::fmt TBB::tbb)
