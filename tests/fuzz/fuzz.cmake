# The libFuzzer build (MIXTURE_FUZZ=ON, included by the top-level CMakeLists.txt in place of the
# normal tree): clang only, every file under ASan + UBSan with libFuzzer's coverage, the rooms the
# targets need (no test suite; LibTorch only for state_file_fuzz, tests/fuzz/CMakeLists.txt),
# then the targets of tests/fuzz. deploy/fuzz.sh
# configures it in build-fuzz/ and runs each target for a bounded time (docs/security.md,
# "Fuzzing").
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "MIXTURE_FUZZ needs clang (libFuzzer): configure with "
                      "-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ (deploy/fuzz.sh does)")
endif()
# Every object file: instrumented for coverage and the sanitizers; a UBSan report aborts, so the
# fuzzer keeps the input as a crash.
add_compile_options(-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined
                    -fno-omit-frame-pointer -g)
add_link_options(-fsanitize=address,undefined)

add_subdirectory(idl)
add_subdirectory(common)
add_subdirectory(core)
add_subdirectory(envs)
add_subdirectory(common/dds)
include(cmake/architecture.cmake)
add_subdirectory(tests/fuzz)
