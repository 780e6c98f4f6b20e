add_library(meshlod_simplify src/simplify.cpp src/chain.cpp src/fit.cpp)
add_library(meshlod::simplify ALIAS meshlod_simplify)
target_include_directories(meshlod_simplify PUBLIC include)
target_link_libraries(meshlod_simplify PUBLIC meshlod::core PRIVATE fmt::fmt TBB::tbb)
