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

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

set(CANNULA_WARNINGS -Wall -Wextra -Wpedantic)

# --- kinematics and io (with the shared core utilities) ---------------------
add_library(cannula_kinematics
  src/core/error.cpp
  src/core/units.cpp
  src/kinematics/tube_set.cpp
  src/kinematics/backbone.cpp
  src/kinematics/kinematic_model.cpp
  src/kinematics/jacobian.cpp
  src/io/json_reader.cpp
  src/io/scene.cpp
  src/io/plan_io.cpp
  src/io/results.cpp
  src/io/paper_protocol.cpp
  src/io/report.cpp)
add_library(cannula::kinematics ALIAS cannula_kinematics)
target_include_directories(cannula_kinematics PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(cannula_kinematics PUBLIC Eigen3::Eigen PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(cannula_kinematics PRIVATE ${CANNULA_WARNINGS})

# --- geometry: the only layer that sees FCL, assimp or OctoMap ---------------
add_library(cannula_geometry
  geometry/sphere.cpp
  geometry/obstacle_set.cpp
  geometry/loader.cpp
  geometry/octree_obstacle.cpp
  geometry/mesh_obstacle.cpp
  geometry/triangle_bvh.cpp
  geometry/distance_field.cpp
  geometry/mesh_file.cpp
  geometry/file_check.cpp
  geometry/safe_import.cpp
  geometry/tetmesh_file.cpp)
add_library(cannula::geometry ALIAS cannula_geometry)
target_link_libraries(cannula_geometry PUBLIC cannula_kinematics)
# OctoMap occupancy grids (octree_obstacle.cpp); its config defines plain variables.
find_package(octomap REQUIRED)
find_package(fcl REQUIRED)
target_include_directories(cannula_geometry SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(cannula_geometry PRIVATE fcl ${OCTOMAP_LIBRARIES})
# Triangle meshes (mesh_file.cpp) through assimp.
find_package(assimp REQUIRED)
target_link_libraries(cannula_geometry PRIVATE assimp::assimp)
target_compile_options(cannula_geometry PRIVATE ${CANNULA_WARNINGS})

# --- planner -----------------------------------------------------------------
add_library(cannula_planner
  planner/cost.cpp
  planner/gradient_descent.cpp
  planner/paper_solver.cpp
  planner/sqp_solver.cpp
  planner/validation.cpp
  planner/planner.cpp
  planner/problem.cpp
  planner/batch.cpp
  planner/bench.cpp)
add_library(cannula::planner ALIAS cannula_planner)
target_link_libraries(cannula_planner PUBLIC cannula_geometry cannula_kinematics PRIVATE Threads::Threads)
# SLSQP for the "sqp" method (planner/sqp_solver.cpp).
find_package(NLopt REQUIRED)
target_link_libraries(cannula_planner PRIVATE NLopt::nlopt)
# The `cannula bench` JSON report (planner/bench.cpp).
target_link_libraries(cannula_planner PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(cannula_planner PRIVATE ${CANNULA_WARNINGS})

# --- visual: mesh export and SVG figures of plans ----------------------------
add_library(cannula_visual
  src/visual/tube_surface.cpp
  src/visual/plan_view.cpp
  src/visual/mesh_export.cpp
  src/visual/figure.cpp)
add_library(cannula::visual ALIAS cannula_visual)
target_link_libraries(cannula_visual PUBLIC cannula_planner)
target_compile_options(cannula_visual PRIVATE ${CANNULA_WARNINGS})

# --- the command line --------------------------------------------------------
add_executable(cannula
  apps/main.cpp
  apps/plan_command.cpp
  apps/visual_commands.cpp
  apps/batch_command.cpp
  apps/generate_command.cpp
  apps/report_command.cpp
  apps/bench_command.cpp)
target_link_libraries(cannula PRIVATE cannula_planner cannula_visual CLI11::CLI11 Threads::Threads)
target_compile_definitions(cannula PRIVATE CANNULA_VERSION="${PROJECT_VERSION}")
target_compile_options(cannula PRIVATE ${CANNULA_WARNINGS})

if(CANNULA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
