# The actor side: rollouts (RolloutWorker), the sampler (inference), evaluation, the actor and
# eval roles over DDS, and the step-by-step policy probe of `mixture watch`.
file(GLOB MIXTURE_ACTOR_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mixture_actor STATIC ${MIXTURE_ACTOR_SRCS})
mixture_target_defaults(mixture_actor)
target_link_libraries(mixture_actor PUBLIC mixture_model mixture_envs mixture_dds)
