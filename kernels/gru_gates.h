// The GRU cell's element-wise part (§5.2, PyTorch's gate order r, z, n) for the fused passes:
// the gates of one step from the two products, and their gradients. Plain loops over raw
// buffers with a polynomial exp that the compiler vectorises; built for AVX2 + FMA as well as
// the baseline (picked by the CPU at load time). No LibTorch or Eigen here.
#pragma once

namespace mixture::kernels {

// For `rows` rows of hidden size H: gi, gh [rows, 3H] hold x W_ih^T and h W_hh^T; the biases
// b_ih, b_hh [3H] are added to them in place (the backward pass reads gh with its bias), unless
// both are null (the products already started from them). Then
//   r = sigmoid(gi_r + gh_r), z = sigmoid(gi_z + gh_z), n = tanh(gi_n + r * gh_n),
//   y = (1 - z) * n + z * hprev,
// with r, z, n, y, hprev [rows, H]. r, z and n may be null (not kept).
void GruGatesForward(int rows, int H, float* gi, float* gh, const float* b_ih, const float* b_hh,
                     const float* hprev, float* r, float* z, float* n, float* y);

// Gradients of one step from dh = dL/dy [rows, H] (the carry from the next step included):
// dgi, dgh [rows, 3H] (w.r.t. gi and gh, biases included) and next = dh * z, the part of
// dL/dhprev that skips the products.
void GruGatesBackward(int rows, int H, const float* dh, const float* r, const float* z, const float* n,
                      const float* hprev, const float* gh, float* dgi, float* dgh, float* next);

}  // namespace mixture::kernels
