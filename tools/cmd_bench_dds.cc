// `mixture bench ingest`: team steps/s and MB/s of valid Trajectory chunks into a running
// `mixture replay` process (its own inserted_steps metric is the count).
// `mixture bench weights`: latency of one PolicyWeights broadcast of a preset's policy to N
// receiver processes (`bench weights --receiver`), from the sender's write to each receiver's
// take, on one clock (same host).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include "common/dds/dds.h"
#include "config.pb.h"
#include "common/logging.h"
#include "common/dds/messages.h"
#include "common/dds/runtime.h"
#include "core/policy_layout.h"
#include "actor/rollout_worker.h"
#include "run/trainer.h"
#include "core/trainer_config.h"
#include "tools/commands.h"
#include "tools/run_flags.h"

namespace mixture::tools {
namespace {

using Clock = std::chrono::steady_clock;

struct IngestFlags {
  std::string preset = "pp_easy", method = "mixture", secure_dir;
  double seconds = 10;
  int chunk_steps = 256, domain = -1;
};

// --domain in range, and with --secure this process (and the children it starts, which
// inherit CYCLONEDDS_URI) joins with the `all` identity: the bench's run ids are its own, so
// the permissions must cover every run (made without --run-id).
Status JoinBench(const std::string& secure_dir, const std::string& run, int domain) {
  RETURN_IF_ERROR(dds::CheckDomain(domain));
  Status st = JoinSecurely(secure_dir, "all", run, domain);
  if (st.ok() || st.code() == StatusCode::kNotFound) return st;
  return Status(st.code(), st.message() + " (bench: deploy/secure-run.sh DIR --roles all, without --run-id)");
}

pid_t SpawnSelf(const std::vector<std::string>& args, const std::string& log) {
  static std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv{const_cast<char*>(self.c_str())};
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    FILE* f = std::fopen(log.c_str(), "w");
    if (f) { dup2(fileno(f), 1); dup2(fileno(f), 2); }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

void Reap(pid_t pid) {
  kill(pid, SIGTERM);
  int st;
  waitpid(pid, &st, 0);
}

// Bytes of a chunk's arrays on the wire (4-byte values, 1-byte terminals).
double ChunkBytes(const mixture_msg_Trajectory& msg) {
  return 4.0 * (msg.obs._length + msg.log_probs._length + msg.env_rewards._length +
                msg.segment_hidden._length + msg.actions._length + msg.messages._length) +
         msg.terminals._length;
}

// Writes `msg` again and again (a new seq each time) until `seconds` after `t0`; returns how
// many were sent.
StatusOr<int64_t> SendUntil(Clock::time_point t0, double seconds,
                            const dds::Writer<mixture_msg_Trajectory>& writer,
                            mixture_msg_Trajectory* msg) {
  int64_t sent = 0;
  while (std::chrono::duration<double>(Clock::now() - t0).count() < seconds) {
    msg->seq = sent++;
    Status st = writer.Write(*msg);
    if (!st.ok() && st.code() != StatusCode::kDeadlineExceeded) return st;
  }
  return sent;
}

// The replay's inserted_steps metric, polled until it reaches `expect` or 10 s have passed.
double WaitForInserted(const dds::Reader<mixture_msg_Metrics>& metrics, double expect) {
  double inserted = 0;
  auto poll = [&] {
    (void)metrics.Take(64, [&](const mixture_msg_Metrics& m, const dds::SampleInfo& info) {
      if (!info.valid_data || std::string(m.role) != "replay") return;
      auto v = dds::MetricValues(m);
      inserted = std::max(inserted, v["inserted_steps"]);
    });
  };
  const auto wait0 = Clock::now();
  while (inserted < expect && std::chrono::duration<double>(Clock::now() - wait0).count() < 10) {
    poll();
    usleep(100000);
  }
  return inserted;
}

Status RunIngest(const IngestFlags& f) {
  proto::TrainConfig file;
  ASSIGN_OR_RETURN(auto c, core::ResolveTrainerConfig(file, f.preset, f.method));
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(c.preset));
  const std::string run = "ingest-" + std::to_string(getpid());
  RETURN_IF_ERROR(JoinBench(f.secure_dir, run, f.domain));
  const std::string dir = "/tmp/mixture_bench_ingest_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  RETURN_IF_ERROR(run::WriteRunConfig(c, dir));
  const pid_t replay = SpawnSelf({"replay", "--run-id", run, "--domain", std::to_string(f.domain), "--config",
                                  dir + "/config.pbtxt", "--max-inserts-per-sample", "1000000000000"},
                                 dir + "/replay.log");
  ASSIGN_OR_RETURN(auto p, dds::Participant::Create(f.domain, dds::RunPartition(run)));
  ASSIGN_OR_RETURN(auto writer, dds::Writer<mixture_msg_Trajectory>::Create(*p));
  ASSIGN_OR_RETURN(auto metrics, dds::Reader<mixture_msg_Metrics>::Create(*p));
  RETURN_IF_ERROR(writer.WaitForReaders(1, DDS_SECS(60)));
  // Real chunks from the untrained policy, cut to whole episodes of about chunk_steps.
  actor::RolloutWorker worker(spec, c.model, 1, c.segment_length, 1);
  const core::PolicyLayoutInfo layout = core::PolicyLayout(*spec, c.model);
  const dds::ChunkShape shape = dds::MakeChunkShape(*spec, c.model.comm_size, c.model.hidden, layout.layout_hash);
  std::vector<core::TrajectoryChunk> chunks = worker.Collect(f.chunk_steps);
  const core::TrajectoryChunk& chunk = chunks[0];
  mixture_msg_Trajectory msg;
  dds::ToMessage(chunk, 0, 0, shape, &msg);
  const double bytes = ChunkBytes(msg);
  const auto t0 = Clock::now();
  ASSIGN_OR_RETURN(const int64_t sent, SendUntil(t0, f.seconds, writer, &msg));
  const double send_secs = std::chrono::duration<double>(Clock::now() - t0).count();
  // Wait for the replay to report everything it received.
  const double inserted = WaitForInserted(metrics, static_cast<double>(sent) * chunk.length);
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  Reap(replay);
  const double rate = inserted / std::max(send_secs, secs - 1.0);  // metrics arrive once a second
  std::printf("ingest %s: chunk of %d team steps = %.0f bytes; %lld chunks sent in %.1f s; replay "
              "validated and inserted %.0f team steps: %.0f team-steps/s, %.1f MB/s (%.0f chunks/s)\n",
              c.preset.c_str(), chunk.length, bytes, static_cast<long long>(sent), send_secs, inserted,
              inserted / send_secs, inserted / send_secs / chunk.length * bytes / 1e6,
              inserted / send_secs / chunk.length);
  (void)rate;
  std::filesystem::remove_all(dir);
  return Status::Ok();
}

struct WeightsFlags {
  std::string preset = "fc_hard", method = "mixture", run, secure_dir;
  int receivers = 1, repeats = 10, id = 0, domain = -1;
  bool receiver = false;
};

// Receiver: on every PolicyWeights sample, publishes Metrics with the write-to-take latency.
Status RunWeightsReceiver(const WeightsFlags& f) {
  dds::InstallStopSignals();
  ASSIGN_OR_RETURN(auto p, dds::Participant::Create(f.domain, dds::RunPartition(f.run)));
  ASSIGN_OR_RETURN(auto reader, dds::Reader<mixture_msg_PolicyWeights>::Create(*p));
  ASSIGN_OR_RETURN(auto writer, dds::Writer<mixture_msg_Metrics>::Create(*p));
  dds::MetricsMessage m("bench", std::to_string(f.id));
  while (!dds::StopRequested()) {
    bool ready = false;
    RETURN_IF_ERROR(reader.Wait(DDS_MSECS(100), &ready));
    RETURN_IF_ERROR(reader.Take(4, [&](const mixture_msg_PolicyWeights& w, const dds::SampleInfo& info) {
      if (!info.valid_data) return;
      const double ms = (dds::NowNs() - info.source_timestamp_ns) / 1e6;
      m.Set("version", static_cast<double>(w.version)).Set("latency_ms", ms).Set("values", w.values._length);
      (void)writer.Write(m.Build(w.version));
    }).status());
  }
  return Status::Ok();
}

Status RunWeightsBench(const WeightsFlags& f) {
  if (f.receivers < 1 || f.repeats < 1) return InvalidArgumentError("--receivers and --repeats must be >= 1");
  proto::TrainConfig file;
  ASSIGN_OR_RETURN(auto c, core::ResolveTrainerConfig(file, f.preset, f.method));
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(c.preset));
  const core::PolicyLayoutInfo layout = core::PolicyLayout(*spec, c.model);
  const std::string run = "weights-" + std::to_string(getpid());
  RETURN_IF_ERROR(JoinBench(f.secure_dir, run, f.domain));
  std::vector<pid_t> pids;
  for (int i = 0; i < f.receivers; ++i) {
    pids.push_back(SpawnSelf({"bench", "weights", "--receiver", "--run", run, "--id", std::to_string(i),
                              "--domain", std::to_string(f.domain)},
                             "/tmp/mixture_bench_weights_" + std::to_string(i) + ".log"));
  }
  ASSIGN_OR_RETURN(auto p, dds::Participant::Create(f.domain, dds::RunPartition(run)));
  ASSIGN_OR_RETURN(auto writer, dds::Writer<mixture_msg_PolicyWeights>::Create(*p));
  ASSIGN_OR_RETURN(auto metrics, dds::Reader<mixture_msg_Metrics>::Create(*p));
  RETURN_IF_ERROR(writer.WaitForReaders(f.receivers, DDS_SECS(60)));
  dds_sleepfor(DDS_MSECS(500));
  core::FlatWeights w;
  w.layout_hash = layout.layout_hash;
  w.values.assign(layout.num_values, 0.5f);
  std::vector<double> worst;  // per broadcast: the slowest receiver
  std::vector<double> all;
  for (int r = 1; r <= f.repeats; ++r) {
    mixture_msg_PolicyWeights msg;
    dds::ToMessage(w, r, r, 0, c.preset, &msg);
    RETURN_IF_ERROR(writer.Write(msg));
    std::vector<double> got;
    const auto t0 = Clock::now();
    while (static_cast<int>(got.size()) < f.receivers &&
           std::chrono::duration<double>(Clock::now() - t0).count() < 30) {
      bool ready = false;
      RETURN_IF_ERROR(metrics.Wait(DDS_MSECS(50), &ready));
      RETURN_IF_ERROR(metrics.Take(64, [&](const mixture_msg_Metrics& m, const dds::SampleInfo& info) {
        if (!info.valid_data) return;
        auto v = dds::MetricValues(m);
        if (v["version"] == r) got.push_back(v["latency_ms"]);
      }).status());
    }
    if (static_cast<int>(got.size()) < f.receivers) return DeadlineExceededError("a receiver missed version " + std::to_string(r));
    worst.push_back(*std::max_element(got.begin(), got.end()));
    all.insert(all.end(), got.begin(), got.end());
    dds_sleepfor(DDS_MSECS(300));
  }
  for (pid_t pid : pids) Reap(pid);
  std::sort(worst.begin(), worst.end());
  std::sort(all.begin(), all.end());
  std::printf("weights %s %s: %lld floats (%.1f MB) to %d receiver(s), %d broadcasts: latency median "
              "%.1f ms (per receiver), slowest receiver median %.1f ms, max %.1f ms\n",
              c.preset.c_str(), f.method.c_str(), static_cast<long long>(layout.num_values),
              layout.num_values * 4 / 1e6, f.receivers, f.repeats, all[all.size() / 2],
              worst[worst.size() / 2], worst.back());
  return Status::Ok();
}

}  // namespace

void RegisterDdsBench(CLI::App* bench, Status* result) {
  auto i = std::make_shared<IngestFlags>();
  auto* ingest = bench->add_subcommand("ingest", "Trajectory chunks into a replay process: team-steps/s, MB/s");
  ingest->add_option("--preset", i->preset, "env preset")->capture_default_str();
  ingest->add_option("--method", i->method, "method")->capture_default_str();
  ingest->add_option("--seconds", i->seconds, "publishing time")->capture_default_str();
  ingest->add_option("--chunk-steps", i->chunk_steps, "team steps per chunk (whole episodes)")->capture_default_str();
  ingest->add_option("--domain", i->domain, "DDS domain id (-1 = the configured default)")->capture_default_str();
  AddSecureFlag(ingest, &i->secure_dir, "all", "the replay it starts inherits it; DIR made with --any-run");
  ingest->callback([i, result] {
    if (i->seconds <= 0 || i->chunk_steps <= 0) { *result = InvalidArgumentError("--seconds and --chunk-steps must be > 0"); return; }
    *result = RunIngest(*i);
  });
  auto w = std::make_shared<WeightsFlags>();
  auto* weights = bench->add_subcommand("weights", "PolicyWeights broadcast latency to N receiver processes");
  weights->add_option("--preset", w->preset, "env preset")->capture_default_str();
  weights->add_option("--method", w->method, "method")->capture_default_str();
  weights->add_option("--receivers", w->receivers, "receiver processes")->capture_default_str();
  weights->add_option("--repeats", w->repeats, "broadcasts")->capture_default_str();
  weights->add_option("--domain", w->domain, "DDS domain id (-1 = the configured default)")->capture_default_str();
  AddSecureFlag(weights, &w->secure_dir, "all", "the receivers it starts inherit it; DIR made with --any-run");
  weights->add_flag("--receiver", w->receiver, "internal: run as a receiver");
  weights->add_option("--run", w->run, "internal: run id of the receiver");
  weights->add_option("--id", w->id, "internal: receiver id");
  weights->callback([w, result] { *result = w->receiver ? RunWeightsReceiver(*w) : RunWeightsBench(*w); });
}

}  // namespace mixture::tools
