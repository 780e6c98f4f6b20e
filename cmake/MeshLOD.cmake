# meshlod_add_lods: regenerate an asset's LODs in an engine's CMake build, exactly when the
# asset, the options or the meshlod executable change.
#
#   include(path/to/meshlod/cmake/MeshLOD.cmake)
#   meshlod_add_lods(TARGET hero_lods INPUT assets/hero.obj OUTPUT ${CMAKE_BINARY_DIR}/hero.glb
#                    OPTIONS --levels 0.5,0.25,0.1)
#
# Writes OUTPUT and OUTPUT's .report.json through `meshlod build`. The executable is
# MESHLOD_EXECUTABLE if set, else `meshlod` on the PATH. Each call is one custom command, so
# Ninja (and distributed builds that run Ninja's commands) can run several assets at once.
function(meshlod_add_lods)
  cmake_parse_arguments(PARSE_ARGV 0 ARG "" "TARGET;INPUT;OUTPUT" "OPTIONS")
  foreach(required TARGET INPUT OUTPUT)
    if(NOT ARG_${required})
      message(FATAL_ERROR "meshlod_add_lods: ${required} is required")
    endif()
  endforeach()
  if(NOT MESHLOD_EXECUTABLE)
    find_program(MESHLOD_EXECUTABLE meshlod REQUIRED)
  endif()
  get_filename_component(input "${ARG_INPUT}" ABSOLUTE)
  get_filename_component(output "${ARG_OUTPUT}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_BINARY_DIR}")
  string(REGEX REPLACE "\\.glb$" ".report.json" report "${output}")
  # The options go into a file that changes only when they do (file(GENERATE) leaves an
  # unchanged file alone), so every generator reruns the command on an options change.
  set(options_file "${CMAKE_CURRENT_BINARY_DIR}/meshlod/${ARG_TARGET}.options")
  file(GENERATE OUTPUT "${options_file}" CONTENT "${ARG_OPTIONS}\n")
  add_custom_command(
    OUTPUT "${output}" "${report}"
    COMMAND "${MESHLOD_EXECUTABLE}" build "${input}" -o "${output}" --quiet --no-timings ${ARG_OPTIONS}
    DEPENDS "${input}" "${options_file}" "${MESHLOD_EXECUTABLE}"
    COMMENT "meshlod: LODs of ${ARG_INPUT}"
    VERBATIM)
  add_custom_target(${ARG_TARGET} ALL DEPENDS "${output}" "${report}")
endfunction()
