# The `mixture` CLI: every .cc in this folder.
file(GLOB MIXTURE_TOOLS_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(mixture ${MIXTURE_TOOLS_SRCS})
mixture_target_defaults(mixture)
target_link_libraries(mixture PRIVATE mixture_run mixture_learner mixture_actor mixture_replay mixture_ui mixture_study mixture_proto CLI11::CLI11)
