#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>

#include <google/protobuf/text_format.h>

#include "actor/actor.h"
#include "checkpoint.pb.h"
#include "common/file_util.h"
#include "common/logging.h"
#include "common/dds/messages.h"
#include "common/dds/writer_pin.h"
#include "common/rng.h"
#include "common/text_proto.h"
#include "actor/evaluator.h"
#include "core/policy_layout.h"
#include "model/compute_threads.h"
#include "model/weights_file.h"

namespace mixture::actor {
namespace {

Status SaveBest(const std::string& dir, const core::FlatWeights& w,
                const core::TrainerConfig& c, int64_t version, int64_t iteration,
                double score) {
  const std::string staged = dir + "/best.tmp";
  std::error_code ec;
  std::filesystem::remove_all(staged, ec);
  if (ec) return InternalError(staged + ": cannot remove: " + ec.message());
  RETURN_IF_ERROR(MakeDirs(staged));
  RETURN_IF_ERROR(model::WriteWeightsFile(staged + "/weights.bin", w));
  proto::CheckpointManifest m;
  m.set_format_version(1);
  core::ToProto(c, m.mutable_config());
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

// The version of the last row of evals.csv text `csv` (-1 when it has none).
int64_t LastCsvVersion(const std::string& csv) {
  const size_t end = csv.find_last_not_of('\n');
  if (end == std::string::npos) return -1;
  const size_t start = csv.rfind('\n', end);
  const std::string row = csv.substr(start == std::string::npos ? 0 : start + 1, end + 1);
  char* rest = nullptr;
  const long long v = std::strtoll(row.c_str(), &rest, 10);
  return rest != row.c_str() && *rest == ',' ? v : -1;  // the header: -1
}

// The newest valid PolicyWeights sample taken (version -1: none).
struct Offer {
  core::FlatWeights weights;
  int64_t version = -1, iteration = -1, env_steps = 0;
};

// One eval process: its DDS endpoints, the evaluator, the best evaluation so far and the
// counters its Metrics report. Not thread-safe (the role's one thread).
class EvalService {
 public:
  explicit EvalService(const EvalServiceOptions& o) : o_(o), c_(o.config) {}
  // Creates the env spec and dir, recovers dir/best and dir/evals.csv of a resumed run, and
  // creates the DDS endpoints and the evaluator.
  Status Setup();
  bool Stopped() { return control_->Stopped(); }
  // Why Stopped() became true when it was no STOP: the Control topic failed (OK otherwise).
  const Status& ControlError() const { return control_->error(); }
  // The newest valid weights among those waiting (none: version -1).
  Status TakeWeights(Offer* offer);
  // A version older than the last evaluated one: the learner restarted from an older
  // checkpoint, so evaluation starts again from it.
  void FollowRestart(const Offer& offer);
  // Whether `offer` is evaluated: newer than the last evaluated version, and the first, eval_every
  // versions on, the last iteration or a multiple of eval_every.
  bool Due(const Offer& offer) const;
  // Evaluates `offer` (once, or the protocol's repeats), keeps dir/best when strictly better
  // and appends a row to dir/evals.csv.
  Status Evaluate(const Offer& offer);
  bool MetricsDue() { return metrics_due_.Due(); }
  void PublishMetrics();
  Status WaitForWeights();

 private:
  const EvalServiceOptions& o_;
  const core::TrainerConfig& c_;
  core::PolicyLayoutInfo layout_;
  // A resumed run keeps its best evaluation so far.
  double best_ = 1e300;
  int64_t last_eval_ = -1;
  std::string csv_;
  std::unique_ptr<dds::Participant> participant_;
  dds::Reader<mixture_msg_PolicyWeights> weights_reader_;
  dds::Writer<mixture_msg_Metrics> metrics_writer_;
  std::unique_ptr<dds::ControlWatcher> control_;
  dds::DropCounter bad_{"PolicyWeights"};
  dds::WriterPin<Offer> pin_{dds::kMaxWeightsVersionJump};
  dds::MetricsMessage metrics_{"eval", std::to_string(o_.eval_id)};
  std::unique_ptr<actor::Evaluator> evaluator_;
  // Of the last evaluation; -1 before the first (docs/protocol.md, Metrics).
  double last_score_ = -1, last_win_ = -1;
  int64_t last_env_steps_ = -1, last_iteration_ = -1;
  double last_std_ = -1;
  int64_t evaluated_version_ = -1, evaluations_ = 0;
  dds::Every metrics_due_{1.0};
};

Status EvalService::Setup() {
  ASSIGN_OR_RETURN(std::shared_ptr<const core::EnvSpec> spec, core::MakeEnvSpec(c_.preset));
  layout_ = core::PolicyLayout(*spec, c_.model);
  RETURN_IF_ERROR(MakeDirs(o_.dir));

  RecoverDirectory(o_.dir + "/best");
  if (std::filesystem::exists(o_.dir + "/best/manifest.pbtxt")) {
    proto::CheckpointManifest m;
    RETURN_IF_ERROR(LoadTextProto(o_.dir + "/best/manifest.pbtxt", &m));
    best_ = m.eval_steps_to_win();
  }
  if (auto old = ReadFile(o_.dir + "/evals.csv"); old.ok()) csv_ = *old;
  if (csv_.empty()) csv_ = "version,iteration,env_steps,eval_steps_to_win,eval_win_rate,seconds\n";
  // A restarted eval (or a resumed run) goes on after the last version it wrote: no row twice.
  evaluated_version_ = LastCsvVersion(csv_);
  if (evaluated_version_ >= 0) last_eval_ = evaluated_version_ - evaluated_version_ % c_.eval_every;

  ASSIGN_OR_RETURN(participant_, dds::Participant::Create(o_.run.domain, dds::RunPartition(o_.run.run_id)));
  ASSIGN_OR_RETURN(weights_reader_, dds::Reader<mixture_msg_PolicyWeights>::Create(*participant_));
  ASSIGN_OR_RETURN(metrics_writer_, dds::CreateMetricsWriter(*participant_));
  ASSIGN_OR_RETURN(control_, dds::ControlWatcher::Create(*participant_));
  evaluator_ = std::make_unique<actor::Evaluator>(spec, c_.model);
  return Status::Ok();
}

Status EvalService::TakeWeights(Offer* offer) {
  RETURN_IF_ERROR(weights_reader_
      .Take(8, [&](const mixture_msg_PolicyWeights& m, const dds::SampleInfo& info) {
        if (!info.valid_data) return;
        Status st = dds::ValidateWeights(m, layout_.layout_hash, layout_.num_values);
        if (!st.ok()) return bad_.Drop("learner", st);
        pin_.Offer(info, m.version, [&] {  // the newest sample of the pinned learner writer wins
          Offer o;
          o.version = m.version;
          o.iteration = m.iteration;
          o.env_steps = m.env_steps;
          o.weights.layout_hash = m.layout_hash;
          o.weights.values = dds::CopyOut<float>(m.values);
          return o;
        });
      })
      .status());
  if (std::optional<Offer> got = pin_.Resolve(weights_reader_)) *offer = std::move(*got);
  if (pin_.first_refusal()) {
    LOG_WARN("eval: refused PolicyWeights of another writer than the learner's, or a version jump "
             "(counted as refused_weights)");
  }
  return Status::Ok();
}

void EvalService::FollowRestart(const Offer& offer) {
  if (offer.version >= 0 && offer.version < evaluated_version_) {
    last_eval_ = -1;  // the learner restarted from an older checkpoint
    evaluated_version_ = offer.version - 1;
  }
}

bool EvalService::Due(const Offer& offer) const {
  const int64_t version = offer.version;
  return version >= 0 && version > evaluated_version_ &&
         (last_eval_ < 0 || version >= last_eval_ + c_.eval_every ||
          offer.iteration >= c_.iterations || version % c_.eval_every == 0);
}

Status EvalService::Evaluate(const Offer& offer) {
  const int64_t version = offer.version, iteration = offer.iteration;
  const auto t0 = std::chrono::steady_clock::now();
  RETURN_IF_ERROR(evaluator_->SetWeights(offer.weights));
  actor::EvalResult r;
  double std_of_means = 0;
  if (o_.repeats <= 1) {
    r = evaluator_->Run(c_.eval_episodes, Rng::DeriveSeed(c_.seed, 50000 + iteration));
  } else {
    const actor::ProtocolResult p =
        evaluator_->RunProtocol(c_.eval_episodes, o_.repeats, Rng::DeriveSeed(c_.seed, 50000 + iteration));
    r.mean_length = p.steps_to_win_mean;
    r.win_rate = p.win_rate;
    std_of_means = p.steps_to_win_std;
  }
  last_std_ = std_of_means;
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  last_score_ = r.mean_length;
  last_win_ = r.win_rate;
  last_env_steps_ = offer.env_steps;
  last_iteration_ = iteration;
  last_eval_ = version - version % c_.eval_every;
  evaluated_version_ = version;
  ++evaluations_;
  if (r.mean_length < best_) {
    best_ = r.mean_length;
    RETURN_IF_ERROR(SaveBest(o_.dir, offer.weights, c_, version, iteration, r.mean_length));
  }
  csv_ += std::to_string(version) + "," + std::to_string(iteration) + "," +
          std::to_string(offer.env_steps) + "," +
          std::to_string(r.mean_length) + "," + std::to_string(r.win_rate) + "," +
          std::to_string(secs) + "\n";
  RETURN_IF_ERROR(WriteFileAtomically(o_.dir + "/evals.csv", csv_));
  LOG_INFO("eval: version {} steps-to-win {:.3f} win rate {:.3f} (best {:.3f})", version,
           r.mean_length, r.win_rate, best_);
  return Status::Ok();
}

void EvalService::PublishMetrics() {
  metrics_.Set("evaluated_version", static_cast<double>(evaluated_version_))
      .Set("eval_steps_to_win", last_score_)
      .Set("eval_env_steps", static_cast<double>(last_env_steps_))
      .Set("eval_iteration", static_cast<double>(last_iteration_))
      .Set("eval_win_rate", last_win_)
      .Set("eval_std", last_std_)
      .Set("eval_repeats", o_.repeats)
      .Set("best_steps_to_win", best_ < 1e299 ? best_ : -1)
      .Set("evaluations", static_cast<double>(evaluations_))
      .Set("dropped_weights", static_cast<double>(bad_.total()))
      .Set("refused_weights", static_cast<double>(pin_.refused()))
      .Set("refused_control", static_cast<double>(control_->refused()));
  (void)metrics_writer_.Write(metrics_.Build(evaluated_version_));
}

Status EvalService::WaitForWeights() {
  bool ready = false;
  return weights_reader_.Wait(DDS_MSECS(200), &ready);
}

}  // namespace

// Steps: (1) take the newest weights, (2) follow a learner restarted from an older checkpoint,
// (3) evaluate them when due (dir/best, dir/evals.csv), (4) publish Metrics after an evaluation
// or once a second, (5) without an evaluation, wait up to 200 ms for weights.
Status RunEvalService(const EvalServiceOptions& o) {
  dds::InstallStopSignals();
  model::SetComputeThreads(1, 1);
  EvalService service(o);
  RETURN_IF_ERROR(service.Setup());
  while (!service.Stopped()) {
    Offer offer;
    RETURN_IF_ERROR(service.TakeWeights(&offer));
    service.FollowRestart(offer);
    const bool due = service.Due(offer);
    if (due) RETURN_IF_ERROR(service.Evaluate(offer));
    if (due || service.MetricsDue()) service.PublishMetrics();
    if (!due) RETURN_IF_ERROR(service.WaitForWeights());
  }
  return service.ControlError();
}

}  // namespace mixture::actor
