# Fuzzing (docs/robustness.md). Included by tests/CMakeLists.txt.
#
# Always (normal build, any compiler): the targets' entry functions
# (cannula_fuzz_entry), the seed builder (cannula_fuzz_seeds) and the
# regression runner (cannula_fuzz_regression), which ctest runs over
# tests/fuzz/crashers/<target>/ and the generated seeds.
#
# With -DCANNULA_BUILD_FUZZ=ON (clang only; scripts/fuzz.sh configures it):
# one libFuzzer executable per target, fuzz_<target>. The libraries must be
# instrumented too, so configure the whole build with
#   -DCMAKE_CXX_COMPILER=clang++-14
#   -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined"
option(CANNULA_BUILD_FUZZ "Build the libFuzzer targets (clang; see docs/robustness.md)" OFF)

set(CANNULA_FUZZ_TARGETS
  scene_parse scene_plan
  mesh_stl mesh_ply mesh_off mesh_obj mesh_vtk mesh_vtp
  tetmesh_tetgen tetmesh_msh tetmesh_vtk tetmesh_vtu
  octree_bt octree_ot
  points_ply points_xyz
  labelmap_nii labelmap_niigz labelmap_nrrd labelmap_mha)

add_library(cannula_fuzz_entry STATIC fuzz_targets.cpp)
target_link_libraries(cannula_fuzz_entry PUBLIC cannula_evaluation PRIVATE ${OCTOMAP_LIBRARIES})
target_include_directories(cannula_fuzz_entry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_include_directories(cannula_fuzz_entry SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_compile_options(cannula_fuzz_entry PRIVATE ${CANNULA_WARNINGS})

add_executable(cannula_fuzz_seeds make_seeds.cpp)
target_link_libraries(cannula_fuzz_seeds PRIVATE cannula_fuzz_entry nlohmann_json::nlohmann_json)
# Label volume seeds are written by ITK itself (without ITK, none: the
# labelmap targets then only see inputs the build refuses).
if(CANNULA_WITH_ITK)
  target_sources(cannula_fuzz_seeds PRIVATE ../geometry/labelmap_itk_writer.cpp)
  target_include_directories(cannula_fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR}/geometry)
  target_include_directories(cannula_fuzz_seeds SYSTEM PRIVATE ${ITK_INCLUDE_DIRS})
  target_link_libraries(cannula_fuzz_seeds PRIVATE ${ITK_LIBRARIES})
endif()
target_compile_definitions(cannula_fuzz_seeds PRIVATE CANNULA_WITH_ITK=$<BOOL:${CANNULA_WITH_ITK}>)
target_include_directories(cannula_fuzz_seeds PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_options(cannula_fuzz_seeds PRIVATE ${CANNULA_WARNINGS})
target_compile_definitions(cannula_fuzz_seeds PRIVATE CANNULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(cannula_fuzz_regression regression_main.cpp)
target_link_libraries(cannula_fuzz_regression PRIVATE cannula_fuzz_entry)
target_compile_options(cannula_fuzz_regression PRIVATE ${CANNULA_WARNINGS})

# Every crasher ever saved must now be a clean return or a clean InputError
# (one test per target, so a failure names it); the seeds too.
foreach(target ${CANNULA_FUZZ_TARGETS})
  add_test(NAME fuzz_crashers.${target}
    COMMAND cannula_fuzz_regression --target ${target} ${CMAKE_CURRENT_SOURCE_DIR}/crashers)
endforeach()
add_test(NAME fuzz_seeds.build
  COMMAND cannula_fuzz_seeds ${CMAKE_CURRENT_BINARY_DIR}/seeds)
set_tests_properties(fuzz_seeds.build PROPERTIES FIXTURES_SETUP cannula_fuzz_seeds)
add_test(NAME fuzz_seeds.replay
  COMMAND cannula_fuzz_regression ${CMAKE_CURRENT_BINARY_DIR}/seeds/corpus)
set_tests_properties(fuzz_seeds.replay PROPERTIES FIXTURES_REQUIRED cannula_fuzz_seeds)

if(CANNULA_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "CANNULA_BUILD_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  if(NOT CMAKE_CXX_FLAGS MATCHES "fuzzer-no-link")
    message(WARNING "CANNULA_BUILD_FUZZ: CMAKE_CXX_FLAGS lacks -fsanitize=fuzzer-no-link, so the "
                    "libraries are not instrumented (no coverage feedback); use scripts/fuzz.sh")
  endif()
  foreach(target ${CANNULA_FUZZ_TARGETS})
    add_executable(fuzz_${target} fuzz_main.cpp)
    target_link_libraries(fuzz_${target} PRIVATE cannula_fuzz_entry)
    target_compile_definitions(fuzz_${target} PRIVATE CANNULA_FUZZ_TARGET="${target}")
    target_compile_options(fuzz_${target} PRIVATE ${CANNULA_WARNINGS} -fsanitize=fuzzer)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()
