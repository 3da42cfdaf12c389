# The LibTorch models (policy, reverse models, critic, discriminator), module <-> flat weights,
# weights files, the layers the fused passes share, compute threads.
file(GLOB MIXTURE_MODEL_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mixture_model STATIC ${MIXTURE_MODEL_SRCS})
mixture_target_defaults(mixture_model)
target_link_libraries(mixture_model PUBLIC mixture_core mixture_kernels ${TORCH_LIBRARIES})
