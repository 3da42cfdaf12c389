# LibTorch models, losses and the training iteration. Every .cc in this folder belongs to the
# library; <torch/torch.h> stays inside this folder's .cc files and model headers.
file(GLOB MIXTURE_LEARNER_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(MIXTURE_LEARNER_SRCS)
  add_library(mixture_learner STATIC ${MIXTURE_LEARNER_SRCS})
  mixture_target_defaults(mixture_learner)
  target_link_libraries(mixture_learner PUBLIC mixture_envs mixture_dds ${TORCH_LIBRARIES} ${CMAKE_DL_LIBS})
endif()
# The optimiser loop's sqrt needs no errno: lets the compiler vectorise it.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/adam_step.cc PROPERTIES COMPILE_OPTIONS "-fno-math-errno")
# The GRU gates' loops: no FP traps assumed, so their selects vectorise (results unchanged).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/gru_gates.cc PROPERTIES COMPILE_OPTIONS "-fno-trapping-math;-fno-math-errno")
