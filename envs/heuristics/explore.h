// The exploration routine shared by the Predator-Prey and Predator-Capture-Prey experts
// (§4.1 `explore(v, unit positions, seen)`) and the grid helpers both experts use.
#pragma once

#include <cstdint>
#include <vector>

#include "common/rng.h"
#include "envs/env.h"

namespace mixture::envs {

// §1.1 direction_to: the horizontal move when |dx| >= |dy| (stay when on the target), else the
// vertical one.
int32_t DirectionTo(Cell from, Cell to);

inline int Manhattan(Cell a, Cell b) {
  return (a.x > b.x ? a.x - b.x : b.x - a.x) + (a.y > b.y ? a.y - b.y : b.y - a.y);
}

// Sets mask[y * m + x] = 1 over the (2v+1)^2 window around `center`, clipped at the map edge
// (`center` itself may lie outside the map).
void MarkWindow(Cell center, int v, int m, std::vector<uint8_t>* mask);

// Sends units towards unseen cells on an m x m map. Owns scratch buffers so that repeated
// calls do not allocate. Not thread-safe.
class Explorer {
 public:
  explicit Explorer(int map_size);

  // One cardinal action (never stay, never out of the map when m > 1) per unit in `units`,
  // written to `actions`. `seen` is m*m row-major (y * m + x), nonzero = seen. All randomness
  // comes from a generator seeded with `seed` (the spec's per-call generator):
  //  1. value map V = unseen cells within Chebyshev v (clipped) - 0.1 x unseen 4-neighbours;
  //  2. one greedy target per unit: a maximal cell of V (random among ties), then V -= 1 on
  //     its clipped window;
  //  3. targets matched to units by minimum total Manhattan cost (Hungarian);
  //  4. best of 10 random trials of greedy per-unit moves scored by the tuple
  //     (in bounds, newly revealed unseen weight, -distance to target, uniform random).
  void Explore(int v, const std::vector<Cell>& units, const std::vector<uint8_t>& seen,
               uint64_t seed, int32_t* actions);

 private:
  // Score of one move; compared and summed element-wise, lexicographic order.
  struct Score {
    int in_bounds = 0;
    int weight = 0;    // revealed weight x 10 (exact integers: ties stay ties)
    int neg_dist = 0;  // -Manhattan(destination, target)
    double random = 0.0;
    bool operator<(const Score& o) const;
    Score& operator+=(const Score& o);
  };

  void BuildValueMap(int v, const std::vector<uint8_t>& seen);
  void ChooseTargets(int v, int n, Rng& rng);
  void AssignTargets(const std::vector<Cell>& units);
  void BuildWeights(const std::vector<uint8_t>& seen);
  // One low-level trial; writes its actions to trial_actions_ and returns the summed score.
  Score RunTrial(int v, const std::vector<Cell>& units, Rng& rng);
  // Sum of weights_ over the clipped window around `c` that are not yet in revealed_.
  int NewWeight(Cell c, int v) const;
  int UnseenNeighbours(const std::vector<uint8_t>& seen, int x, int y) const;

  int m_;
  std::vector<int> value_;    // V x 10
  std::vector<int> weights_;  // W x 10
  std::vector<uint8_t> revealed_;
  std::vector<int> ties_;
  std::vector<Cell> targets_;       // greedy order
  std::vector<Cell> unit_targets_;  // per unit after matching
  std::vector<double> cost_;
  std::vector<int> order_;
  std::vector<int32_t> trial_actions_;
};

}  // namespace mixture::envs
