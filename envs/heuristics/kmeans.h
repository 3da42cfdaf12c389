// K-means clustering (scikit-learn's defaults: greedy k-means++ initialisation, a single
// initialisation, Lloyd iterations up to 300 with the relative tolerance 1e-4) seeded with
// mixture::Rng, and the heuristic communication of §4.4 built on it: every agent's message is the
// cluster id of [o_t, o_{t-1}] among all agents of its class. Functions are thread-safe.
#pragma once

#include <cstdint>
#include <vector>

#include "common/status.h"
#include "demo.pb.h"
#include "core/env_spec.h"

namespace mixture::envs {

struct KMeansOptions {
  int num_clusters = core::kCommSize;
  int max_iterations = 300;
  double tolerance = 1e-4;  // relative to the mean per-dimension variance of the data
  uint64_t seed = 0;
};

struct KMeansResult {
  std::vector<float> centers;  // num_clusters x dim, row-major
  std::vector<int> labels;     // one per point, in [0, num_clusters)
  double inertia = 0.0;        // sum of squared distances to the assigned centers
  int iterations = 0;          // Lloyd iterations run
};

// Clusters `num_points` rows of `dim` floats (row-major `data`). With no more points than
// clusters, point p gets cluster p. Preconditions: num_points >= 1, dim >= 1,
// options.num_clusters >= 1. Same data and seed, same result.
KMeansResult KMeans(const float* data, int64_t num_points, int dim, const KMeansOptions& options);

// Fills every episode's `messages` (T x N, env order) with the heuristic communication of §4.4:
// per class one K-means with kCommSize clusters over the features [o_t, o_{t-1}] (o_{-1} = 0)
// of all agents of the class at all steps; an agent's message at t is its cluster id. Episodes
// must have the spec's obs / actions layout (InvalidArgument otherwise, episodes unchanged).
// The caller marks the header with_comm = true, comm_size = kCommSize.
Status AddHeuristicComm(const core::EnvSpec& spec, std::vector<proto::DemoEpisode>* episodes,
                        uint64_t seed);

}  // namespace mixture::envs
