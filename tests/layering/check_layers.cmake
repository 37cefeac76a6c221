# The layers form a stack (CMakeLists.txt, README "Layout"):
#   core <- kinematics <- geometry <- planner <- io <- {visual, evaluation} <- {apps, python}
# A source may include headers of its own layer and of layers below it, never
# of a layer above or beside it. Public headers (include/cannula) include no
# third-party header but Eigen's and the standard library's.
#
#   cmake -DROOT=<source tree> -P check_layers.cmake
#
# Prints every offending include as FILE:LINE and fails when there is one.
if(NOT DEFINED ROOT)
  message(FATAL_ERROR "check_layers.cmake: pass -DROOT=<source tree>")
endif()

set(layers core kinematics geometry planner io visual evaluation apps python)
set(rank_core 0)
set(rank_kinematics 1)
set(rank_geometry 2)
set(rank_planner 3)
set(rank_io 4)
set(rank_visual 5)
set(rank_evaluation 5)
set(rank_apps 6)
set(rank_python 6)  # the Python module (python/cannula/_cannula.cpp), beside apps

# The layer of a source file from its path, or "" when it belongs to none.
function(layer_of path out)
  set(layer "")
  if(path MATCHES "^include/cannula/([a-z_]+)/")
    set(layer ${CMAKE_MATCH_1})
  elseif(path MATCHES "^src/([a-z_]+)/")
    set(layer ${CMAKE_MATCH_1})
  elseif(path MATCHES "^(geometry|planner|apps|python)/")
    set(layer ${CMAKE_MATCH_1})
  endif()
  set(${out} "${layer}" PARENT_SCOPE)
endfunction()

file(GLOB_RECURSE sources RELATIVE "${ROOT}"
  "${ROOT}/include/*.h" "${ROOT}/src/*.h" "${ROOT}/src/*.cpp"
  "${ROOT}/geometry/*.h" "${ROOT}/geometry/*.cpp"
  "${ROOT}/planner/*.h" "${ROOT}/planner/*.cpp"
  "${ROOT}/apps/*.h" "${ROOT}/apps/*.cpp"
  "${ROOT}/python/*.h" "${ROOT}/python/*.cpp")
list(SORT sources)

set(bad 0)
set(checked 0)
foreach(source IN LISTS sources)
  layer_of("${source}" own)
  if(own STREQUAL "")
    continue()
  endif()
  if(NOT DEFINED rank_${own})
    message("${source}: folder '${own}' is no layer of the stack (add it to check_layers.cmake)")
    math(EXPR bad "${bad} + 1")
    continue()
  endif()
  math(EXPR checked "${checked} + 1")
  file(STRINGS "${ROOT}/${source}" lines)
  set(n 0)
  foreach(line IN LISTS lines)
    math(EXPR n "${n} + 1")
    if(NOT line MATCHES "^[ \t]*#[ \t]*include[ \t]*[<\"]([^>\"]+)[>\"]")
      continue()
    endif()
    set(header "${CMAKE_MATCH_1}")
    if(header MATCHES "^cannula/([a-z_]+)/")
      set(used ${CMAKE_MATCH_1})
      if(NOT DEFINED rank_${used})
        message("${source}:${n}: includes ${header}: '${used}' is no layer")
        math(EXPR bad "${bad} + 1")
      elseif(NOT used STREQUAL own)
        if(rank_${used} GREATER rank_${own} OR rank_${used} EQUAL rank_${own})
          message("${source}:${n}: ${own} includes ${header} (${used} is not below ${own})")
          math(EXPR bad "${bad} + 1")
        endif()
      endif()
    elseif(source MATCHES "^include/" AND header MATCHES "^((nlohmann|fcl|assimp|octomap|nlopt|CLI|ccd|gtest|benchmark|pybind11)[/.]|itk[A-Za-z0-9_]*\\.h|zlib\\.h)")
      message("${source}:${n}: public header includes the third-party ${header}")
      math(EXPR bad "${bad} + 1")
    endif()
  endforeach()
endforeach()

if(checked EQUAL 0)
  message(FATAL_ERROR "check_layers.cmake: no sources under ${ROOT}")
endif()
if(bad GREATER 0)
  message(FATAL_ERROR "check_layers.cmake: ${bad} include(s) break the stack (${checked} files checked)")
endif()
message("check_layers.cmake: ${checked} files, every include goes down the stack")
