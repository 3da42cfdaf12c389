#include "envs/comm_obs.h"
#include "envs/heuristics/kmeans.h"

#include <gtest/gtest.h>

#include <set>

#include "common/rng.h"
#include "envs/env.h"
#include "envs/vector_env.h"
#include "tests/envs/test_episodes.h"

namespace mixture::envs {
namespace {

using proto::DemoEpisode;

// `per_cluster` points around each of `centers` (rows of `dim`) with noise `sigma`.
std::vector<float> Blobs(const std::vector<std::vector<float>>& centers, int per_cluster,
                         float sigma, uint64_t seed, std::vector<int>* truth) {
  Rng rng(seed);
  std::vector<float> data;
  // Interleave the clusters so that no cluster is a contiguous block.
  for (int p = 0; p < per_cluster; ++p) {
    for (size_t c = 0; c < centers.size(); ++c) {
      for (float v : centers[c]) data.push_back(v + sigma * static_cast<float>(rng.Normal()));
      truth->push_back(static_cast<int>(c));
    }
  }
  return data;
}

std::vector<std::vector<float>> GridCenters(int k, int dim) {
  std::vector<std::vector<float>> centers(k, std::vector<float>(dim, 0.0f));
  for (int c = 0; c < k; ++c) {
    centers[c][c % dim] = 10.0f * static_cast<float>(1 + c / dim);
    centers[c][(c + 1) % dim] = -5.0f * static_cast<float>(c % 3);
  }
  return centers;
}

TEST(KMeansTest, FindsWellSeparatedClusters) {
  const int k = 6, dim = 3;
  std::vector<int> truth;
  const std::vector<float> data = Blobs(GridCenters(k, dim), 50, 0.1f, 1, &truth);
  KMeansOptions options;
  options.num_clusters = k;
  options.seed = 3;
  const KMeansResult r = KMeans(data.data(), static_cast<int64_t>(truth.size()), dim, options);
  ASSERT_EQ(r.labels.size(), truth.size());
  ASSERT_EQ(r.centers.size(), static_cast<size_t>(k * dim));
  // The clustering equals the truth up to a relabelling: a bijection between ids.
  std::vector<int> map(k, -1);
  std::set<int> used;
  for (size_t p = 0; p < truth.size(); ++p) {
    if (map[truth[p]] < 0) {
      map[truth[p]] = r.labels[p];
      used.insert(r.labels[p]);
    }
    EXPECT_EQ(r.labels[p], map[truth[p]]) << "point " << p;
  }
  EXPECT_EQ(used.size(), static_cast<size_t>(k));
  // Each center is near its true mean; inertia is about n * dim * sigma^2.
  const auto centers = GridCenters(k, dim);
  for (int c = 0; c < k; ++c) {
    for (int d = 0; d < dim; ++d) EXPECT_NEAR(r.centers[map[c] * dim + d], centers[c][d], 0.05);
  }
  EXPECT_NEAR(r.inertia, truth.size() * dim * 0.01, truth.size() * dim * 0.01 * 0.3);
  EXPECT_LE(r.iterations, 300);
}

TEST(KMeansTest, DeterministicForASeed) {
  std::vector<int> truth;
  const std::vector<float> data = Blobs(GridCenters(8, 4), 40, 3.0f, 2, &truth);
  const int64_t n = static_cast<int64_t>(truth.size());
  KMeansOptions options;
  options.num_clusters = core::kCommSize;
  options.seed = 9;
  const KMeansResult a = KMeans(data.data(), n, 4, options);
  const KMeansResult b = KMeans(data.data(), n, 4, options);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.centers, b.centers);
  EXPECT_EQ(a.inertia, b.inertia);
  std::set<int> distinct(a.labels.begin(), a.labels.end());
  EXPECT_EQ(distinct.size(), static_cast<size_t>(core::kCommSize));  // no empty cluster
  options.seed = 10;
  const KMeansResult c = KMeans(data.data(), n, 4, options);
  EXPECT_NE(a.labels, c.labels);  // overlapping blobs: another seed, another local optimum
}

TEST(KMeansTest, LabelsAreNearestCenters) {
  std::vector<int> truth;
  const std::vector<float> data = Blobs(GridCenters(5, 2), 30, 2.0f, 4, &truth);
  KMeansOptions options;
  options.num_clusters = 7;
  const KMeansResult r = KMeans(data.data(), static_cast<int64_t>(truth.size()), 2, options);
  for (size_t p = 0; p < truth.size(); ++p) {
    auto dist = [&](int c) {
      const float dx = data[2 * p] - r.centers[2 * c], dy = data[2 * p + 1] - r.centers[2 * c + 1];
      return dx * dx + dy * dy;
    };
    for (int c = 0; c < 7; ++c) EXPECT_LE(dist(r.labels[p]), dist(c) + 1e-3f);
  }
}

TEST(KMeansTest, DuplicatesAndFewPoints) {
  const std::vector<float> same(40 * 3, 1.5f);  // 40 identical points, 26 clusters
  const KMeansResult r = KMeans(same.data(), 40, 3, KMeansOptions{});
  ASSERT_EQ(r.labels.size(), 40u);
  for (int label : r.labels) EXPECT_TRUE(label >= 0 && label < core::kCommSize);
  EXPECT_EQ(r.inertia, 0.0);
  const std::vector<float> few = {0, 1, 2, 3, 4, 5};
  const KMeansResult f = KMeans(few.data(), 3, 2, KMeansOptions{});
  EXPECT_EQ(f.labels, (std::vector<int>{0, 1, 2}));
}

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return *spec;
}

using testing_util::RandomEpisodes;

TEST(AddHeuristicCommTest, MessagesHaveTheRightShapeAndRange) {
  for (const char* preset : {"pp_easy", "pcp_medium", "fc_easy"}) {
    SCOPED_TRACE(preset);
    auto spec = Spec(preset);
    std::vector<DemoEpisode> eps = RandomEpisodes(spec, 10, 1);
    ASSERT_TRUE(AddHeuristicComm(*spec, &eps, 5).ok());
    std::vector<std::set<int>> per_class(spec->num_classes());
    for (const auto& e : eps) {
      ASSERT_EQ(e.messages_size(), e.length() * spec->num_agents());
      for (int k = 0; k < e.messages_size(); ++k) {
        ASSERT_GE(e.messages(k), 0);
        ASSERT_LT(e.messages(k), core::kCommSize);
        per_class[spec->agent_class[k % spec->num_agents()]].insert(e.messages(k));
      }
    }
    for (const auto& used : per_class) EXPECT_GT(used.size(), 1u);
    // Deterministic for a seed.
    std::vector<DemoEpisode> again = RandomEpisodes(spec, 10, 1);
    ASSERT_TRUE(AddHeuristicComm(*spec, &again, 5).ok());
    for (size_t k = 0; k < eps.size(); ++k) {
      EXPECT_EQ(eps[k].SerializeAsString(), again[k].SerializeAsString());
    }
  }
}

TEST(AddHeuristicCommTest, EqualFeaturesGetEqualMessages) {
  // Two episodes with identical observations give identical messages at each step.
  auto spec = Spec("pp_easy");
  std::vector<DemoEpisode> eps = RandomEpisodes(spec, 5, 2);
  eps.push_back(eps[0]);
  ASSERT_TRUE(AddHeuristicComm(*spec, &eps, 0).ok());
  for (int k = 0; k < eps[0].messages_size(); ++k) {
    EXPECT_EQ(eps[0].messages(k), eps.back().messages(k));
  }
}

TEST(AddHeuristicCommTest, RejectsEpisodesOfAnotherLayout) {
  auto spec = Spec("pp_easy");
  std::vector<DemoEpisode> eps = RandomEpisodes(Spec("pp_medium"), 1, 3);
  const Status st = AddHeuristicComm(*spec, &eps, 0);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("episode 0"), std::string::npos);
  EXPECT_EQ(eps[0].messages_size(), 0);
}

// Plays a VectorEnv with the comm wrapper and random actions/messages, recording its
// comm-wrapped rows; BuildCommObservation must rebuild them from the base obs and messages.
void ExpectMatchesVectorEnv(const std::string& preset) {
  SCOPED_TRACE(preset);
  auto spec = Spec(preset);
  VectorEnv venv(spec, 1, 77, core::kCommSize);
  Rng rng(8);
  const int n = spec->num_agents();
  const int row_size = venv.team_obs_size();
  ASSERT_EQ(row_size, spec->team_obs_size(core::kCommSize));
  for (int episode = 0; episode < 3; ++episode) {
    DemoEpisode e;
    std::vector<std::vector<float>> rows;
    std::vector<float> base(spec->total_obs_size);
    std::vector<int32_t> actions(n), messages(n);
    bool done = false;
    while (!done) {
      rows.emplace_back(venv.observations(), venv.observations() + row_size);
      venv.env(0).Observe(base.data());
      for (float v : base) e.add_obs(v);
      for (int i = 0; i < n; ++i) {
        actions[i] = rng.UniformInt(spec->num_actions(i));
        messages[i] = rng.UniformInt(core::kCommSize);
        e.add_actions(actions[i]);
        e.add_messages(messages[i]);
      }
      venv.Step(actions.data(), messages.data());
      e.set_length(e.length() + 1);
      done = venv.dones()[0];
    }
    std::vector<float> built(row_size, -1.0f);
    for (int t = 0; t < e.length(); ++t) {
      BuildCommObservation(*spec, e, t, built.data());
      ASSERT_EQ(built, rows[t]) << "episode " << episode << " step " << t;
    }
  }
}

TEST(BuildCommObservationTest, MatchesVectorEnv) {
  for (const char* preset : {"pp_easy", "pcp_easy", "pcp_medium", "fc_easy", "sfc_easy"}) {
    ExpectMatchesVectorEnv(preset);
  }
}

TEST(BuildCommObservationTest, FirstStepSlotsHoldMessageZero) {
  auto spec = Spec("pcp_easy");
  std::vector<DemoEpisode> eps = RandomEpisodes(spec, 1, 4);
  ASSERT_TRUE(AddHeuristicComm(*spec, &eps, 1).ok());
  std::vector<float> out(spec->team_obs_size(core::kCommSize));
  BuildCommObservation(*spec, eps[0], 0, out.data());
  const int n = spec->num_agents();
  int offset = 0;
  for (int i = 0; i < n; ++i) {
    for (int s = 0; s < n - 1; ++s) {
      for (int m = 0; m < core::kCommSize; ++m) {
        EXPECT_EQ(out[offset + s * core::kCommSize + m], m == 0 ? 1.0f : 0.0f);
      }
    }
    offset += spec->comm_obs_size(i, core::kCommSize);
  }
}

}  // namespace
}  // namespace mixture::envs
