// GruGatesForward / GruGatesBackward against double-precision formulas (std::exp, std::tanh)
// over inputs from -100 to 100 (the exp clamp), near 0 (tanh without cancellation) and odd hidden sizes
// (the vector loops' tails); the backward against central differences of the forward.
#include "kernels/gru_gates.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace mixture::learner {
namespace {

double Sig(double x) { return 1.0 / (1.0 + std::exp(-x)); }

TEST(GruGatesTest, ForwardMatchesDoublePrecision) {
  std::mt19937 gen(11);
  for (int H : {1, 7, 64}) {
    for (double range : {1e-3, 0.2, 3.0, 100.0}) {
      std::uniform_real_distribution<float> u(static_cast<float>(-range), static_cast<float>(range));
      const int rows = 5;
      std::vector<float> gi(rows * 3 * H), gh(gi.size()), b_ih(3 * H), b_hh(3 * H), hprev(rows * H);
      for (auto* v : {&gi, &gh, &b_ih, &b_hh, &hprev}) {
        for (float& x : *v) x = u(gen);
      }
      const std::vector<float> gi0 = gi, gh0 = gh;
      std::vector<float> r(rows * H), z(r.size()), n(r.size()), y(r.size()), y_only(r.size());
      kernels::GruGatesForward(rows, H, gi.data(), gh.data(), b_ih.data(), b_hh.data(), hprev.data(), r.data(), z.data(),
                      n.data(), y.data());
      std::vector<float> gi2 = gi0, gh2 = gh0;
      kernels::GruGatesForward(rows, H, gi2.data(), gh2.data(), b_ih.data(), b_hh.data(), hprev.data(), nullptr, nullptr,
                      nullptr, y_only.data());
      for (int q = 0; q < rows; ++q) {
        for (int j = 0; j < H; ++j) {
          const int g = q * 3 * H, e = q * H + j;
          auto in = [&](const std::vector<float>& v, const std::vector<float>& b, int block) {
            return static_cast<double>(v[g + block * H + j]) + b[block * H + j];
          };
          const double rr = Sig(in(gi0, b_ih, 0) + in(gh0, b_hh, 0));
          const double zz = Sig(in(gi0, b_ih, 1) + in(gh0, b_hh, 1));
          const double nn = std::tanh(in(gi0, b_ih, 2) + rr * in(gh0, b_hh, 2));
          // y from the kernel's own gates (each checked above): the combination alone.
          const double yy = (1.0 - z[e]) * static_cast<double>(n[e]) + static_cast<double>(z[e]) * hprev[e];
          const double r_terms = std::abs(in(gi0, b_ih, 0)) + std::abs(in(gh0, b_hh, 0));
          const double z_terms = std::abs(in(gi0, b_ih, 1)) + std::abs(in(gh0, b_hh, 1));
          ASSERT_NEAR(r[e], rr, 4e-7 * rr + 3e-7 * r_terms * rr * (1.0 - rr) + 1e-37) << "H " << H << " range " << range;
          ASSERT_NEAR(z[e], zz, 4e-7 * zz + 3e-7 * z_terms * zz * (1.0 - zz) + 1e-37);  // exp clamped at 87
          // The float sum of n's argument is rounded (to its terms' scale) before the tanh.
          const double terms = std::abs(in(gi0, b_ih, 2)) + std::abs(rr * in(gh0, b_hh, 2));
          ASSERT_NEAR(n[e], nn, 4e-7 * std::abs(nn) + 3e-7 * terms * (1.0 - nn * nn) + 1e-12)
              << "H " << H << " range " << range;
          ASSERT_NEAR(y[e], yy, 1e-6 * (1.0 + std::abs(yy)));
          ASSERT_EQ(y_only[e], y[e]);
          ASSERT_FLOAT_EQ(gh[g + 2 * H + j], static_cast<float>(in(gh0, b_hh, 2)));  // bias kept in gh
        }
      }
    }
  }
}

TEST(GruGatesTest, BackwardMatchesCentralDifferences) {
  std::mt19937 gen(5);
  std::uniform_real_distribution<float> u(-1.5f, 1.5f);
  const int rows = 3, H = 9;
  std::vector<float> gi(rows * 3 * H), gh(gi.size()), b(3 * H, 0.0f), hprev(rows * H), dy(rows * H);
  for (auto* v : {&gi, &gh, &hprev, &dy}) {
    for (float& x : *v) x = u(gen);
  }
  // L = sum dy * y as a function of gi, gh (double precision for the differences).
  auto loss = [&](const std::vector<double>& gid, const std::vector<double>& ghd) {
    double sum = 0.0;
    for (int q = 0; q < rows; ++q) {
      for (int j = 0; j < H; ++j) {
        const int g = q * 3 * H;
        const double rr = Sig(gid[g + j] + ghd[g + j]), zz = Sig(gid[g + H + j] + ghd[g + H + j]);
        const double nn = std::tanh(gid[g + 2 * H + j] + rr * ghd[g + 2 * H + j]);
        sum += dy[q * H + j] * ((1.0 - zz) * nn + zz * hprev[q * H + j]);
      }
    }
    return sum;
  };
  std::vector<float> gif = gi, ghf = gh, r(rows * H), z(r.size()), n(r.size()), y(r.size());
  kernels::GruGatesForward(rows, H, gif.data(), ghf.data(), b.data(), b.data(), hprev.data(), r.data(), z.data(), n.data(),
                  y.data());
  std::vector<float> dgi(gi.size()), dgh(gi.size()), next(rows * H);
  kernels::GruGatesBackward(rows, H, dy.data(), r.data(), z.data(), n.data(), hprev.data(), ghf.data(), dgi.data(), dgh.data(),
                   next.data());
  const std::vector<double> gid(gi.begin(), gi.end()), ghd(gh.begin(), gh.end());
  const double eps = 1e-5;
  for (size_t i = 0; i < gi.size(); ++i) {
    for (int which = 0; which < 2; ++which) {
      std::vector<double> a = gid, c = ghd;
      std::vector<double>& v = which == 0 ? a : c;
      v[i] += eps;
      const double up = loss(a, c);
      v[i] -= 2 * eps;
      const double down = loss(a, c);
      const double want = (up - down) / (2 * eps);
      ASSERT_NEAR(which == 0 ? dgi[i] : dgh[i], want, 1e-4 * (1.0 + std::abs(want))) << (which ? "dgh " : "dgi ") << i;
    }
  }
  for (int e = 0; e < rows * H; ++e) ASSERT_FLOAT_EQ(next[e], dy[e] * z[e]);  // the carry past the products
}

}  // namespace
}  // namespace mixture::learner
