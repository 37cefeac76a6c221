find_package(GTest REQUIRED)
include(GoogleTest)
# FCL is the tests' reference for the mesh distance (geometry/test_mesh_fcl_reference.cpp).
find_package(fcl REQUIRED)
# expat parses the SVG figures and reports (xml_check.h, visual/test_render.cpp).
find_package(EXPAT REQUIRED)

# One executable per layer, mirroring include/cannula/.
function(cannula_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main Threads::Threads)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${CANNULA_WARNINGS})
  target_compile_definitions(${name} PRIVATE
    CANNULA_ASSETS_DIR="${PROJECT_SOURCE_DIR}/assets"
    CANNULA_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    CANNULA_EXECUTABLE="$<TARGET_FILE:cannula>")
  # Tests never touch the user's cache: the command line's default cache
  # folder is in the build tree. (One variable only: gtest_discover_tests
  # keeps just the first of a list.)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "XDG_CACHE_HOME=${CMAKE_CURRENT_BINARY_DIR}/xdg-cache")
endfunction()

cannula_add_test(test_core
  SOURCES core/test_xml.cpp core/test_disk_cache.cpp
  LIBS cannula_core EXPAT::EXPAT)
cannula_add_test(test_kinematics
  SOURCES kinematics/test_backbone.cpp kinematics/test_jacobian.cpp
          kinematics/test_kinematic_model.cpp kinematics/test_bending_model.cpp kinematics/test_cosserat_model.cpp
  LIBS cannula_kinematics)
cannula_add_test(test_geometry
  SOURCES geometry/test_sphere.cpp
          geometry/test_sphere_mesh.cpp
          geometry/test_octree.cpp
          geometry/test_voxel_field.cpp
          geometry/test_mesh.cpp
          geometry/test_tetmesh.cpp
          geometry/test_distance_field.cpp
          geometry/test_field_overflow.cpp
          geometry/test_mesh_sign.cpp
          geometry/test_mesh_fcl_reference.cpp
          geometry/test_distance_request.cpp
          geometry/test_mesh_topology.cpp
          geometry/test_triangle_field.cpp
          geometry/test_mesh_cache.cpp
          geometry/test_vtk_file.cpp
          geometry/test_point_cloud.cpp
  LIBS cannula_geometry fcl ${OCTOMAP_LIBRARIES} assimp::assimp)
# The clean-up and field-build steps' private headers (geometry/mesh_topology.h,
# geometry/triangle_field.h).
target_include_directories(test_geometry PRIVATE ${PROJECT_SOURCE_DIR}/geometry)
# The octree tests build their maps with the OctoMap API.
target_include_directories(test_geometry SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
cannula_add_test(test_io
  SOURCES io/test_scene.cpp io/test_plan_io.cpp
  LIBS cannula_io nlohmann_json::nlohmann_json)
cannula_add_test(test_planner
  SOURCES planner/test_cost.cpp planner/test_cost_far_field.cpp planner/test_gradient_descent.cpp planner/test_validation.cpp
          planner/test_planner.cpp planner/test_cost_gradient.cpp
          planner/test_sqp_planner.cpp
          planner/test_octree_scenes.cpp
          planner/test_mesh_scenes.cpp
          planner/test_mesh_sign_plans.cpp
          planner/test_nonfinite.cpp
          planner/test_restarts.cpp
          planner/test_restart_schedule.cpp
          planner/test_model_interface.cpp
          planner/test_tip_table.cpp
          planner/test_physical_planning.cpp
          planner/test_lumen_plans.cpp
          planner/test_free_entry.cpp
          planner/test_free_entry_obstacles.cpp
  LIBS cannula_evaluation)
# The stopping rule's private header (planner/restart_schedule.h).
target_include_directories(test_planner PRIVATE ${PROJECT_SOURCE_DIR}/planner)
target_link_libraries(test_planner PRIVATE ${OCTOMAP_LIBRARIES} nlohmann_json::nlohmann_json)
target_include_directories(test_planner SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
# assets/anatomy: scene files always; generated obstacle files (build.sh) when present.
cannula_add_test(test_anatomy
  SOURCES anatomy/test_anatomy_scenes.cpp
  LIBS cannula_evaluation nlohmann_json::nlohmann_json)
# Labelmap obstacles: volumes written at test time by ITK itself and by
# nibabel (the system's python3, where python3-nibabel is installed).
find_program(CANNULA_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
# (Builds without ITK, see the top-level CMakeLists.txt, have no labelmaps.)
if(CANNULA_WITH_ITK)
cannula_add_test(test_labelmap
  SOURCES geometry/test_labelmap.cpp geometry/labelmap_itk_writer.cpp
  LIBS cannula_evaluation nlohmann_json::nlohmann_json ${ITK_LIBRARIES})
target_include_directories(test_labelmap PRIVATE ${PROJECT_SOURCE_DIR}/geometry)
target_include_directories(test_labelmap SYSTEM PRIVATE ${ITK_INCLUDE_DIRS})
# ITK's headers only in the writer (labelmap_itk_writer.h says why).
target_compile_definitions(test_labelmap PRIVATE
  CANNULA_SYSTEM_PYTHON="${CANNULA_SYSTEM_PYTHON}"
  CANNULA_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
add_dependencies(test_labelmap cannula)
endif()
target_compile_definitions(test_anatomy PRIVATE CANNULA_WITH_ITK=$<BOOL:${CANNULA_WITH_ITK}>)
# The free-entry obstacle tests skip the labelmap without ITK.
target_compile_definitions(test_planner PRIVATE CANNULA_WITH_ITK=$<BOOL:${CANNULA_WITH_ITK}>)
# Hostile and malformed files (issue 10): regular files only, header counts,
# the isolated assimp import (its private header), overflow-safe parsing.
cannula_add_test(test_malformed
  SOURCES geometry/test_malformed_files.cpp
  LIBS cannula_geometry)
target_include_directories(test_malformed PRIVATE ${PROJECT_SOURCE_DIR}/geometry)
cannula_add_test(test_cli_malformed
  SOURCES apps/test_cli_malformed.cpp
  LIBS cannula_io nlohmann_json::nlohmann_json)
add_dependencies(test_cli_malformed cannula)
cannula_add_test(test_cli
  SOURCES apps/test_cli.cpp apps/test_cli_numbers.cpp apps/test_cli_free_entry.cpp
  LIBS cannula_io nlohmann_json::nlohmann_json)
add_dependencies(test_cli cannula)
# visual: mesh export read back by our own readers and by assimp; the SVG
# figure parsed as XML by expat.
cannula_add_test(test_visual
  SOURCES visual/test_export.cpp visual/test_render.cpp visual/test_figure_steps.cpp
          visual/test_plan_page.cpp
  LIBS cannula_visual cannula_evaluation assimp::assimp EXPAT::EXPAT nlohmann_json::nlohmann_json)
# The figure's steps are private to the visual library (src/visual/figure_steps.h).
target_include_directories(test_visual PRIVATE ${PROJECT_SOURCE_DIR}/src)
cannula_add_test(test_cli_visual
  SOURCES apps/test_cli_visual.cpp
  LIBS cannula_io)
add_dependencies(test_cli_visual cannula)
# cannula view: the page's content, and headless Chromium's view of it
# (screenshots decoded with zlib).
cannula_add_test(test_cli_view
  SOURCES apps/test_cli_view.cpp
  LIBS cannula_io nlohmann_json::nlohmann_json ZLIB::ZLIB)
add_dependencies(test_cli_view cannula)

# Batch planning, reports, the paper's protocol and the sphere regression suite.
cannula_add_test(test_batch
  SOURCES evaluation/test_batch.cpp
  LIBS cannula_evaluation nlohmann_json::nlohmann_json)
# runBatch's steps are private to the evaluation library (src/evaluation/batch_steps.h).
target_include_directories(test_batch PRIVATE ${PROJECT_SOURCE_DIR}/src)
# `cannula bench`: statistics, scaling scenes, reports (evaluation/bench.h).
cannula_add_test(test_bench
  SOURCES evaluation/test_bench.cpp
  LIBS cannula_evaluation nlohmann_json::nlohmann_json)
# The reachability witness (evaluation/witness.h).
cannula_add_test(test_witness
  SOURCES evaluation/test_witness.cpp
  LIBS cannula_evaluation nlohmann_json::nlohmann_json)
cannula_add_test(test_cli_bench
  SOURCES apps/test_cli_bench.cpp
  LIBS cannula_io nlohmann_json::nlohmann_json)
add_dependencies(test_cli_bench cannula)
cannula_add_test(test_report
  SOURCES evaluation/test_report.cpp evaluation/test_paper_protocol.cpp
  LIBS cannula_evaluation EXPAT::EXPAT)
cannula_add_test(test_cli_batch
  SOURCES apps/test_cli_batch.cpp
  LIBS cannula_io nlohmann_json::nlohmann_json)
add_dependencies(test_cli_batch cannula)
cannula_add_test(test_cli_entries
  SOURCES apps/test_cli_entries.cpp
  LIBS cannula_evaluation nlohmann_json::nlohmann_json assimp::assimp EXPAT::EXPAT)
add_dependencies(test_cli_entries cannula)
cannula_add_test(test_regression
  SOURCES regression/test_regression.cpp
  LIBS cannula_evaluation)
target_compile_definitions(test_regression PRIVATE
  CANNULA_REGRESSION_DIR="${CMAKE_CURRENT_SOURCE_DIR}/regression")

# cannula batch as a Slurm job array on a single-node Slurm started by the
# test (tests/slurm/slurm_array_test.sh, scripts/batch.slurm): needs root and
# Debian's slurmctld, slurmd, slurm-client and munge; skipped (exit 77)
# without them or when the daemons cannot start.
add_test(NAME Slurm.JobArrayShardsMergeAndResume
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_array_test.sh $<TARGET_FILE:cannula>)
set_tests_properties(Slurm.JobArrayShardsMergeAndResume PROPERTIES
  SKIP_RETURN_CODE 77 TIMEOUT 400 LABELS slurm)

# The layers stay a stack: every source's includes go down it (layering/).
add_test(NAME Layering.IncludesGoDownTheStack
  COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layers.cmake)
add_test(NAME Layering.CheckerRefusesUpwardSidewaysAndThirdPartyIncludes
  COMMAND ${CMAKE_COMMAND} -DCHECKER=${CMAKE_CURRENT_SOURCE_DIR}/layering/check_layers.cmake
          -DWORK=${CMAKE_CURRENT_BINARY_DIR}/layering-work
          -P ${CMAKE_CURRENT_SOURCE_DIR}/layering/test_check_layers.cmake)

if(CANNULA_BUILD_BENCHMARKS)
  # Benchmarks (Google Benchmark): speed is measured here, never by timed unit
  # tests; run by hand (not registered with ctest).
  find_package(benchmark REQUIRED)
  add_executable(bench_geometry
    benchmarks/bench_octree.cpp
    benchmarks/bench_mesh.cpp
    benchmarks/bench_labelmap.cpp)
  target_link_libraries(bench_geometry PRIVATE cannula_geometry benchmark::benchmark)
  target_include_directories(bench_geometry PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(bench_geometry PRIVATE ${CANNULA_WARNINGS})

  # Planner speed: "sqp" against "paper" on the example and the paper's protocol
  # (run by hand, not registered with ctest).
  add_executable(bench_planner benchmarks/bench_planner.cpp)
  target_link_libraries(bench_planner PRIVATE cannula_evaluation benchmark::benchmark)
  target_compile_options(bench_planner PRIVATE ${CANNULA_WARNINGS})
  target_compile_definitions(bench_planner PRIVATE CANNULA_ASSETS_DIR="${PROJECT_SOURCE_DIR}/assets")
endif()

# Fuzz targets' entry functions, seeds and the crashers regression test
# (and, with CANNULA_BUILD_FUZZ, the libFuzzer executables): tests/fuzz.
add_subdirectory(fuzz)
