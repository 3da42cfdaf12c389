// MIXTURE_AVX2_CLONES: a function attribute that builds the function twice, for x86-64-v3
// (AVX2 + FMA) and for the baseline, the CPU picking one at load time (GCC target_clones on
// x86-64; empty elsewhere). For plain loops over raw buffers: the attribute does not change
// which inline functions of other headers are emitted, so mixing it with baseline files is safe
// (unlike -march for some files only).
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define MIXTURE_AVX2_CLONES __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define MIXTURE_AVX2_CLONES
#endif
