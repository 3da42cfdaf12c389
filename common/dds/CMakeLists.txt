# The DDS layer: RAII wrapper, message conversion / validation, run plumbing.
add_library(mixture_dds STATIC dds.cc messages.cc profile.cc runtime.cc)
mixture_target_defaults(mixture_dds)
target_link_libraries(mixture_dds PUBLIC mixture_idl mixture_core mixture_demos mixture_common)
