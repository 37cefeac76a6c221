# check_layers.cmake must fail on an upward include, on an include between
# the two layers beside each other (visual, evaluation) and on a third-party
# header in a public header, and pass on a tree that only includes downward.
#
#   cmake -DCHECKER=check_layers.cmake -DWORK=<scratch folder> -P test_check_layers.cmake
foreach(var CHECKER WORK)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "test_check_layers.cmake: pass -D${var}=...")
  endif()
endforeach()

# Writes a tree of three files, the last `path` holding `content`, and runs
# the checker on it.
function(run_case name path content expect_fail)
  set(root "${WORK}/${name}")
  file(REMOVE_RECURSE "${root}")
  file(WRITE "${root}/include/cannula/core/error.h" "#pragma once\n#include <string>\n")
  file(WRITE "${root}/planner/cost.cpp"
       "#include \"cannula/core/error.h\"\n#include \"solvers.h\"\n#include <Eigen/Core>\n")
  file(WRITE "${root}/${path}" "${content}")
  execute_process(COMMAND "${CMAKE_COMMAND}" -DROOT=${root} -P "${CHECKER}"
                  RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(expect_fail AND code EQUAL 0)
    message(FATAL_ERROR "${name}: the checker passed a tree it must refuse:\n${out}${err}")
  elseif(NOT expect_fail AND NOT code EQUAL 0)
    message(FATAL_ERROR "${name}: the checker refused a good tree:\n${out}${err}")
  endif()
  message("${name}: ${err}")
endfunction()

run_case(good src/evaluation/batch.cpp "#include \"cannula/planner/planner.h\"\n#include \"cannula/io/scene.h\"\n" FALSE)
run_case(upward geometry/distance_field.cpp "  #include \"cannula/io/plan_io.h\"\n" TRUE)
run_case(beside src/visual/figure.cpp "#include \"cannula/evaluation/report.h\"\n" TRUE)
run_case(third_party include/cannula/io/scene.h "#include <nlohmann/json.hpp>\n" TRUE)
run_case(unknown_layer src/extras/x.cpp "#include \"cannula/core/error.h\"\n" TRUE)
