# The shapes every role agrees on: env presets, trajectory chunks, model / trainer config, the
# policy's flat-weight layout and its hash. No LibTorch, no DDS.
add_library(mixture_core STATIC env_spec.cc trajectory.cc model_config.cc trainer_config.cc
            team_layout.cc policy_layout.cc flat_weights.cc)
mixture_target_defaults(mixture_core)
target_link_libraries(mixture_core PUBLIC mixture_common mixture_proto)
