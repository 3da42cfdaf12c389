# Training: losses, returns, the discriminator update, the update backends (fused passes and
# LibTorch autograd), metrics.csv, the learner role. <torch/torch.h> stays in .cc files and
# model headers.
file(GLOB MIXTURE_LEARNER_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mixture_learner STATIC ${MIXTURE_LEARNER_SRCS})
mixture_target_defaults(mixture_learner)
target_link_libraries(mixture_learner PUBLIC mixture_model mixture_kernels mixture_demos mixture_dds)
# The optimiser loop's sqrt needs no errno: lets the compiler vectorise it.
set_source_files_properties(adam_step.cc PROPERTIES COMPILE_OPTIONS "-fno-math-errno")
