cmake_minimum_required(VERSION 3.25)
project(translucent VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(TL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TL_NATIVE "Optimise for the build machine's CPU (-march=native)" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(TL_NATIVE)
  add_compile_options(-march=native)
endif()
if(TL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(OpenMP REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenEXR 3 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
set(HDF5_PREFER_PARALLEL OFF)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(GTest REQUIRED)

configure_file(lib/util/version.h.in ${CMAKE_BINARY_DIR}/generated/util/version.h @ONLY)

# The library: every lib/<area>/<unit>.cpp except tests.
file(GLOB_RECURSE TL_LIB_SOURCES CONFIGURE_DEPENDS lib/*.cpp)
list(FILTER TL_LIB_SOURCES EXCLUDE REGEX "_test\\.cpp$")
add_library(translucent STATIC ${TL_LIB_SOURCES})
target_include_directories(translucent PUBLIC lib ${CMAKE_BINARY_DIR}/generated ${HDF5_INCLUDE_DIRS})
target_compile_definitions(translucent PUBLIC ${HDF5_DEFINITIONS})
target_link_libraries(translucent PUBLIC
  ${HDF5_C_LIBRARIES} OpenEXR::OpenEXR ${OpenCV_LIBS} Eigen3::Eigen
  nlohmann_json::nlohmann_json CLI11::CLI11 OpenSSL::Crypto OpenMP::OpenMP_CXX)

# Tools: one binary per tools/<name>/main.cpp, all in build/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
file(GLOB TL_TOOL_DIRS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*)
foreach(dir ${TL_TOOL_DIRS})
  if(EXISTS ${dir}/main.cpp)
    get_filename_component(tool ${dir} NAME)
    add_executable(${tool} ${dir}/main.cpp)
    target_link_libraries(${tool} PRIVATE translucent)
    list(APPEND TL_TOOLS ${tool})
  endif()
endforeach()

enable_testing()

# Unit tests: every lib/**/*_test.cpp in one GoogleTest binary, each test its own CTest entry.
file(GLOB_RECURSE TL_TEST_SOURCES CONFIGURE_DEPENDS lib/*_test.cpp)
add_executable(unit_tests ${TL_TEST_SOURCES})
target_link_libraries(unit_tests PRIVATE translucent GTest::gtest GTest::gtest_main GTest::gmock)
include(GoogleTest)
gtest_discover_tests(unit_tests WORKING_DIRECTORY ${CMAKE_BINARY_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES ENVIRONMENT "TL_SOURCE_DIR=${CMAKE_SOURCE_DIR}")

# Test-support programs (tests/support/<name>.cpp): fixture writers the CLI suites call, built
# with the tests into build/test-bin, kept off the tools' PATH entry and never installed.
file(GLOB TL_SUPPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/support/*.cpp)
foreach(src ${TL_SUPPORT_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE translucent)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/test-bin)
endforeach()

# CLI tests: one CTest entry per tests/cli/*.bats suite.
find_program(BATS bats REQUIRED)
file(GLOB TL_BATS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/cli/*.bats)
foreach(suite ${TL_BATS})
  get_filename_component(name ${suite} NAME_WE)
  add_test(NAME cli.${name} COMMAND ${BATS} ${suite})
  set_tests_properties(cli.${name} PROPERTIES
    ENVIRONMENT "TL_BIN=${CMAKE_BINARY_DIR}/bin;TL_TEST_BIN=${CMAKE_BINARY_DIR}/test-bin;TL_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endforeach()

# Benchmarks: built on demand (make bench), never run by CTest. bench/<name>.cpp becomes
# build/bin/bench_<name>: the prefix keeps a tool's benchmark from clashing with the tool.
file(GLOB TL_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cpp)
find_package(benchmark QUIET)
foreach(src ${TL_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(bench_${name} EXCLUDE_FROM_ALL ${src})
  target_link_libraries(bench_${name} PRIVATE translucent)
  if(benchmark_FOUND)
    target_link_libraries(bench_${name} PRIVATE benchmark::benchmark)
  endif()
  list(APPEND TL_BENCHES bench_${name})
endforeach()
if(TL_BENCHES)
  add_custom_target(benchmarks DEPENDS ${TL_BENCHES})
endif()
