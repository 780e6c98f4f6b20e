# Fuzzing (issue: reliability). The inputs library holds what each target does with one input;
# the test suite replays the saved corpus through it (tests/test_fuzz_corpus.cpp). The libFuzzer
# executables exist only in a clang build with MESHLOD_FUZZ=ON (`make fuzz`).
add_library(meshlod_fuzz_inputs STATIC fuzz_inputs.cpp)
target_include_directories(meshlod_fuzz_inputs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(meshlod_fuzz_inputs PUBLIC meshlod::core meshlod::simplify meshlod::transfer)

if(MESHLOD_FUZZ)
  foreach(target load simplify bake)
    add_executable(fuzz_${target} fuzz_${target}.cpp)
    target_link_libraries(fuzz_${target} PRIVATE meshlod_fuzz_inputs)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()
