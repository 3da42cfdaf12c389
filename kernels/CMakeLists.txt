# Hand-written CPU kernels: the product entry point (SmallGemm / OpenBLAS), the sparse first-layer
# products, GRU gates, vector ops, the helper thread, the CPU dispatch. Neither LibTorch nor DDS.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OPENBLAS REQUIRED IMPORTED_TARGET openblas)
pkg_check_modules(XSMM REQUIRED IMPORTED_TARGET libxsmm)
add_library(mixture_kernels STATIC gemm.cc small_gemm.cc sparse_rows.cc gru_gates.cc vector_ops.cc helper_thread.cc xsmm_gemm.cc fma_peak.cc blas_info.cc)
mixture_target_defaults(mixture_kernels)
target_link_libraries(mixture_kernels PUBLIC mixture_common PkgConfig::XSMM PkgConfig::OPENBLAS Threads::Threads)
# The GRU gates' loops: no FP traps assumed, so their selects vectorise (results unchanged).
set_source_files_properties(gru_gates.cc PROPERTIES COMPILE_OPTIONS "-fno-trapping-math;-fno-math-errno")
