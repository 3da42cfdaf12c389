cmake_minimum_required(VERSION 3.25)
project(mixture VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(MIXTURE_BUILD_TESTS "Build the GoogleTest suite" ON)
# The libFuzzer targets of the parsers of outside bytes (tests/fuzz, docs/security.md "Fuzzing"):
# a build of its own (build-fuzz/, clang, ASan + UBSan) with only the rooms they need, no
# LibTorch and no test suite. deploy/fuzz.sh configures, builds and runs it.
option(MIXTURE_FUZZ "Build only the libFuzzer targets (clang; its own build folder)" OFF)

find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
if(NOT MIXTURE_FUZZ)
  find_package(Torch REQUIRED)
endif()
find_package(CycloneDDS REQUIRED)

# Warnings apply to our own targets only; third-party headers come in as system includes.
function(mixture_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
endfunction()

if(MIXTURE_FUZZ)
  include(tests/fuzz/fuzz.cmake)
  return()
endif()

# Rooms from the bottom up (docs/architecture.md has the graph; tests/architecture checks it).
add_subdirectory(idl)
add_subdirectory(common)
add_subdirectory(core)
add_subdirectory(envs)
add_subdirectory(common/dds)
add_subdirectory(kernels)
add_subdirectory(model)
add_subdirectory(actor)
add_subdirectory(replay)
add_subdirectory(learner)
add_subdirectory(run)
add_subdirectory(ui)
add_subdirectory(study)
add_subdirectory(tools)
include(cmake/architecture.cmake)

if(MIXTURE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
