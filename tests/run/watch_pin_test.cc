// `mixture watch --run-id` takes the run's PolicyWeights from one writer only, as the actor, eval
// and replay do (dds::WriterPin; issue 33 §2): weights of a second writer in the run's
// partition, valid and of the right layout, are refused while the first writer lives. Before
// the pin, watch drew whatever any participant published.
#include <gtest/gtest.h>

#include <string>

#include "core/policy_layout.h"
#include "run/trainer.h"
#include "tests/common/dds/dds_test_util.h"
#include "tests/common/proc_util.h"

namespace mixture {
namespace {

TEST(WatchPin, WeightsOfASecondWriterAreRefused) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("watch_pin");
  const core::TrainerConfig c = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  ASSERT_TRUE(run::WriteRunConfig(c, dir).ok());
  auto spec = *core::MakeEnvSpec("pp_easy");
  const core::PolicyLayoutInfo layout = core::PolicyLayout(*spec, c.model);
  core::FlatWeights zeros;
  zeros.layout_hash = layout.layout_hash;
  zeros.values.assign(layout.num_values, 0.f);
  const std::string run = testing::UniqueRunId("watchpin");

  // The run's learner: its first weights are there before watch joins (transient-local).
  auto own = *dds::Participant::Create(-1, dds::RunPartition(run));
  auto learner = *dds::Writer<mixture_msg_PolicyWeights>::Create(*own);
  mixture_msg_PolicyWeights w;
  dds::ToMessage(zeros, 1, 1, 0, "pp_easy", &w);
  ASSERT_TRUE(learner.Write(w).ok());
  testing::Process watch(MIXTURE_BIN, {"watch", "--run-id", run, "--dir", dir, "--port", "0", "--wait", "30", "--speed", "50"},
                         dir + "/watch.log");
  ASSERT_TRUE(testing::WaitForLog(watch, "http://127.0.0.1:", 40)) << watch.log_text();
  EXPECT_EQ(watch.log_text().find("refused"), std::string::npos) << watch.log_text();

  // An outsider's weights: valid, the right layout, the next version.
  auto outsider = *dds::Participant::Create(-1, dds::RunPartition(run));
  auto forged = *dds::Writer<mixture_msg_PolicyWeights>::Create(*outsider);
  ASSERT_TRUE(forged.WaitForReaders(1, DDS_SECS(30)).ok()) << "watch's reader";
  mixture_msg_PolicyWeights f;
  dds::ToMessage(zeros, 2, 2, 0, "pp_easy", &f);
  ASSERT_TRUE(forged.Write(f).ok());
  // Held while the learner lives, refused when the learner sends again.
  dds::ToMessage(zeros, 3, 3, 0, "pp_easy", &w);
  ASSERT_TRUE(learner.Write(w).ok());
  EXPECT_TRUE(testing::WaitForLog(watch, "PolicyWeights of a writer other than the run's learner refused", 30))
      << watch.log_text();
}

}  // namespace
}  // namespace mixture
