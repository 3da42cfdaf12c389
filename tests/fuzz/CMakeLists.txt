# One libFuzzer binary per parser of outside bytes (docs/security.md, "Fuzzing"), each linking only
# what it parses with. Sources of rooms the fuzz build does not configure (model, learner, ui,
# study: they link LibTorch through their libraries) are compiled in file by file; only
# state_file_fuzz's include LibTorch. Built only with MIXTURE_FUZZ=ON (tests/fuzz/fuzz.cmake).
function(mixture_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${name}.cc ${ARG_SOURCES})
  mixture_target_defaults(${name})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
endfunction()

set(SRC ${PROJECT_SOURCE_DIR})
mixture_add_fuzzer(demo_file_fuzz LIBS mixture_demos)
mixture_add_fuzzer(weights_file_fuzz SOURCES ${SRC}/model/weights_file.cc LIBS mixture_core)
mixture_add_fuzzer(manifest_fuzz SOURCES ${SRC}/learner/state_check.cc LIBS mixture_demos)
find_package(Boost REQUIRED)  # study/stats.h (Boost.Math, header-only)
mixture_add_fuzzer(config_fuzz
  SOURCES ${SRC}/study/protocol.cc ${SRC}/study/participant.cc ${SRC}/study/stats.cc
  LIBS mixture_core Boost::headers)
mixture_add_fuzzer(dds_messages_fuzz LIBS mixture_dds)

# The HTTP handlers: ui/http_server.cc's HandleRequest (no socket is opened) over the record
# session, and the study site on top of it.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
set(UI_ASSETS_CC ${CMAKE_CURRENT_BINARY_DIR}/ui_assets.cc)
file(GLOB UI_ASSETS CONFIGURE_DEPENDS ${SRC}/ui/assets/*)
add_custom_command(
  OUTPUT ${UI_ASSETS_CC}
  COMMAND ${CMAKE_COMMAND} -DASSET_DIR=${SRC}/ui/assets -DOUT=${UI_ASSETS_CC}
          -P ${SRC}/ui/embed_assets.cmake
  DEPENDS ${UI_ASSETS} ${SRC}/ui/embed_assets.cmake)
add_library(mixture_fuzz_ui STATIC ${SRC}/ui/http_server.cc ${SRC}/ui/request_guard.cc ${SRC}/ui/record_session.cc
            ${SRC}/ui/round_view.cc ${UI_ASSETS_CC})
mixture_target_defaults(mixture_fuzz_ui)
target_link_libraries(mixture_fuzz_ui PUBLIC mixture_demos PkgConfig::HTTPLIB Threads::Threads)
mixture_add_fuzzer(record_http_fuzz SOURCES http_requests.cc LIBS mixture_fuzz_ui)
mixture_add_fuzzer(study_http_fuzz
  SOURCES http_requests.cc ${SRC}/study/serve.cc ${SRC}/study/serve_flow.cc ${SRC}/study/participant.cc
          ${SRC}/study/codes.cc
          ${SRC}/study/protocol.cc ${SRC}/study/stats.cc
  LIBS mixture_fuzz_ui Boost::headers)
target_compile_definitions(study_http_fuzz PRIVATE MIXTURE_SOURCE_DIR="${SRC}")
find_package(nlohmann_json REQUIRED)
# The study's and the runs' own files: participant.json, ratings, codes.tsv, metrics.csv, a run
# directory for `mixture results`.
mixture_add_fuzzer(study_files_fuzz
  SOURCES http_requests.cc ${SRC}/study/participant.cc ${SRC}/study/stats.cc ${SRC}/study/codes.cc
          ${SRC}/study/training_sets.cc ${SRC}/study/results_cells.cc ${SRC}/study/results_table.cc
          ${SRC}/study/results_compare.cc
          ${SRC}/learner/metrics_csv.cc
  LIBS mixture_demos Boost::headers nlohmann_json::nlohmann_json)

# The state files' LibTorch read (learner/state_files.cc) and the models and optimisers it loads
# into (the model files and learner/adam_step.cc, no more of the learner): the one target that
# links LibTorch, prebuilt and uninstrumented (only our code is). Without LibTorch it is left out.
find_package(Torch QUIET)
if(Torch_FOUND)
  add_library(mixture_fuzz_state_files STATIC state_file_models.cc
              ${SRC}/learner/state_files.cc ${SRC}/learner/archive_check.cc ${SRC}/learner/state_check.cc
              ${SRC}/learner/adam_step.cc
              ${SRC}/model/layers.cc ${SRC}/model/reverse_models.cc ${SRC}/model/team_policy.cc
              ${SRC}/model/critic.cc ${SRC}/model/discriminator.cc)
  mixture_target_defaults(mixture_fuzz_state_files)
  target_link_libraries(mixture_fuzz_state_files PUBLIC mixture_demos Eigen3::Eigen ${TORCH_LIBRARIES})
  mixture_add_fuzzer(state_file_fuzz LIBS mixture_fuzz_state_files)
else()
  message(STATUS "fuzz: LibTorch not found, state_file_fuzz is not built")
endif()

# The seed corpora's writer (a plain program, not a fuzzer): fuzz_seeds OUT. With LibTorch it
# also writes state_file_fuzz's seeds.
add_executable(fuzz_seeds fuzz_seeds.cc ${SRC}/model/weights_file.cc)
mixture_target_defaults(fuzz_seeds)
target_compile_definitions(fuzz_seeds PRIVATE MIXTURE_SOURCE_DIR="${SRC}")
target_link_libraries(fuzz_seeds PRIVATE mixture_demos)
if(Torch_FOUND)
  target_compile_definitions(fuzz_seeds PRIVATE MIXTURE_FUZZ_STATE_FILES)
  target_link_libraries(fuzz_seeds PRIVATE mixture_fuzz_state_files)
endif()
