// Actors on one "host", replay + learner on another: two network namespaces joined by a veth
// pair, the multi-host Cyclone profile with unicast peers (tests/run/netns_two_hosts.sh).
// Skipped where namespaces cannot be created (not root).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <string>

TEST(TwoHosts, ActorsInOneNamespaceTrainTheLearnerInAnother) {
  const std::string work = "/tmp/mixture_test_netns_" + std::to_string(getpid());
  const std::string cmd = std::string(MIXTURE_SOURCE_DIR) + "/tests/run/netns_two_hosts.sh " +
                          MIXTURE_BIN + " " + MIXTURE_SOURCE_DIR + " " + work + " " + METRICS_WAIT_BIN;
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  if (WEXITSTATUS(rc) == 77) GTEST_SKIP() << "network namespaces unavailable (needs root)";
  EXPECT_EQ(WEXITSTATUS(rc), 0);
}
