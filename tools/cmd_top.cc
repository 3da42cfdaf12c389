// `mixture top`: live metrics of every process of a run (a table refreshed in place, one
// snapshot with --once, JSON with --json, every sample appended to --csv).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <string>

#include "common/dds/messages.h"
#include "common/json.h"
#include "tools/commands.h"
#include "tools/run_flags.h"

namespace mixture::tools {
namespace {

using Clock = std::chrono::steady_clock;

struct TopFlags {
  RunFlags run;
  std::string csv;
  bool once = false, json = false;
  double interval = 1.0, wait = 3.0;
};

struct Seen {
  std::string role;
  int64_t step = 0, wall_ns = 0;
  std::map<std::string, double> values;
  Clock::time_point received;
};

std::string Num(const std::map<std::string, double>& v, const char* key, const char* fmt = "%.4g") {
  auto it = v.find(key);
  if (it == v.end()) return "-";
  char buf[32];
  std::snprintf(buf, sizeof(buf), fmt, it->second);
  return buf;
}

std::string Table(const std::map<std::string, Seen>& seen) {
  std::string out;
  char line[512];
  std::snprintf(line, sizeof(line), "%-12s %-8s %6s %9s %10s %6s %9s %10s %8s %9s %7s %9s\n", "source",
                "role", "age_s", "step", "rate/s", "lag", "queue", "pol_loss", "bc_loss", "last_eval",
                "expert", "live/rej");
  out += line;
  for (const auto& [source, s] : seen) {
    const auto& v = s.values;
    const double age = std::chrono::duration<double>(Clock::now() - s.received).count();
    std::string rate = v.count("steps_per_second") ? Num(v, "steps_per_second", "%.0f")
                                                   : Num(v, "ingest_steps_per_second", "%.0f");
    std::string lag = v.count("policy_lag") ? Num(v, "policy_lag", "%.0f") : Num(v, "max_policy_lag", "%.0f");
    // Expert episodes (replay: its table, learner: the set it trains on) and the live
    // episodes received / rejected since the process started.
    const std::string live = v.count("live_episodes")
                                 ? Num(v, "live_episodes", "%.0f") + "/" + Num(v, "live_rejected", "%.0f")
                                 : "-";
    std::snprintf(line, sizeof(line), "%-12s %-8s %6.1f %9lld %10s %6s %9s %10s %8s %9s %7s %9s\n",
                  source.c_str(), s.role.c_str(), age, static_cast<long long>(s.step), rate.c_str(),
                  lag.c_str(), Num(v, "online_steps", "%.0f").c_str(), Num(v, "policy_loss").c_str(),
                  Num(v, "bc_loss").c_str(), Num(v, "eval_steps_to_win", "%.3f").c_str(),
                  Num(v, "expert_episodes", "%.0f").c_str(), live.c_str());
    out += line;
  }
  return out;
}

// Opens --csv for appending (a new file gets the header row); nullptr without --csv.
StatusOr<std::FILE*> OpenCsv(const std::string& path) {
  if (path.empty()) return static_cast<std::FILE*>(nullptr);
  const bool fresh = !std::filesystem::exists(path);
  std::FILE* csv = std::fopen(path.c_str(), "a");
  if (!csv) return NotFoundError("cannot open --csv " + path);
  if (fresh) std::fprintf(csv, "wall_seconds,source,role,step,metric,value\n");
  return csv;
}

// Keeps a received Metrics sample as its source's latest (and appends it to the CSV, if any).
void Record(const mixture_msg_Metrics& m, std::map<std::string, Seen>* seen, std::FILE* csv) {
  Seen& s = (*seen)[std::string(m.source, strnlen(m.source, sizeof(m.source)))];
  s.role = std::string(m.role, strnlen(m.role, sizeof(m.role)));
  s.step = m.step;
  s.wall_ns = m.wall_ns;
  s.values = dds::MetricValues(m);
  s.received = Clock::now();
  if (csv) {
    for (const auto& [k, v] : s.values) {
      std::fprintf(csv, "%.3f,%s,%s,%lld,%s,%.9g\n", m.wall_ns / 1e9, m.source, s.role.c_str(),
                   static_cast<long long>(m.step), k.c_str(), v);
    }
  }
}

// One JSON object keyed by source: the sample's header (role, step, sent_wall_seconds) and every
// metric by name (non-finite values as -1). No key twice (docs/protocol.md, Metrics): a metric
// named like a header key, or starting with "metric:", is written as "metric:<name>" (a
// one-to-one renaming that never yields a header key; the map has each name once).
std::string SnapshotJson(const std::map<std::string, Seen>& seen) {
  JsonObject all;
  for (const auto& [source, s] : seen) {
    JsonObject o;
    o.Add("role", s.role).Add("step", static_cast<long long>(s.step));
    o.Add("sent_wall_seconds", s.wall_ns / 1e9);
    for (const auto& [k, v] : s.values) {
      const bool rename = k == "role" || k == "step" || k == "sent_wall_seconds" || k.rfind("metric:", 0) == 0;
      o.Add(rename ? "metric:" + k : k, std::isfinite(v) ? v : -1.0);
    }
    all.Add(source, o);
  }
  return all.ToString();
}

// Takes the Metrics samples as they arrive (waiting up to 100 ms each time); with --once, prints
// the snapshot after --wait seconds and stops, else redraws the table every --interval seconds.
Status RunTop(const TopFlags& f) {
  ASSIGN_OR_RETURN(dds::RunAddress run, Address(f.run));
  if (f.interval <= 0 || f.wait <= 0) return InvalidArgumentError("--interval and --wait must be > 0");
  RETURN_IF_ERROR(JoinSecurely(f.run.secure_dir, "observer", run.run_id, run.domain));
  dds::InstallStopSignals();
  ASSIGN_OR_RETURN(auto participant, dds::Participant::Create(run.domain, dds::RunPartition(run.run_id)));
  ASSIGN_OR_RETURN(auto reader, dds::Reader<mixture_msg_Metrics>::Create(*participant));
  ASSIGN_OR_RETURN(std::FILE* csv, OpenCsv(f.csv));
  std::map<std::string, Seen> seen;
  const auto start = Clock::now();
  auto last_draw = Clock::now();
  while (!dds::StopRequested()) {
    bool ready = false;
    RETURN_IF_ERROR(reader.Wait(DDS_MSECS(100), &ready));
    RETURN_IF_ERROR(reader.Take(64, [&](const mixture_msg_Metrics& m, const dds::SampleInfo& info) {
      if (info.valid_data) Record(m, &seen, csv);
    }).status());
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    if (f.once) {
      if (elapsed < f.wait) continue;
      std::printf("%s", f.json ? (SnapshotJson(seen) + "\n").c_str() : Table(seen).c_str());
      break;
    }
    if (std::chrono::duration<double>(Clock::now() - last_draw).count() >= f.interval) {
      last_draw = Clock::now();
      std::printf("\033[H\033[2Jrun %s — %zu processes — %.0f s\n%s", run.run_id.c_str(), seen.size(),
                  elapsed, Table(seen).c_str());
      std::fflush(stdout);
      if (csv) std::fflush(csv);
    }
  }
  if (csv) std::fclose(csv);
  if (f.once && seen.empty()) return UnavailableError("no process of run " + run.run_id + " published metrics within --wait");
  return Status::Ok();
}

}  // namespace

void RegisterTopCommand(CLI::App& app, Status* result) {
  auto tf = std::make_shared<TopFlags>();
  auto* top = app.add_subcommand("top", "live metrics of every process of a run");
  AddRunFlags(top, &tf->run);
  top->add_option("--csv", tf->csv, "append every received metric to this CSV");
  top->add_flag("--once", tf->once, "print one snapshot after --wait seconds and exit");
  top->add_flag("--json", tf->json, "with --once: one JSON object keyed by source");
  top->add_option("--interval", tf->interval, "seconds between refreshes")->capture_default_str();
  top->add_option("--wait", tf->wait, "with --once: seconds to collect")->capture_default_str();
  AddSecureFlag(top, &tf->run.secure_dir, "observer");
  top->callback([tf, result] { *result = RunTop(*tf); });

}

}  // namespace mixture::tools
