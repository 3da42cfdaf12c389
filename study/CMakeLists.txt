# The user study (§5, docs/user-study.md): statistics, participant files, `mixture study report`.
find_package(Boost REQUIRED)  # Boost.Math distributions, header-only
find_package(nlohmann_json REQUIRED)
add_library(mixture_study STATIC stats.cc report.cc report_markdown.cc participant.cc plot.cc
            protocol.cc codes.cc serve.cc serve_flow.cc compare.cc training_sets.cc
            results_cells.cc results_table.cc results_curves.cc results_compare.cc
            results_regenerate.cc)
mixture_target_defaults(mixture_study)
target_link_libraries(mixture_study PUBLIC mixture_ui mixture_demos mixture_common mixture_proto
                      nlohmann_json::nlohmann_json Boost::headers)
