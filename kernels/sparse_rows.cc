#include "kernels/sparse_rows.h"

#include <algorithm>
#include <vector>

#include "kernels/small_gemm.h"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define MIXTURE_SPARSE_X86 1
#define MIXTURE_SPARSE_AVX2 __attribute__((target("avx2,fma")))
#endif

namespace mixture::kernels {
namespace {

// Output columns per pass over the entries: 64 floats are eight AVX2 registers of
// accumulators, and a 64-column slab of W^T (or of the gradient) stays in L2.
constexpr int kChunk = 64;

// Entries in groups: group g's are start[g] .. start[g + 1], each a value and the index of the
// 64-float row of a slab it scales. By row of A (index = column) for A W^T; by column of A
// (index = row, rows ascending) for the weight gradient.
struct Groups {
  int count;
  const int* start;
  const int* index;
  const float* val;
};

// W [n, K] as 64-column slabs of W^T: p[(c * K + k) * 64 + l] = W[c * 64 + l, k], zero past n,
// so that a slab (K * 256 bytes) is contiguous in L2.
const float* PackTransposed(const float* w, int n, int K, std::vector<float>* p) {
  const int chunks = (n + kChunk - 1) / kChunk;
  p->resize(static_cast<size_t>(chunks) * K * kChunk);
  for (int c = 0; c < chunks; ++c) {
    const int rows = std::min(kChunk, n - c * kChunk);
    float* slab = p->data() + static_cast<size_t>(c) * K * kChunk;
    Transpose(rows, K, w + static_cast<size_t>(c) * kChunk * K, K, slab, kChunk);
    for (int k = 0; k < K && rows < kChunk; ++k)
      std::fill(slab + k * kChunk + rows, slab + (k + 1) * kChunk, 0.0f);
  }
  return p->data();
}

// out[g, :] = sum over group g's entries (i, x) of x * src[i, :], rows of 64 floats (A W^T:
// src the packed slab of W^T; the gradient: src a slab of d).
void GroupSumsPlain(const Groups& e, const float* src, float* out) {
  for (int g = 0; g < e.count; ++g) {
    float acc[kChunk] = {};
    for (int q = e.start[g]; q < e.start[g + 1]; ++q) {
      const float* b = src + static_cast<int64_t>(e.index[q]) * kChunk;
      for (int l = 0; l < kChunk; ++l) acc[l] += e.val[q] * b[l];
    }
    std::copy(acc, acc + kChunk, out + static_cast<int64_t>(g) * kChunk);
  }
}

#if MIXTURE_SPARSE_X86
bool HasAvx2Fma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}

// GroupSumsPlain with the 64 accumulators of a group in eight registers.
MIXTURE_SPARSE_AVX2 void GroupSumsAvx2(const Groups& e, const float* src, float* out) {
  for (int g = 0; g < e.count; ++g) {
    __m256 acc[8];
    for (int l = 0; l < 8; ++l) acc[l] = _mm256_setzero_ps();
    for (int q = e.start[g]; q < e.start[g + 1]; ++q) {
      const __m256 x = _mm256_set1_ps(e.val[q]);
      const float* b = src + static_cast<int64_t>(e.index[q]) * kChunk;
      for (int l = 0; l < 8; ++l) acc[l] = _mm256_fmadd_ps(x, _mm256_loadu_ps(b + 8 * l), acc[l]);
    }
    for (int l = 0; l < 8; ++l)
      _mm256_storeu_ps(out + static_cast<int64_t>(g) * kChunk + 8 * l, acc[l]);
  }
}
#endif

void GroupSums(const Groups& e, const float* src, float* out) {
#if MIXTURE_SPARSE_X86
  if (HasAvx2Fma()) return GroupSumsAvx2(e, src, out);
#endif
  GroupSumsPlain(e, src, out);
}

// a's entries regrouped by column (a counting sort, so rows stay ascending within a column).
Groups ByColumn(const SparseRows& a, std::vector<int>* start, std::vector<int>* row,
                 std::vector<float>* val) {
  thread_local std::vector<int> next;
  const int K = a.cols();
  start->assign(K + 1, 0);
  for (int64_t q = 0; q < a.entries(); ++q) ++(*start)[a.col()[q] + 1];
  for (int k = 0; k < K; ++k) (*start)[k + 1] += (*start)[k];
  next.assign(start->begin(), start->end() - 1);
  row->resize(a.entries());
  val->resize(a.entries());
  for (int r = 0; r < a.rows(); ++r) {
    for (int q = a.starts()[r]; q < a.starts()[r + 1]; ++q) {
      const int at = next[a.col()[q]]++;
      (*row)[at] = r;
      (*val)[at] = a.val()[q];
    }
  }
  return Groups{K, start->data(), row->data(), val->data()};
}

}  // namespace

void SparseRows::Clear(int cols) {
  cols_ = cols;
  start_.assign(1, 0);
  col_.clear();
  val_.clear();
}

void SparseRows::AppendDense(int col0, const float* x, int count) {
  for (int k = 0; k < count; ++k) {
    if (x[k] != 0.0f) Append(col0 + k, x[k]);
  }
}

void SparseRows::AppendRowOf(const SparseRows& other, int row, int col0) {
  for (int q = other.start_[row]; q < other.start_[row + 1]; ++q)
    Append(other.col_[q] + col0, other.val_[q]);
}

double SparseRows::Density() const {
  const double cells = static_cast<double>(rows()) * cols_;
  return cells > 0 ? static_cast<double>(entries()) / cells : 0.0;
}

void SparseTimesTransposed(const SparseRows& a, const float* w, int n, const float* bias, float* c,
                           int ldc) {
  thread_local std::vector<float> packed, out;
  const int K = a.cols(), R = a.rows();
  const float* p = PackTransposed(w, n, K, &packed);
  out.resize(static_cast<size_t>(R) * kChunk);
  const Groups rows{R, a.starts(), a.col(), a.val()};
  for (int j0 = 0; j0 < n; j0 += kChunk) {
    const int width = std::min(kChunk, n - j0);
    GroupSums(rows, p + static_cast<size_t>(j0) * K, out.data());
    for (int r = 0; r < R; ++r) {
      const float* o = &out[static_cast<size_t>(r) * kChunk];
      float* cr = c + static_cast<int64_t>(r) * ldc + j0;
      for (int l = 0; l < width; ++l) cr[l] = bias != nullptr ? o[l] + bias[j0 + l] : o[l];
    }
  }
}

void SparseWeightGradient(const SparseRows& a, const float* d, int ldd, int n, float* dw) {
  thread_local std::vector<int> start, row;
  thread_local std::vector<float> val, slab_d, slab_g, back;
  const int K = a.cols(), R = a.rows();
  if (a.entries() == 0) return;
  const Groups cols = ByColumn(a, &start, &row, &val);
  slab_d.resize(static_cast<size_t>(R) * kChunk);
  slab_g.resize(static_cast<size_t>(K) * kChunk);
  back.resize(static_cast<size_t>(kChunk) * K);
  for (int j0 = 0; j0 < n; j0 += kChunk) {
    const int width = std::min(kChunk, n - j0);
    for (int r = 0; r < R; ++r) {  // d's columns j0 .. j0 + 64 as contiguous rows, zero past n
      const float* src = d + static_cast<int64_t>(r) * ldd + j0;
      float* dst = &slab_d[static_cast<size_t>(r) * kChunk];
      std::copy(src, src + width, dst);
      std::fill(dst + width, dst + kChunk, 0.0f);
    }
    GroupSums(cols, slab_d.data(), slab_g.data());
    Transpose(K, width, slab_g.data(), kChunk, back.data(), K);  // back [width, K]
    for (int l = 0; l < width; ++l) {
      float* dwr = dw + static_cast<int64_t>(j0 + l) * K;
      const float* src = &back[static_cast<size_t>(l) * K];
      for (int k = 0; k < K; ++k) dwr[k] += src[k];
    }
  }
}

}  // namespace mixture::kernels
