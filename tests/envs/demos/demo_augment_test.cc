// Symmetry augmentation: an augmented heuristic episode is what the env itself shows when its
// start state and every action are transformed the same way (PP, PCP at medium: vision 1).
#include "envs/demos/demo_augment.h"

#include <set>

#include <gtest/gtest.h>

#include "common/rng.h"
#include "envs/demos/demo_gen.h"
#include "envs/predator_prey.h"

namespace mixture::envs {
namespace {

TEST(Symmetries, AreTheEightDistinctMapsOfTheSquareAndTurnMovesWithIt) {
  std::set<std::vector<int>> images;
  for (int s = 0; s < kNumSymmetries; ++s) {
    std::vector<int> image;
    for (int y = 0; y < 3; ++y) {
      for (int x = 0; x < 3; ++x) {
        const Cell c = TransformCell({x, y}, 3, s);
        image.push_back(c.y * 3 + c.x);
        // A move and its image agree: the moved cell's image is the image moved.
        for (int a = kUp; a <= kLeft; ++a) {
          const Cell moved{x + kDx[a], y + kDy[a]};
          if (moved.x < 0 || moved.y < 0 || moved.x > 2 || moved.y > 2) continue;
          const int b = TransformAction(a, s);
          const Cell want = TransformCell(moved, 3, s);
          EXPECT_EQ(Cell({c.x + kDx[b], c.y + kDy[b]}), want) << "s " << s << " a " << a;
        }
      }
    }
    images.insert(image);
    EXPECT_EQ(TransformAction(kStay, s), kStay);
    EXPECT_EQ(TransformAction(kInteract, s), kInteract);
  }
  EXPECT_EQ(images.size(), 8u);
}

// Replays episode k of `demos` under symmetry s in a fresh env placed at the transformed start.
void ExpectReplays(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  ASSERT_TRUE(spec.ok());
  const uint64_t seed = 3;
  auto demos = GenerateDemos(*spec, 200, seed);
  ASSERT_TRUE(demos.ok());
  auto augmented = AugmentWithSymmetries(**spec, *demos);
  ASSERT_TRUE(augmented.ok()) << augmented.status().message();
  const size_t n_eps = demos->size();
  ASSERT_EQ(augmented->size(), n_eps * kNumSymmetries);
  const int n = (*spec)->num_agents();
  const int m = (*spec)->map_size;
  for (int s = 0; s < kNumSymmetries; ++s) {
    for (size_t k = 0; k < std::min<size_t>(n_eps, 4); ++k) {
      const proto::DemoEpisode& e = (*augmented)[s * n_eps + k];
      auto original = MakeEnv(*spec);
      original->Reset(Rng::DeriveSeed(seed, k));
      auto env = MakeEnv(*spec);
      env->Reset(0);
      std::vector<Cell> start;
      for (const Cell& c : original->agent_pos()) start.push_back(TransformCell(c, m, s));
      Cell prey;
      if (auto* pp = dynamic_cast<PredatorPrey*>(original.get())) {
        prey = pp->prey();
        dynamic_cast<PredatorPrey*>(env.get())->SetPrey(TransformCell(prey, m, s));
      } else {
        prey = dynamic_cast<PredatorCapture*>(original.get())->prey();
        dynamic_cast<PredatorCapture*>(env.get())->SetPrey(TransformCell(prey, m, s));
      }
      env->SetAgentPositions(start);
      std::vector<float> obs((*spec)->total_obs_size), rewards(n);
      StepResult r;
      for (int t = 0; t < e.length(); ++t) {
        env->Observe(obs.data());
        for (size_t j = 0; j < obs.size(); ++j) {
          ASSERT_EQ(obs[j], e.obs(t * obs.size() + j)) << preset << " s " << s << " ep " << k << " t " << t;
        }
        r = env->Step(e.actions().data() + t * n, rewards.data());
      }
      EXPECT_EQ(r.done, true);
      EXPECT_EQ(r.won, e.won());
    }
  }
}

TEST(Augment, PredatorPreyEpisodesReplayUnderEverySymmetry) { ExpectReplays("pp_medium"); }
TEST(Augment, PredatorCaptureEpisodesReplayUnderEverySymmetry) { ExpectReplays("pcp_medium"); }

TEST(Augment, RefusesAnObservationOffTheMap) {
  auto spec = core::MakeEnvSpec("pp_easy");
  ASSERT_TRUE(spec.ok());
  auto demos = GenerateDemos(*spec, 10, 1);
  ASSERT_TRUE(demos.ok());
  proto::DemoEpisode bad = (*demos)[0];
  bad.set_obs(0, 0.3f);  // between two cells
  EXPECT_FALSE(TransformEpisode(**spec, bad, 1).ok());
}

}  // namespace
}  // namespace mixture::envs
