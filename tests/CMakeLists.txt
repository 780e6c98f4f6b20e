find_package(GTest REQUIRED)
find_package(CGAL REQUIRED)
include(GoogleTest)

set(MESHLOD_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data")

add_library(meshlod_test_fixtures STATIC fixtures.cpp)
target_link_libraries(meshlod_test_fixtures PUBLIC meshlod::core PRIVATE meshlod::oiio)
target_compile_definitions(meshlod_test_fixtures PRIVATE MESHLOD_SHARED_DATA_DIR="${MESHLOD_SHARED_DATA_DIR}")

# One executable per module under test; every GoogleTest case becomes a CTest test.
function(meshlod_add_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE meshlod_test_fixtures GTest::gtest_main ${ARGN})
  target_compile_definitions(${name} PRIVATE
    MESHLOD_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    MESHLOD_BINARY="$<TARGET_FILE:meshlod>"
    MESHLOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(${name} meshlod)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

meshlod_add_test(test_io)
meshlod_add_test(test_memory)
meshlod_add_test(test_topology CGAL::CGAL)
meshlod_add_test(test_metrics CGAL::CGAL TBB::tbb)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test_malformed.cpp)
  meshlod_add_test(test_malformed)
endif()
meshlod_add_test(test_hostile nlohmann_json::nlohmann_json)
meshlod_add_test(test_simplify meshlod::simplify TBB::tbb)
meshlod_add_test(test_cli)
meshlod_add_test(test_build)
meshlod_add_test(test_transfer meshlod::transfer meshlod::simplify TBB::tbb nlohmann_json::nlohmann_json)
meshlod_add_test(test_textures meshlod::transfer TBB::tbb)
# The MikkTSpace oracle (npm `mikktspace`) is installed here on first use.
target_compile_definitions(test_transfer PRIVATE MESHLOD_NODE_PREFIX="${CMAKE_BINARY_DIR}/node-oracle")

# The viewer renders through X even off screen: with_display.sh gives it a virtual display
# (xvfb-run) when there is none, for discovery and for every test; one X server at a time.
if(TARGET meshlod-view)
  add_executable(test_viewer test_viewer.cpp)
  target_link_libraries(test_viewer PRIVATE meshlod_test_fixtures meshlod::viewer meshlod::oiio TBB::tbb GTest::gtest_main)
  target_compile_definitions(test_viewer PRIVATE
    MESHLOD_BINARY="$<TARGET_FILE:meshlod>"
    MESHLOD_VIEW_BINARY="$<TARGET_FILE:meshlod-view>")
  add_dependencies(test_viewer meshlod meshlod-view)
  set_target_properties(test_viewer PROPERTIES CROSSCOMPILING_EMULATOR ${CMAKE_CURRENT_SOURCE_DIR}/with_display.sh)
  # Under the sanitizers the viewer's leak check is off (address and UB checks stay on): Mesa's
  # software GL driver, loaded with dlopen and unloaded at exit, leaks 112 bytes in 2 blocks
  # that LeakSanitizer can only attribute to "<unknown module>", so no suppression can name it.
  set(viewer_environment "")
  if(MESHLOD_SANITIZE)
    set(viewer_environment ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")
  endif()
  gtest_discover_tests(test_viewer DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 RESOURCE_LOCK x_display ${viewer_environment})
endif()
meshlod_add_test(test_fuzz_corpus meshlod_fuzz_inputs)
