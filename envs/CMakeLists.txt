# The environments (env core), the heuristic experts and the demonstration files, one library
# each: mixture_envs <- mixture_heuristics <- mixture_demos. Neither LibTorch nor DDS.
file(GLOB MIXTURE_ENVS_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mixture_envs STATIC ${MIXTURE_ENVS_SRCS})
mixture_target_defaults(mixture_envs)
target_link_libraries(mixture_envs PUBLIC mixture_core mixture_common mixture_proto Eigen3::Eigen)

file(GLOB MIXTURE_HEURISTICS_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/heuristics/*.cc)
add_library(mixture_heuristics STATIC ${MIXTURE_HEURISTICS_SRCS})
mixture_target_defaults(mixture_heuristics)
target_link_libraries(mixture_heuristics PUBLIC mixture_envs)

file(GLOB MIXTURE_DEMOS_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/demos/*.cc)
add_library(mixture_demos STATIC ${MIXTURE_DEMOS_SRCS})
mixture_target_defaults(mixture_demos)
target_link_libraries(mixture_demos PUBLIC mixture_heuristics)
