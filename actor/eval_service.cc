#include <filesystem>
#include <memory>

#include <google/protobuf/text_format.h>

#include "actor/actor.h"
#include "checkpoint.pb.h"
#include "common/file_util.h"
#include "common/logging.h"
#include "common/messages.h"
#include "common/rng.h"
#include "common/text_proto.h"
#include "learner/evaluator.h"
#include "learner/policy_layout.h"
#include "learner/threads.h"
#include "learner/weights_file.h"

namespace mixture::actor {
namespace {

Status SaveBest(const std::string& dir, const learner::FlatWeights& w,
                const learner::TrainerConfig& c, int64_t version, int64_t iteration,
                double score) {
  const std::string staged = dir + "/best.tmp";
  std::filesystem::remove_all(staged);
  RETURN_IF_ERROR(MakeDirs(staged));
  RETURN_IF_ERROR(learner::WriteWeightsFile(staged + "/weights.bin", w));
  proto::CheckpointManifest m;
  m.set_format_version(1);
  learner::ToProto(c, m.mutable_config());
  m.set_iteration(iteration);
  m.set_policy_version(version);
  m.set_eval_steps_to_win(score);
  m.set_best_steps_to_win(score);
  m.set_best_iteration(iteration);
  m.set_layout_hash(w.layout_hash);
  std::string text;
  google::protobuf::TextFormat::PrintToString(m, &text);
  RETURN_IF_ERROR(WriteFileAtomically(staged + "/manifest.pbtxt", text));
  return ReplaceDirectory(staged, dir + "/best");
}

}  // namespace

Status RunEvalService(const EvalServiceOptions& o) {
  dds::InstallStopSignals();
  const learner::TrainerConfig& c = o.config;
  learner::SetComputeThreads(1, 1);
  ASSIGN_OR_RETURN(std::shared_ptr<const envs::EnvSpec> spec, envs::MakeEnvSpec(c.preset));
  const learner::PolicyLayoutInfo layout = learner::PolicyLayout(*spec, c.model);
  RETURN_IF_ERROR(MakeDirs(o.dir));

  // A resumed run keeps its best evaluation so far.
  double best = 1e300;
  int64_t last_eval = -1;
  RecoverDirectory(o.dir + "/best");
  if (std::filesystem::exists(o.dir + "/best/manifest.pbtxt")) {
    proto::CheckpointManifest m;
    RETURN_IF_ERROR(LoadTextProto(o.dir + "/best/manifest.pbtxt", &m));
    best = m.eval_steps_to_win();
  }
  std::string csv;
  if (auto old = ReadFile(o.dir + "/evals.csv"); old.ok()) csv = *old;
  if (csv.empty()) csv = "version,iteration,env_steps,eval_steps_to_win,eval_win_rate,seconds\n";

  ASSIGN_OR_RETURN(auto participant, dds::Participant::Create(o.run.domain, dds::RunPartition(o.run.run_id)));
  ASSIGN_OR_RETURN(auto weights_reader, dds::Reader<mixture_msg_PolicyWeights>::Create(*participant));
  ASSIGN_OR_RETURN(auto metrics_writer, dds::Writer<mixture_msg_Metrics>::Create(*participant));
  ASSIGN_OR_RETURN(auto control, dds::ControlWatcher::Create(*participant));
  dds::DropCounter bad("PolicyWeights");
  dds::MetricsMessage metrics("eval", std::to_string(o.eval_id));
  learner::Evaluator evaluator(spec, c.model);
  double last_score = -1, last_win = -1;
  int64_t last_env_steps = 0, last_iteration = 0;
  double last_std = 0;
  int64_t evaluated_version = -1, evaluations = 0;
  dds::Every metrics_due(1.0);

  while (!control->Stopped()) {
    learner::FlatWeights w;
    int64_t version = -1, iteration = -1, env_steps = 0;
    RETURN_IF_ERROR(weights_reader
                        .Take(8, [&](const mixture_msg_PolicyWeights& m, const dds::SampleInfo& info) {
                          if (!info.valid_data) return;
                          Status st = dds::ValidateWeights(m, layout.layout_hash, layout.num_values);
                          if (!st.ok()) return bad.Drop("learner", st);
                          version = m.version;
                          iteration = m.iteration;
                          env_steps = m.env_steps;
                          w.layout_hash = m.layout_hash;
                          w.values = dds::CopyOut<float>(m.values);
                        })
                        .status());
    if (version >= 0 && version < evaluated_version) {
      last_eval = -1;  // the learner restarted from an older checkpoint
      evaluated_version = version - 1;
    }
    const bool due = version >= 0 && version > evaluated_version &&
                     (last_eval < 0 || version >= last_eval + c.eval_every ||
                      iteration >= c.iterations || version % c.eval_every == 0);
    if (due) {
      const auto t0 = std::chrono::steady_clock::now();
      RETURN_IF_ERROR(evaluator.SetWeights(w));
      learner::EvalResult r;
      double std_of_means = 0;
      if (o.repeats <= 1) {
        r = evaluator.Run(c.eval_episodes, Rng::DeriveSeed(c.seed, 50000 + iteration));
      } else {
        const learner::ProtocolResult p =
            evaluator.RunProtocol(c.eval_episodes, o.repeats, Rng::DeriveSeed(c.seed, 50000 + iteration));
        r.mean_length = p.steps_to_win_mean;
        r.win_rate = p.win_rate;
        std_of_means = p.steps_to_win_std;
      }
      last_std = std_of_means;
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      last_score = r.mean_length;
      last_win = r.win_rate;
      last_env_steps = env_steps;
      last_iteration = iteration;
      last_eval = version - version % c.eval_every;
      evaluated_version = version;
      ++evaluations;
      if (r.mean_length < best) {
        best = r.mean_length;
        RETURN_IF_ERROR(SaveBest(o.dir, w, c, version, iteration, r.mean_length));
      }
      csv += std::to_string(version) + "," + std::to_string(iteration) + "," +
             std::to_string(env_steps) + "," +
             std::to_string(r.mean_length) + "," + std::to_string(r.win_rate) + "," +
             std::to_string(secs) + "\n";
      RETURN_IF_ERROR(WriteFileAtomically(o.dir + "/evals.csv", csv));
      LOG_INFO("eval: version {} steps-to-win {:.3f} win rate {:.3f} (best {:.3f})", version,
               r.mean_length, r.win_rate, best);
    }
    if (due || metrics_due.Due()) {
      metrics.Set("evaluated_version", static_cast<double>(evaluated_version))
          .Set("eval_steps_to_win", last_score)
          .Set("eval_env_steps", static_cast<double>(last_env_steps))
          .Set("eval_iteration", static_cast<double>(last_iteration))
          .Set("eval_win_rate", last_win)
          .Set("eval_std", last_std)
          .Set("eval_repeats", o.repeats)
          .Set("best_steps_to_win", best < 1e299 ? best : -1)
          .Set("evaluations", static_cast<double>(evaluations))
          .Set("dropped_weights", static_cast<double>(bad.total()));
      (void)metrics_writer.Write(metrics.Build(evaluated_version));
    }
    if (!due) {
      bool ready = false;
      RETURN_IF_ERROR(weights_reader.Wait(DDS_MSECS(200), &ready));
    }
  }
  return Status::Ok();
}

}  // namespace mixture::actor
