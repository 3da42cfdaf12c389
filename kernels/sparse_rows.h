// Products whose left operand is a batch of mostly-zero input rows: the first layers that read
// observations (binary vision grids, positions) and one-hot actions, i.e. the encoders, the
// critic and the discriminator. A dense product spends most of its multiply-adds on zeros
// there (pp_hard's critic input, 815 floats per agent, is ~9 % nonzero); these sum only the
// nonzero terms, in the order of each row's entries (so the result differs from the dense
// product's only by float rounding). No LibTorch or Eigen here; a SparseRows is a plain value.
#pragma once

#include <cstdint>
#include <vector>

namespace mixture::kernels {

// The nonzero entries of a matrix of `cols` columns, row by row (compressed sparse rows),
// built row by row with the Append* calls and EndRow.
class SparseRows {
 public:
  // Empties it for rows of `cols` columns.
  void Clear(int cols);
  // Appends the nonzeros of x[0 .. count) as columns col0 .. col0 + count of the open row.
  void AppendDense(int col0, const float* x, int count);
  // Appends row `row` of `other` with its columns shifted by col0.
  void AppendRowOf(const SparseRows& other, int row, int col0);
  void Append(int col, float value) {
    col_.push_back(col);
    val_.push_back(value);
  }
  void EndRow() { start_.push_back(static_cast<int>(col_.size())); }

  int rows() const { return static_cast<int>(start_.size()) - 1; }
  int cols() const { return cols_; }
  int64_t entries() const { return static_cast<int64_t>(col_.size()); }
  // entries / (rows * cols); 0 when empty.
  double Density() const;
  const int* starts() const { return start_.data(); }  // [rows() + 1]
  const int* col() const { return col_.data(); }
  const float* val() const { return val_.data(); }

 private:
  int cols_ = 0;
  std::vector<int> start_{0};  // row r's entries are start_[r] .. start_[r + 1]
  std::vector<int> col_;
  std::vector<float> val_;
};

// Below this density a first layer's product goes through SparseRows. Measured against
// OpenBLAS at 1280 rows x 815 inputs x 256 outputs (pp_hard's critic, one update thread's
// share), one thread: at 8.5 % nonzeros 3-4x faster forward and 2-3x faster weight gradient,
// at 20 % about even (the gradient 1.1x).
inline constexpr double kSparseMaxDensity = 0.2;

// c[r, 0 .. n) = sum over row r's entries (k, x) of x * w[:, k] (+ bias after, when not null):
// the product A W^T with W [n, a.cols()] row-major (a Linear layer's weight); c has row
// stride ldc.
void SparseTimesTransposed(const SparseRows& a, const float* w, int n, const float* bias, float* c,
                           int ldc);
// dw [n, a.cols()] += d^T A (a Linear layer's weight gradient), d [a.rows(), n] (row stride
// ldd).
void SparseWeightGradient(const SparseRows& a, const float* d, int ldd, int n, float* dw);

}  // namespace mixture::kernels
