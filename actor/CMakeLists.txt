# Actor and eval roles: RolloutWorker / Evaluator driven over DDS.
add_library(mixture_actor STATIC actor.cc eval_service.cc)
mixture_target_defaults(mixture_actor)
target_link_libraries(mixture_actor PUBLIC mixture_learner mixture_dds)
