# Environments, heuristics, demonstration files. Every .cc in this folder belongs to the library.
file(GLOB MIXTURE_ENVS_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mixture_envs STATIC ${MIXTURE_ENVS_SRCS})
mixture_target_defaults(mixture_envs)
target_link_libraries(mixture_envs PUBLIC mixture_common mixture_proto Eigen3::Eigen)
