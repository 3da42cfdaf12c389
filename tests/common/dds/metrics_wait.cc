// Test helper process for shell tests: blocks on a run's Metrics (MetricsWatch::WaitFor) until
// every condition "SOURCE NAME MIN" holds (the source's latest NAME >= MIN), or SECONDS pass.
//   metrics_wait RUN_ID SECONDS SOURCE NAME MIN [SOURCE NAME MIN ...]
// Exit 0 when they all hold, 1 on the timeout (printing the values last seen), 2 on bad usage.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "tests/common/dds/dds_test_util.h"

using namespace mixture;

namespace {

struct Condition {
  std::string source, name;
  double min = 0;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 6 || (argc - 3) % 3 != 0) {
    std::fprintf(stderr,
                 "usage: metrics_wait RUN_ID SECONDS SOURCE NAME MIN [SOURCE NAME MIN ...]\n");
    return 2;
  }
  std::vector<Condition> conditions;
  for (int i = 3; i + 2 < argc; i += 3) {
    conditions.push_back({argv[i], argv[i + 1], std::atof(argv[i + 2])});
  }
  auto participant = dds::Participant::Create(-1, dds::RunPartition(argv[1]));
  if (!participant.ok()) {
    std::fprintf(stderr, "metrics_wait: %s\n", participant.status().ToString().c_str());
    return 2;
  }
  testing::MetricsWatch metrics(**participant);
  const bool held = metrics.WaitFor(std::atof(argv[2]), [&] {
    for (const Condition& c : conditions) {
      if (metrics.Get(c.source, c.name, -1e300) < c.min) return false;
    }
    return true;
  });
  for (const Condition& c : conditions) {
    std::printf("metrics_wait: %s %s = %g (want >= %g)\n", c.source.c_str(), c.name.c_str(),
                metrics.Get(c.source, c.name, NAN), c.min);
  }
  return held ? 0 : 1;
}
