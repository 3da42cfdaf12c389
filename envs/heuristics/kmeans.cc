#include "envs/heuristics/kmeans.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <string>

#include "common/logging.h"
#include "common/rng.h"

namespace mixture::envs {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Squared distances of every point to `center`.
Eigen::VectorXf DistancesTo(const RowMatrix& x, const Eigen::RowVectorXf& center) {
  return (x.rowwise() - center).rowwise().squaredNorm();
}

// Greedy k-means++ (scikit-learn's `_kmeans_plusplus`): each new center is the best of
// 2 + log(k) candidates drawn proportionally to the squared distance to the chosen centers.
RowMatrix KMeansPlusPlus(const RowMatrix& x, int k, Rng& rng) {
  const int64_t n = x.rows();
  const int trials = 2 + static_cast<int>(std::log(static_cast<double>(k)));
  RowMatrix centers(k, x.cols());
  centers.row(0) = x.row(rng.UniformInt(static_cast<uint32_t>(n)));
  Eigen::VectorXf closest = DistancesTo(x, centers.row(0));
  double potential = closest.cast<double>().sum();
  std::vector<double> cumulative(n);
  for (int c = 1; c < k; ++c) {
    std::partial_sum(closest.data(), closest.data() + n, cumulative.begin(),
                     [](double a, float b) { return a + b; });
    double best_potential = -1.0;
    int64_t best = 0;
    Eigen::VectorXf best_closest;
    for (int trial = 0; trial < trials; ++trial) {
      const double r = rng.Uniform() * potential;
      int64_t id = std::lower_bound(cumulative.begin(), cumulative.end(), r) - cumulative.begin();
      id = std::min<int64_t>(id, n - 1);
      Eigen::VectorXf merged = closest.cwiseMin(DistancesTo(x, x.row(id)));
      const double p = merged.cast<double>().sum();
      if (best_potential < 0.0 || p < best_potential) {
        best_potential = p;
        best = id;
        best_closest = std::move(merged);
      }
    }
    centers.row(c) = x.row(best);
    closest = std::move(best_closest);
    potential = best_potential;
  }
  return centers;
}

// Assigns every point to its nearest center; writes the squared distances.
void Assign(const RowMatrix& x, const Eigen::VectorXf& x_norms, const RowMatrix& centers,
            std::vector<int>* labels, Eigen::VectorXf* distances) {
  const Eigen::RowVectorXf c_norms = centers.rowwise().squaredNorm().transpose();
  Eigen::MatrixXf d = -2.0f * (x * centers.transpose());
  d.rowwise() += c_norms;
  d.colwise() += x_norms;
  for (int64_t p = 0; p < x.rows(); ++p) {
    Eigen::Index best;
    (*distances)[p] = std::max(0.0f, d.row(p).minCoeff(&best));
    (*labels)[p] = static_cast<int>(best);
  }
}

// Gives every empty cluster the point farthest from its center among clusters with more than
// one point (scikit-learn relocates empty clusters the same way).
void RelocateEmptyClusters(const Eigen::VectorXf& distances, int k, std::vector<int>* labels) {
  std::vector<int64_t> counts(k, 0);
  for (int label : *labels) ++counts[label];
  if (std::find(counts.begin(), counts.end(), 0) == counts.end()) return;
  std::vector<int64_t> order(labels->size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int64_t a, int64_t b) { return distances[a] > distances[b]; });
  size_t next = 0;
  for (int c = 0; c < k; ++c) {
    while (counts[c] == 0 && next < order.size()) {
      const int64_t p = order[next++];
      int& label = (*labels)[p];
      if (counts[label] <= 1) continue;
      --counts[label];
      label = c;
      ++counts[c];
    }
  }
}

// Means of the points of each cluster (a cluster left empty keeps its center).
RowMatrix UpdateCenters(const RowMatrix& x, const std::vector<int>& labels,
                        const RowMatrix& old_centers) {
  const int k = static_cast<int>(old_centers.rows());
  Eigen::MatrixXd sums = Eigen::MatrixXd::Zero(k, x.cols());
  std::vector<int64_t> counts(k, 0);
  for (int64_t p = 0; p < x.rows(); ++p) {
    sums.row(labels[p]) += x.row(p).cast<double>();
    ++counts[labels[p]];
  }
  RowMatrix centers = old_centers;
  for (int c = 0; c < k; ++c) {
    if (counts[c] > 0)
      centers.row(c) = (sums.row(c) / static_cast<double>(counts[c])).cast<float>();
  }
  return centers;
}

KMeansResult OnePointPerCluster(const float* data, int64_t n, int dim, int k) {
  KMeansResult result;
  result.centers.resize(static_cast<size_t>(k) * dim);
  for (int c = 0; c < k; ++c) {
    const float* row = data + (c < n ? c : 0) * static_cast<int64_t>(dim);
    std::copy_n(row, dim, result.centers.begin() + static_cast<size_t>(c) * dim);
  }
  result.labels.resize(n);
  std::iota(result.labels.begin(), result.labels.end(), 0);
  return result;
}

}  // namespace

KMeansResult KMeans(const float* data, int64_t num_points, int dim, const KMeansOptions& options) {
  const int k = options.num_clusters;
  MIXTURE_CHECK(num_points >= 1 && dim >= 1 && k >= 1);
  if (num_points <= k) return OnePointPerCluster(data, num_points, dim, k);
  // Centre the data (as scikit-learn does) so float distances stay accurate.
  const Eigen::Map<const RowMatrix> raw(data, num_points, dim);
  const Eigen::RowVectorXd mean = raw.cast<double>().colwise().mean();
  const RowMatrix x = (raw.cast<double>().rowwise() - mean).cast<float>();
  const double variance = x.cast<double>().colwise().squaredNorm().mean() / num_points;
  const double tol = options.tolerance * variance;
  const Eigen::VectorXf x_norms = x.rowwise().squaredNorm();

  Rng rng(options.seed);
  RowMatrix centers = KMeansPlusPlus(x, k, rng);
  KMeansResult result;
  result.labels.assign(num_points, -1);
  std::vector<int> labels(num_points);
  Eigen::VectorXf distances(num_points);
  for (int it = 0; it < options.max_iterations; ++it) {
    Assign(x, x_norms, centers, &labels, &distances);
    result.iterations = it + 1;
    if (labels == result.labels) break;  // strict convergence: centers are these labels' means
    RelocateEmptyClusters(distances, k, &labels);
    RowMatrix updated = UpdateCenters(x, labels, centers);
    const double shift = (updated - centers).cast<double>().squaredNorm();
    centers = std::move(updated);
    result.labels = labels;
    if (shift <= tol) break;
  }
  Assign(x, x_norms, centers, &result.labels, &distances);
  result.inertia = distances.cast<double>().sum();
  const RowMatrix uncentered = (centers.cast<double>().rowwise() + mean).cast<float>();
  result.centers.assign(uncentered.data(), uncentered.data() + uncentered.size());
  return result;
}

namespace {

Status CheckEpisodeLayout(const core::EnvSpec& spec, const proto::DemoEpisode& e, size_t index) {
  const int64_t t = e.length();
  if (t >= 1 && e.obs_size() == t * spec.total_obs_size &&
      e.actions_size() == t * spec.num_agents()) {
    return Status::Ok();
  }
  return InvalidArgumentError("episode " + std::to_string(index) + " (length " + std::to_string(t) +
                              ", " + std::to_string(e.obs_size()) +
                              " obs values) does not have the layout of " + spec.preset);
}

// Features [o_t, o_{t-1}] of every (episode, step, agent of `cls`), in that order.
std::vector<float> ClassFeatures(const core::EnvSpec& spec, const std::vector<proto::DemoEpisode>& eps,
                                 int cls, int64_t* rows) {
  const int size = spec.classes[cls].obs_size;
  *rows = 0;
  for (const auto& e : eps) *rows += int64_t{e.length()} * spec.classes[cls].count;
  std::vector<float> features(static_cast<size_t>(*rows) * 2 * size, 0.0f);
  float* out = features.data();
  for (const auto& e : eps) {
    for (int t = 0; t < e.length(); ++t) {
      for (int i = 0; i < spec.num_agents(); ++i) {
        if (spec.agent_class[i] != cls) continue;
        const float* now = e.obs().data() + int64_t{t} * spec.total_obs_size + spec.obs_offset[i];
        std::copy_n(now, size, out);
        if (t > 0) std::copy_n(now - spec.total_obs_size, size, out + size);
        out += 2 * size;
      }
    }
  }
  return features;
}

}  // namespace

Status AddHeuristicComm(const core::EnvSpec& spec, std::vector<proto::DemoEpisode>* episodes,
                        uint64_t seed) {
  for (size_t k = 0; k < episodes->size(); ++k) {
    RETURN_IF_ERROR(CheckEpisodeLayout(spec, (*episodes)[k], k));
  }
  if (episodes->empty()) return Status::Ok();
  const int n = spec.num_agents();
  for (auto& e : *episodes) e.mutable_messages()->Resize(e.length() * n, 0);
  for (int cls = 0; cls < spec.num_classes(); ++cls) {
    int64_t rows = 0;
    const std::vector<float> features = ClassFeatures(spec, *episodes, cls, &rows);
    KMeansOptions options;
    options.num_clusters = core::kCommSize;
    options.seed = Rng::DeriveSeed(Rng::DeriveSeed(seed, 0x6b6d65616e73ull), cls);  // not an episode's
    const KMeansResult km = KMeans(features.data(), rows, 2 * spec.classes[cls].obs_size, options);
    int64_t row = 0;
    for (auto& e : *episodes) {
      for (int t = 0; t < e.length(); ++t) {
        for (int i = 0; i < n; ++i) {
          if (spec.agent_class[i] == cls) e.set_messages(t * n + i, km.labels[row++]);
        }
      }
    }
  }
  return Status::Ok();
}

}  // namespace mixture::envs
