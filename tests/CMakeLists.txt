# Declares one gtest binary per source folder: mixture_add_test(NAME SOURCES... LIBS ...).
function(mixture_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  mixture_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

# One test binary per *_test.cc file of a folder, linked against that folder's libraries.
function(mixture_add_folder_tests folder)
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cc)
  foreach(src ${tests})
    get_filename_component(name ${src} NAME_WE)
    mixture_add_test(${name} SOURCES ${src} LIBS ${ARGN})
  endforeach()
endfunction()

mixture_add_folder_tests(common mixture_common mixture_proto)
mixture_add_folder_tests(core mixture_core)
mixture_add_folder_tests(envs mixture_envs)
mixture_add_folder_tests(envs/heuristics mixture_heuristics)
mixture_add_folder_tests(envs/demos mixture_demos)
mixture_add_folder_tests(kernels mixture_kernels)
mixture_add_folder_tests(model mixture_model)
mixture_add_folder_tests(actor mixture_actor)
mixture_add_folder_tests(replay mixture_replay)
mixture_add_folder_tests(learner mixture_learner mixture_run)
# The fused passes' gradients once more with every product in the BLAS (the path CPUs
# without AVX2 + FMA take; MIXTURE_SMALL_GEMM=0).
add_test(NAME FusedPpoBlasPath.LossesAndGradientsMatchAutograd
         COMMAND fused_ppo_test --gtest_filter=*LossesAndGradientsMatchAutograd*:*Discriminator*)
set_tests_properties(FusedPpoBlasPath.LossesAndGradientsMatchAutograd PROPERTIES
                     ENVIRONMENT MIXTURE_SMALL_GEMM=0 TIMEOUT 300)

# The human side (ui/): sessions and server without a browser, then the real page in headless
# Chromium (tests/ui/*.mjs, puppeteer-core installed by deploy/setup.sh). Screenshots and the
# recorded files are kept under build/ui_browser_out.
mixture_add_folder_tests(ui mixture_ui mixture_run)
add_test(NAME ui_browser_record
         COMMAND node ${PROJECT_SOURCE_DIR}/tests/ui/record_test.mjs $<TARGET_FILE:mixture>
                 ${CMAKE_BINARY_DIR}/ui_browser_out/record)
set_tests_properties(ui_browser_record PROPERTIES LABELS browser TIMEOUT 600
                     FIXTURES_SETUP recorded_rounds)
add_test(NAME ui_browser_watch
         COMMAND node ${PROJECT_SOURCE_DIR}/tests/ui/watch_test.mjs $<TARGET_FILE:mixture>
                 ${CMAKE_BINARY_DIR}/ui_browser_out/watch)
set_tests_properties(ui_browser_watch PROPERTIES LABELS browser TIMEOUT 600)
add_test(NAME ui_browser_study
         COMMAND node ${PROJECT_SOURCE_DIR}/tests/ui/study_test.mjs $<TARGET_FILE:mixture>
                 ${CMAKE_BINARY_DIR}/ui_browser_out/study)
set_tests_properties(ui_browser_study PROPERTIES LABELS browser TIMEOUT 600)
add_test(NAME ui_browser_cross_origin
         COMMAND node ${PROJECT_SOURCE_DIR}/tests/ui/cross_origin_test.mjs $<TARGET_FILE:mixture>
                 ${CMAKE_BINARY_DIR}/ui_browser_out/cross_origin)
set_tests_properties(ui_browser_cross_origin PROPERTIES LABELS browser TIMEOUT 300
                     WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
add_test(NAME ui_live_record
         COMMAND node ${PROJECT_SOURCE_DIR}/tests/ui/live_record_test.mjs $<TARGET_FILE:mixture>
                 ${CMAKE_BINARY_DIR}/ui_browser_out/live)
set_tests_properties(ui_live_record PROPERTIES TIMEOUT 400 RUN_SERIAL TRUE)
add_test(NAME ui_train_on_recorded
         COMMAND ${PROJECT_SOURCE_DIR}/tests/ui/train_on_recorded.sh $<TARGET_FILE:mixture>
                 ${CMAKE_BINARY_DIR}/ui_browser_out/record/a_pp_easy/rec.demo
                 ${CMAKE_BINARY_DIR}/ui_browser_out/train)
set_tests_properties(ui_train_on_recorded PROPERTIES LABELS browser TIMEOUT 600
                     FIXTURES_REQUIRED recorded_rounds)

# The user study (study/): statistics, report, the study server's flow.
mixture_add_folder_tests(study mixture_study)
foreach(t serve_test report_test)
  if(TARGET ${t})
    target_compile_definitions(${t} PRIVATE MIXTURE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                               MIXTURE_BIN="$<TARGET_FILE:mixture>")
  endif()
endforeach()

# A participant at another machine joins over TLS (network namespaces; skipped without root).
# The committed results files equal what `mixture results` generates from docs/results/ (issue 31 §1).
add_test(NAME results_regenerated
         COMMAND $<TARGET_FILE:mixture> results --regenerate ${PROJECT_SOURCE_DIR}/docs --check)
add_test(NAME study_tls_netns
         COMMAND ${PROJECT_SOURCE_DIR}/tests/study/tls_netns_test.sh $<TARGET_FILE:mixture>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/study_tls_out)
set_tests_properties(study_tls_netns PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)

mixture_add_test(cli_test SOURCES tools/cli_test.cc LIBS)
target_compile_definitions(cli_test PRIVATE MIXTURE_BIN="$<TARGET_FILE:mixture>")
add_dependencies(cli_test mixture)
target_compile_definitions(common_test PRIVATE MIXTURE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The DDS layer and the distributed run: real DDS on loopback, child processes of `mixture` and
# dds_echo (a minimal participant built from the IDL).
add_executable(dds_echo common/dds/dds_echo.cc)
mixture_target_defaults(dds_echo)
target_link_libraries(dds_echo PRIVATE mixture_dds)
# metrics_wait: blocks on a run's Metrics for the shell tests (tests/run/netns_two_hosts.sh).
add_executable(metrics_wait common/dds/metrics_wait.cc)
mixture_target_defaults(metrics_wait)
target_compile_definitions(metrics_wait PRIVATE MIXTURE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(metrics_wait PRIVATE mixture_dds)
mixture_add_folder_tests(common/dds mixture_replay mixture_dds)
mixture_add_folder_tests(run mixture_run mixture_replay)
foreach(t dds_roundtrip_test profile_test supervision_units_test distributed_test netns_test runtime_units_test stall_test training_test
          protocol_contract_test defence_test faults_test liveness_test watch_pin_test)
  if(TARGET ${t})
    target_compile_definitions(${t} PRIVATE MIXTURE_BIN="$<TARGET_FILE:mixture>"
      DDS_ECHO_BIN="$<TARGET_FILE:dds_echo>" METRICS_WAIT_BIN="$<TARGET_FILE:metrics_wait>"
      MIXTURE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    add_dependencies(${t} mixture dds_echo metrics_wait)
  endif()
endforeach()

# state_files_test replays tests/fuzz/findings-libtorch/ into the fuzz target's models.
target_sources(state_files_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/fuzz/state_file_models.cc)
target_compile_definitions(state_files_test PRIVATE MIXTURE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The rules of the tree: includes between rooms, file and function lengths.
mixture_add_test(architecture_test SOURCES architecture/architecture_test.cc LIBS)
target_compile_definitions(architecture_test PRIVATE MIXTURE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# DDS Security of a run (docs/security.md): deploy/secure-run.sh, the outsider, secured runs
# (hand-started roles with one identity each, and train --secure).
add_test(NAME security_secure_run
         COMMAND ${PROJECT_SOURCE_DIR}/tests/security/secure_run_test.sh $<TARGET_FILE:mixture>
                 ${CMAKE_BINARY_DIR}/security_out)
set_tests_properties(security_secure_run PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE)

# The launch scripts' supervision: a hand-started run survives kill -9 of an actor and the learner.
add_test(NAME tools_launch_supervise
         COMMAND ${PROJECT_SOURCE_DIR}/tests/tools/launch_supervise_test.sh $<TARGET_FILE:mixture>
                 ${CMAKE_BINARY_DIR}/launch_supervise_out)
set_tests_properties(tools_launch_supervise PROPERTIES TIMEOUT 400 RUN_SERIAL TRUE)

# The Table 1 campaign script's bookkeeping: shards, skip, resume, locks, job lines.
add_test(NAME tools_run_table1
         COMMAND ${PROJECT_SOURCE_DIR}/tests/tools/run_table1_test.sh
                 ${CMAKE_BINARY_DIR}/run_table1_out)
set_tests_properties(tools_run_table1 PROPERTIES TIMEOUT 120)

# A short run of every fuzz target (issue 30 §5, docs/security.md "Fuzzing"): deploy/fuzz.sh
# builds build-fuzz/ (clang, ASan + UBSan; ccache) and runs each target on its seed corpus plus
# 30 s; a finding fails the test. Skipped (77) where clang++ is missing (deploy/setup.sh --fuzz
# installs it; .ci/run does).
add_test(NAME fuzz_short
         COMMAND sh -c "command -v clang++ >/dev/null 2>&1 || { echo 'fuzz_short: no clang++ (deploy/setup.sh --fuzz): skipped'; exit 77; }; exec ${PROJECT_SOURCE_DIR}/deploy/fuzz.sh --seconds 30")
set_tests_properties(fuzz_short PROPERTIES LABELS fuzz SKIP_RETURN_CODE 77 TIMEOUT 2400 RUN_SERIAL TRUE)
