#include "kernels/blas_info.h"

#include <cblas.h>

namespace mixture::kernels {

std::string BlasCoreName() {
  const char* name = openblas_get_corename();
  std::string s = name == nullptr ? "" : name;
  while (!s.empty() && (s.back() == ' ' || s.back() == '\n')) s.pop_back();
  return s.empty() ? "unknown" : s;
}

}  // namespace mixture::kernels
