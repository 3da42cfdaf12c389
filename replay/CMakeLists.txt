# Replay tables, rate limiter and the replay role. No LibTorch.
add_library(mixture_replay STATIC tables.cc service.cc)
mixture_target_defaults(mixture_replay)
target_link_libraries(mixture_replay PUBLIC mixture_core mixture_dds)
