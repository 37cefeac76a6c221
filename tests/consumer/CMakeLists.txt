# A project outside cannula's tree, built against an installed prefix:
#   cmake -S tests/consumer -B build-consumer -DCMAKE_PREFIX_PATH=<prefix>
# scripts/consumer-test.sh installs cannula, builds this and runs it on the
# bundled example (CI runs it).
cmake_minimum_required(VERSION 3.16)
project(cannula_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(cannula 0.1 REQUIRED)
message(STATUS "cannula ${cannula_VERSION} from ${cannula_DIR}")

add_executable(plan_example plan_example.cpp)
target_link_libraries(plan_example PRIVATE cannula::planner cannula::io)

# Every installed public header compiles on its own against the prefix (no
# include of a private or source-tree header).
get_filename_component(cannula_prefix "${cannula_DIR}/../../.." ABSOLUTE)
file(GLOB_RECURSE cannula_headers RELATIVE "${cannula_prefix}/include"
  "${cannula_prefix}/include/cannula/*.h")
set(header_sources "")
foreach(header ${cannula_headers})
  string(MAKE_C_IDENTIFIER "${header}" id)
  set(source "${CMAKE_CURRENT_BINARY_DIR}/headers/${id}.cpp")
  file(WRITE "${source}" "#include \"${header}\"\n")
  list(APPEND header_sources "${source}")
endforeach()
list(LENGTH header_sources header_count)
message(STATUS "cannula: ${header_count} installed headers, each compiled alone")
add_library(each_header_alone OBJECT ${header_sources})
target_link_libraries(each_header_alone PRIVATE cannula::evaluation cannula::visual)
