add_library(mixture_envs STATIC
  env_spec.cc env.cc predator_prey.cc fire_commander.cc vector_env.cc)
mixture_target_defaults(mixture_envs)
target_link_libraries(mixture_envs PUBLIC mixture_common)
