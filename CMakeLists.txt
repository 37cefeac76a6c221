cmake_minimum_required(VERSION 3.16)
project(cannula VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# No -march=native: Debian's libfcl is built for the generic target, and
# Eigen types crossing into it must keep the same alignment.

option(CANNULA_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CANNULA_BUILD_BENCHMARKS "Build the Google Benchmark programs (tests/benchmarks)" ON)

# The Python module `cannula` (python/, docs/python.md): on by default when
# pybind11 and the Python headers are found (Debian: python3-pybind11,
# pybind11-dev, python3-dev). The interpreter is Python_EXECUTABLE, by default
# Debian's /usr/bin/python3 (the one with python3-numpy), not whichever
# python3 comes first on PATH.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the module is built for")
endif()
find_package(Python 3.7 QUIET COMPONENTS Interpreter Development.Module)
if(Python_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(pybind11_FOUND)
  set(CANNULA_PYTHON_DEFAULT ON)
else()
  set(CANNULA_PYTHON_DEFAULT OFF)
endif()
option(CANNULA_BUILD_PYTHON "Build the Python module (needs pybind11)" ${CANNULA_PYTHON_DEFAULT})
if(CANNULA_BUILD_PYTHON AND NOT pybind11_FOUND)
  message(FATAL_ERROR "CANNULA_BUILD_PYTHON is on but pybind11 or the Python ${Python_EXECUTABLE} "
                      "headers were not found (Debian: pybind11-dev python3-dev)")
endif()
if(CANNULA_BUILD_PYTHON)
  # The static layer libraries are linked into the module, a shared object.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()
message(STATUS "cannula: Python module ${CANNULA_BUILD_PYTHON}")

include(GNUInstallDirs)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

set(CANNULA_WARNINGS -Wall -Wextra -Wpedantic)

# The layers, each one library and one folder, each linking only the layers
# below it (tests/layering checks the includes):
#   core <- kinematics <- geometry <- planner <- io <- {visual, evaluation} <- apps

# --- core: errors, units, whole-file reading and atomic writing --------------
add_library(cannula_core
  src/core/error.cpp
  src/core/units.cpp
  src/core/files.cpp
  src/core/disk_cache.cpp
  src/core/xml.cpp)
add_library(cannula::core ALIAS cannula_core)
target_include_directories(cannula_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_options(cannula_core PRIVATE ${CANNULA_WARNINGS})

# --- kinematics: tubes, backbones, Jacobians ----------------------------------
add_library(cannula_kinematics
  src/kinematics/tube_set.cpp
  src/kinematics/backbone.cpp
  src/kinematics/kinematic_model.cpp
  src/kinematics/jacobian.cpp
  src/kinematics/bending_model.cpp
  src/kinematics/cosserat_model.cpp)
add_library(cannula::kinematics ALIAS cannula_kinematics)
target_link_libraries(cannula_kinematics PUBLIC cannula_core Eigen3::Eigen)
target_compile_options(cannula_kinematics PRIVATE ${CANNULA_WARNINGS})

# --- geometry: the only layer that sees assimp, OctoMap or ITK ---------------
add_library(cannula_geometry
  geometry/obstacle_spec.cpp
  geometry/sphere.cpp
  geometry/obstacle_set.cpp
  geometry/loader.cpp
  geometry/octree_obstacle.cpp
  geometry/labelmap_obstacle.cpp
  geometry/labelmap_file.cpp
  geometry/mesh_obstacle.cpp
  geometry/mesh_topology.cpp
  geometry/triangle_bvh.cpp
  geometry/distance_field.cpp
  geometry/triangle_field.cpp
  geometry/voxel_field.cpp
  geometry/mesh_file.cpp
  geometry/file_check.cpp
  geometry/safe_import.cpp
  geometry/tetmesh_file.cpp
  geometry/vtk_file.cpp
  geometry/sphere_mesh.cpp
  geometry/stl_writer.cpp
  geometry/point_cloud.cpp
  geometry/complement_obstacle.cpp)
add_library(cannula::geometry ALIAS cannula_geometry)
target_link_libraries(cannula_geometry PUBLIC cannula_kinematics)
# OctoMap occupancy grids (octree_obstacle.cpp): its imported targets, whose
# config also defines plain variables (include folders).
find_package(octomap REQUIRED)
target_include_directories(cannula_geometry SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(cannula_geometry PRIVATE octomap octomath)
# Triangle meshes (mesh_file.cpp) through assimp.
find_package(assimp REQUIRED)
target_link_libraries(cannula_geometry PRIVATE assimp::assimp)
# VTK files (vtk_file.cpp): XML through expat, compressed arrays through zlib.
find_package(EXPAT REQUIRED)
target_link_libraries(cannula_geometry PRIVATE EXPAT::EXPAT)
# Label volumes (labelmap_itk.cpp, the only file including ITK, and no
# Eigen: ITK's headers carry their own) through ITK's image reader: NIfTI,
# NRRD and MetaImage. Debian's ITK 5.2 headers accept GCC only; clang (the
# fuzz build) includes them through geometry/itk_headers.h, which gives
# them GCC's feature table. Another compiler has no labelmap obstacles:
# labelmap_no_itk.cpp refuses each one with that reason.
set(CANNULA_ITK_COMPONENTS ITKCommon ITKIOImageBase ITKIONIFTI ITKIONRRD ITKIOMeta)
if(CMAKE_CXX_COMPILER_ID MATCHES "^(GNU|Clang)$")
  set(CANNULA_WITH_ITK ON)
  # ITK's config loads every module's config first, HDF5's among them, whose
  # FindHDF5 compiles a C test: C must be enabled (nothing of cannula is C).
  enable_language(C)
  find_package(ITK 5 REQUIRED COMPONENTS ${CANNULA_ITK_COMPONENTS})
  target_sources(cannula_geometry PRIVATE geometry/labelmap_itk.cpp)
  target_include_directories(cannula_geometry SYSTEM PRIVATE ${ITK_INCLUDE_DIRS})
  target_link_libraries(cannula_geometry PRIVATE ${ITK_LIBRARIES})
else()
  set(CANNULA_WITH_ITK OFF)
  message(STATUS "cannula: no labelmap obstacles in this build: Debian's ITK headers accept "
                 "GCC and (through geometry/itk_headers.h) clang, not ${CMAKE_CXX_COMPILER_ID}")
  target_sources(cannula_geometry PRIVATE geometry/labelmap_no_itk.cpp)
endif()
# zlib: the compressed arrays of VTK XML files, and gzip-compressed label
# volumes checked whole before ITK reads them.
find_package(ZLIB REQUIRED)
target_link_libraries(cannula_geometry PRIVATE ZLIB::ZLIB)
target_compile_options(cannula_geometry PRIVATE ${CANNULA_WARNINGS})

# --- planner -----------------------------------------------------------------
add_library(cannula_planner
  planner/cost.cpp
  planner/far_field.cpp
  planner/gradient_descent.cpp
  planner/paper_solver.cpp
  planner/sqp_solver.cpp
  planner/validation.cpp
  planner/restart_schedule.cpp
  planner/tip_table.cpp
  planner/planner.cpp
  planner/entry_space.cpp)
add_library(cannula::planner ALIAS cannula_planner)
target_link_libraries(cannula_planner PUBLIC cannula_geometry cannula_kinematics PRIVATE Threads::Threads)
# SLSQP for the "sqp" method (planner/sqp_solver.cpp).
find_package(NLopt REQUIRED)
target_link_libraries(cannula_planner PRIVATE NLopt::nlopt)
# The global stage's k-d tree of sampled tips (planner/tip_table.cpp);
# header-only, so installed consumers do not need it.
find_package(nanoflann REQUIRED)
target_link_libraries(cannula_planner PRIVATE $<BUILD_INTERFACE:nanoflann::nanoflann>)
# geometry/point_cloud.cpp: the point cloud obstacle's k-d tree
target_link_libraries(cannula_geometry PRIVATE $<BUILD_INTERFACE:nanoflann::nanoflann>)
target_compile_options(cannula_planner PRIVATE ${CANNULA_WARNINGS})

# --- io: scene, plan and result files (CONTRACT) -----------------------------
add_library(cannula_io
  src/io/json_reader.cpp
  src/io/scene.cpp
  src/io/plan_io.cpp
  src/io/results.cpp)
add_library(cannula::io ALIAS cannula_io)
target_link_libraries(cannula_io PUBLIC cannula_planner PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(cannula_io PRIVATE ${CANNULA_WARNINGS})

# --- visual: mesh export and SVG figures of plans ----------------------------
add_library(cannula_visual
  src/visual/tube_surface.cpp
  src/visual/plan_view.cpp
  src/visual/mesh_export.cpp
  src/visual/figure.cpp
  src/visual/plan_page.cpp)
add_library(cannula::visual ALIAS cannula_visual)
target_link_libraries(cannula_visual PUBLIC cannula_io PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(cannula_visual PRIVATE ${CANNULA_WARNINGS})

# --- evaluation: problems from scenes, batch, bench, reports, the paper's protocol
add_library(cannula_evaluation
  src/evaluation/problem.cpp
  src/evaluation/batch.cpp
  src/evaluation/entry_map.cpp
  src/evaluation/bench.cpp
  src/evaluation/report.cpp
  src/evaluation/statistics.cpp
  src/evaluation/paper_protocol.cpp
  src/evaluation/witness.cpp)
add_library(cannula::evaluation ALIAS cannula_evaluation)
target_link_libraries(cannula_evaluation PUBLIC cannula_io
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
target_compile_options(cannula_evaluation PRIVATE ${CANNULA_WARNINGS})

# --- the command line --------------------------------------------------------
add_executable(cannula
  apps/main.cpp
  apps/plan_command.cpp
  apps/visual_commands.cpp
  apps/batch_command.cpp
  apps/entries_command.cpp
  apps/progress.cpp
  apps/generate_command.cpp
  apps/report_command.cpp
  apps/bench_command.cpp)
target_link_libraries(cannula PRIVATE cannula_evaluation cannula_visual CLI11::CLI11
                                      nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(cannula PRIVATE CANNULA_VERSION="${PROJECT_VERSION}")
target_compile_options(cannula PRIVATE ${CANNULA_WARNINGS})

# --- install: headers, libraries, the executable and the CMake package -------
set(CANNULA_LAYERS core kinematics geometry planner io visual evaluation)
foreach(layer ${CANNULA_LAYERS})
  set_target_properties(cannula_${layer} PROPERTIES EXPORT_NAME ${layer})
endforeach()
list(TRANSFORM CANNULA_LAYERS PREPEND cannula_ OUTPUT_VARIABLE CANNULA_LAYER_TARGETS)
install(TARGETS ${CANNULA_LAYER_TARGETS} EXPORT cannulaTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS cannula RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/cannula DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(CANNULA_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/cannula)
install(EXPORT cannulaTargets NAMESPACE cannula:: DESTINATION ${CANNULA_CMAKE_DIR})
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/cannulaConfig.cmake.in
  ${PROJECT_BINARY_DIR}/cannulaConfig.cmake INSTALL_DESTINATION ${CANNULA_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/cannulaConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/cannulaConfig.cmake ${PROJECT_BINARY_DIR}/cannulaConfigVersion.cmake
  DESTINATION ${CANNULA_CMAKE_DIR})

if(CANNULA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(CANNULA_BUILD_PYTHON)
  add_subdirectory(python)
endif()
