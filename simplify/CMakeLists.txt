add_library(meshlod_simplify src/simplify.cpp src/topology_change.cpp src/chain.cpp src/fit.cpp src/surface_runs.cpp)
add_library(meshlod::simplify ALIAS meshlod_simplify)
target_include_directories(meshlod_simplify PUBLIC include)
target_link_libraries(meshlod_simplify PUBLIC meshlod::core PRIVATE fmt::fmt TBB::tbb)
# The passes are arithmetic on small fixed-size vectors and matrices, which -O3 inlines and
# unrolls better: 5-7% faster on the dragon, the same output (no change to floating point).
target_compile_options(meshlod_simplify PRIVATE $<$<CONFIG:Release,RelWithDebInfo>:-O3>)
# No errno from sqrt and the like: each call then compiles to its instruction alone, without the
# check and call that only set errno (the dragon: 1-3% faster over a few runs, the same output).
target_compile_options(meshlod_simplify PRIVATE -fno-math-errno)
