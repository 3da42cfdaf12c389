# A training run: the run directory, the in-process loop, the child-process orchestrator.
file(GLOB MIXTURE_RUN_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mixture_run STATIC ${MIXTURE_RUN_SRCS})
mixture_target_defaults(mixture_run)
target_link_libraries(mixture_run PUBLIC mixture_learner mixture_actor mixture_demos)
