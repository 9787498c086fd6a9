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
# Under AddressSanitizer, Eigen stops trusting malloc's 16-byte alignment and pads and frees
# its blocks by hand; memory an uninstrumented library's Eigen (pagmo2's CMA-ES) allocated
# would then be freed as padded: a false heap-buffer-overflow. Both glibc's and the sanitizer's
# malloc align to 16 bytes, all Eigen needs without -march=native (AVX wants 32).
if((TL_SANITIZE OR TL_FUZZ) AND NOT TL_NATIVE)
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
if(TL_SANITIZE)
  # -O1 -g1 after the build type's -O2 -g: each takes a quarter off the compile time (CI
  # builds this too); -O1 is AddressSanitizer's advised level, and line tables (-g1) are all
  # its reports need.
  add_compile_options(-O1 -g1 -fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer builds (`make fuzz`, clang only): everything instrumented for coverage and the
# sanitizers; the harnesses (tests/fuzz) link libFuzzer's main().
# The factor tools share their work over MPI when started by mpirun or srun (docs/scaling.md);
# OFF builds them for one process only.
option(TL_MPI "Build the factor tools with MPI (OpenMPI)" ON)
option(TL_FUZZ "Build the fuzz harnesses with libFuzzer (clang)" OFF)
if(TL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TL_FUZZ needs clang (CXX=clang++-14); libFuzzer is part of clang")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(OpenMP REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenEXR 3 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
# The projector window is drawn with xcb, not a toolkit (lib/acquire/projectors.cpp says why).
pkg_check_modules(XCB REQUIRED IMPORTED_TARGET xcb)
find_package(Ceres 2 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# pagmo2: the GA (sga), cmaes and de that svd-ga searches its transformation with.
find_package(pagmo REQUIRED)
set(HDF5_PREFER_PARALLEL OFF)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(GTest REQUIRED)
# OpenBLAS (Debian's OpenMP build): sgemm kernels picked for the CPU at run time (AVX2,
# AVX-512) without -march=native, and safe to call from inside OpenMP parallel regions.
pkg_check_modules(OPENBLAS REQUIRED IMPORTED_TARGET openblas)

configure_file(lib/util/version.h.in ${CMAKE_BINARY_DIR}/generated/util/version.h @ONLY)

# The library: every lib/<area>/<unit>.cpp except tests.
file(GLOB_RECURSE TL_LIB_SOURCES CONFIGURE_DEPENDS lib/*.cpp)
list(FILTER TL_LIB_SOURCES EXCLUDE REGEX "_test\\.cpp$")
# lib/mpi: one implementation of the wrapper, MPI's or one process's.
if(TL_MPI)
  list(FILTER TL_LIB_SOURCES EXCLUDE REGEX "lib/mpi/serial\\.cpp$")
else()
  list(FILTER TL_LIB_SOURCES EXCLUDE REGEX "lib/mpi/openmpi\\.cpp$")
endif()
add_library(translucent STATIC ${TL_LIB_SOURCES})
target_include_directories(translucent PUBLIC lib ${CMAKE_BINARY_DIR}/generated ${HDF5_INCLUDE_DIRS})
target_compile_definitions(translucent PUBLIC ${HDF5_DEFINITIONS})
target_link_libraries(translucent PUBLIC
  ${HDF5_C_LIBRARIES} OpenEXR::OpenEXR ${OpenCV_LIBS} Eigen3::Eigen
  nlohmann_json::nlohmann_json CLI11::CLI11 OpenSSL::Crypto OpenMP::OpenMP_CXX Ceres::ceres
  PkgConfig::OPENBLAS Pagmo::pagmo)
if(TL_MPI)
  find_package(MPI REQUIRED COMPONENTS C)
  # <mpi.h> stays inside lib/mpi/openmpi.cpp.
  target_link_libraries(translucent PRIVATE MPI::MPI_C)
endif()
# Aravis and xcb headers stay inside lib/acquire's .cpp files.
target_link_libraries(translucent PRIVATE PkgConfig::ARAVIS PkgConfig::XCB)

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

# Man pages: docs/tools/<tool>.md (NAME, SYNOPSIS, DESCRIPTION, ...) through pandoc into
# build/man/man1/<tool>.1, the Markdown staying the one source of both.
find_program(PANDOC pandoc REQUIRED)
file(GLOB TL_TOOL_DOCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/docs/tools/*.md)
foreach(doc ${TL_TOOL_DOCS})
  get_filename_component(page ${doc} NAME_WE)
  set(man ${CMAKE_BINARY_DIR}/man/man1/${page}.1)
  add_custom_command(OUTPUT ${man}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/man/man1
    COMMAND ${PANDOC} --standalone --from markdown --to man --shift-heading-level-by=-1
            --metadata section=1 --metadata "header=translucent manual"
            --metadata "footer=translucent ${PROJECT_VERSION}" ${doc} -o ${man}
    DEPENDS ${doc} VERBATIM COMMENT "man page ${page}.1")
  list(APPEND TL_MAN_PAGES ${man})
endforeach()
add_custom_target(man ALL DEPENDS ${TL_MAN_PAGES})

# make install PREFIX=...: the tools into bin/, the recipes, examples (materials, rigs,
# projections) and schemas into share/translucent/, the man pages into share/man/man1, the
# docs into share/doc/translucent. The installed recipes take their tools from the prefix:
# pipelines/install.mk (written at install time) sets BIN, which common.mk reads.
include(GNUInstallDirs)
install(TARGETS ${TL_TOOLS} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY pipelines schemas examples DESTINATION ${CMAKE_INSTALL_DATADIR}/translucent)
install(FILES ${TL_MAN_PAGES} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} PATTERN "tools" EXCLUDE)
install(CODE "
  set(bin \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}\")
  file(WRITE \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_DATADIR}/translucent/pipelines/install.mk\"
       \"# Written by make install: the installed recipes run the installed tools.\\nBIN ?= \${bin}\\n\")")

enable_testing()

# Unit tests: every lib/**/*_test.cpp in one GoogleTest binary, each test its own CTest entry.
# The Aravis tests (aravis_*_test.cpp) need a fake camera process and have binaries of their own.
file(GLOB_RECURSE TL_TEST_SOURCES CONFIGURE_DEPENDS lib/*_test.cpp)
list(FILTER TL_TEST_SOURCES EXCLUDE REGEX "/aravis_[a-z_]*_test\\.cpp$")
add_executable(unit_tests ${TL_TEST_SOURCES})
target_link_libraries(unit_tests PRIVATE translucent GTest::gtest GTest::gtest_main GTest::gmock
  PkgConfig::XCB)
target_include_directories(unit_tests PRIVATE ${CMAKE_SOURCE_DIR}/tests)

include(GoogleTest)
# Labels: unit (GoogleTest), fuzz (the fuzz corpus replayed), cli (bats) and, in sanitized
# builds only, bad-input (the bats cases tagged bad-input): `ctest -L unit` and so on.
gtest_discover_tests(unit_tests WORKING_DIRECTORY ${CMAKE_BINARY_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES LABELS unit ENVIRONMENT "TL_SOURCE_DIR=${CMAKE_SOURCE_DIR}")

# Fuzz harnesses: one per tests/fuzz/<name>.cpp, in build/fuzz. With TL_FUZZ each is a libFuzzer
# binary (`make fuzz`); otherwise tests/fuzz/replay.cpp gives it a main() that runs its corpus
# (tests/fuzz/corpus/<name>: seeds and every input that once was a finding) as a CTest test.
file(GLOB TL_FUZZ_SOURCES CONFIGURE_DEPENDS tests/fuzz/*.cpp)
list(FILTER TL_FUZZ_SOURCES EXCLUDE REGEX "/replay\\.cpp$")
foreach(src ${TL_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  if(TL_FUZZ)
    add_executable(fuzz_${name} ${src})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    set(run -runs=0)
  else()
    add_executable(fuzz_${name} ${src} tests/fuzz/replay.cpp)
    set(run)
  endif()
  target_link_libraries(fuzz_${name} PRIVATE translucent)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  add_test(NAME fuzz.${name} COMMAND fuzz_${name} ${run} ${CMAKE_SOURCE_DIR}/tests/fuzz/corpus/${name})
  set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz
    ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_SOURCE_DIR}/tests/fuzz/lsan.supp")
  list(APPEND TL_FUZZERS fuzz_${name})
endforeach()
add_custom_target(fuzzers DEPENDS ${TL_FUZZERS})

# Test-support programs (tests/support/<name>.cpp): fixture writers the CLI suites call, built
# with the tests into build/test-bin, kept off the tools' PATH entry and never installed.
file(GLOB TL_SUPPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/support/*.cpp)
# fake_gv_camera.cpp is the Aravis tests' fixture library, not a program.
list(FILTER TL_SUPPORT_SOURCES EXCLUDE REGEX "fake_gv_camera\\.cpp$")
# Programs are named tl-<name> (underscores as dashes): raw_fixture.cpp -> tl-raw-fixture.
foreach(src ${TL_SUPPORT_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "_" "-" support "${name}")
  if(NOT support MATCHES "^tl-")
    set(support "tl-${support}")
  endif()
  add_executable(${support} ${src})
  target_link_libraries(${support} PRIVATE translucent)
  target_include_directories(${support} PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  set_target_properties(${support} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/test-bin)
endforeach()

# Aravis camera tests, against arv-fake-gv-camera-0.8 on 127.0.0.1. Only one fake camera can
# hold the GigE Vision control port 3956 at a time: the RESOURCE_LOCK serialises these tests
# within one ctest run, the fixture's flock across checkouts and runs.
find_program(ARV_FAKE_GV_CAMERA arv-fake-gv-camera-0.8 REQUIRED)
add_library(tl_test_support STATIC tests/support/fake_gv_camera.cpp)
target_compile_definitions(tl_test_support PRIVATE TL_ARV_FAKE_GV_CAMERA="${ARV_FAKE_GV_CAMERA}")
target_include_directories(tl_test_support PUBLIC tests/support)
target_link_libraries(tl_test_support PUBLIC translucent)
add_executable(aravis_tests lib/acquire/aravis_camera_test.cpp)
target_link_libraries(aravis_tests PRIVATE translucent tl_test_support GTest::gtest GTest::gtest_main)
gtest_discover_tests(aravis_tests WORKING_DIRECTORY ${CMAKE_BINARY_DIR} DISCOVERY_TIMEOUT 60
  PROPERTIES LABELS unit RESOURCE_LOCK fake_gv_camera TIMEOUT 120
  ENVIRONMENT "TL_SOURCE_DIR=${CMAKE_SOURCE_DIR}")

# Packet loss for the loss tests: an LD_PRELOAD shim (test-only, never installed) dropping a
# seeded fraction of GigE Vision stream datagrams. Built without sanitizers: it is preloaded
# ahead of the sanitizer runtime, which therefore must not be its dependency.
add_library(tl_udp_loss SHARED tests/support/udp_loss.c)
set_target_properties(tl_udp_loss PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/test-lib)
target_link_libraries(tl_udp_loss PRIVATE ${CMAKE_DL_LIBS})
set(TL_LOSS_ENV "LD_PRELOAD=$<TARGET_FILE:tl_udp_loss>")
if(TL_SANITIZE)
  target_compile_options(tl_udp_loss PRIVATE -fno-sanitize=all)
  target_link_options(tl_udp_loss PRIVATE -fno-sanitize=all)
  list(APPEND TL_LOSS_ENV "ASAN_OPTIONS=verify_asan_link_order=0")
endif()
add_executable(aravis_loss_tests lib/acquire/aravis_loss_test.cpp)
target_link_libraries(aravis_loss_tests PRIVATE translucent tl_test_support GTest::gtest GTest::gtest_main)
add_dependencies(aravis_loss_tests tl_udp_loss)
# name | loss ratio | datagrams dropped first | tests
set(TL_LOSS_CASES
  "2pct|0.02|0|UdpLoss.FramesWholeRate:UdpLoss.BracketCompletesThroughRetries"
  "10pct|0.10|0|UdpLoss.FramesWholeRate:UdpLoss.BracketCompletesThroughRetries"
  "60pct|0.60|0|UdpLoss.HopelessLossIsAClearError"
  "blackout|0|36|UdpLoss.BlackoutTimesOutThenRecovers")
foreach(case ${TL_LOSS_CASES})
  string(REPLACE "|" ";" fields "${case}")
  list(GET fields 0 name)
  list(GET fields 1 ratio)
  list(GET fields 2 first)
  list(GET fields 3 filter)
  add_test(NAME aravis_loss.${name} COMMAND aravis_loss_tests --gtest_filter=${filter})
  set_tests_properties(aravis_loss.${name} PROPERTIES LABELS unit RESOURCE_LOCK fake_gv_camera TIMEOUT 120
    ENVIRONMENT "${TL_LOSS_ENV};TL_UDP_LOSS=${ratio};TL_UDP_LOSS_FIRST=${first};TL_UDP_LOSS_SEED=7")
endforeach()

# CLI tests: one CTest entry per tests/cli/*.bats suite.
find_program(BATS bats REQUIRED)
file(GLOB TL_BATS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/cli/*.bats)
# A sanitized build also has bad-input.<suite>: the suite's cases tagged
# `# bats test_tags=bad-input` (bad files and options: the sanitizers' best prey), what
# `make test-sanitized` (and so CI) runs of the bats suites.
foreach(suite ${TL_BATS})
  get_filename_component(name ${suite} NAME_WE)
  set(tests cli.${name})
  add_test(NAME cli.${name} COMMAND ${BATS} ${suite})
  set_tests_properties(cli.${name} PROPERTIES LABELS cli)
  if(TL_SANITIZE)
    file(READ ${suite} text)
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${suite})  # re-read on edit
  endif()
  if(TL_SANITIZE AND text MATCHES "test_tags=bad-input")
    add_test(NAME bad-input.${name} COMMAND ${BATS} --filter-tags bad-input ${suite})
    set_tests_properties(bad-input.${name} PROPERTIES LABELS bad-input)
    list(APPEND tests bad-input.${name})
  endif()
  if(name STREQUAL "cam-bracket")
    set_tests_properties(${tests} PROPERTIES RESOURCE_LOCK fake_gv_camera)
  endif()
  set_tests_properties(${tests} PROPERTIES
    ENVIRONMENT "TL_BIN=${CMAKE_BINARY_DIR}/bin;TL_TEST_BIN=${CMAKE_BINARY_DIR}/test-bin;TL_SOURCE_DIR=${CMAKE_SOURCE_DIR};TL_MPI=${TL_MPI};TL_MPIEXEC=${MPIEXEC_EXECUTABLE}")
endforeach()

# Benchmarks: built on demand (make bench), never run by CTest. bench/<name>.cpp becomes
# build/bin/bench_<name>: the prefix keeps a tool's benchmark from clashing with the tool.
file(GLOB TL_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cpp)
find_package(benchmark QUIET)
foreach(src ${TL_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(bench_${name} EXCLUDE_FROM_ALL ${src})
  target_link_libraries(bench_${name} PRIVATE translucent)
  target_include_directories(bench_${name} PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  if(benchmark_FOUND)
    target_link_libraries(bench_${name} PRIVATE benchmark::benchmark)
  endif()
  list(APPEND TL_BENCHES bench_${name})
endforeach()
if(TL_BENCHES)
  add_custom_target(benchmarks DEPENDS ${TL_BENCHES})
endif()
