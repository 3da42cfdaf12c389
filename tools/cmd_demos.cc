// `mixture demos generate|inspect|validate`: heuristic demonstration files (§4.5).
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/json.h"
#include "common/logging.h"
#include "common/text_proto.h"
#include "config.pb.h"
#include "envs/demos/demo_augment.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "envs/heuristics/kmeans.h"
#include "envs/heuristics/policy_stats.h"
#include "tools/commands.h"

namespace mixture::tools {
namespace {

struct GenerateFlags {
  EnvFlags env;
  int64_t steps = 10000;
  uint64_t seed = 0;
  bool with_comm = false;
  std::string out;
  std::string config;
};

// Fills flags that were not given on the command line from a DemoGenConfig file.
Status ApplyConfig(const CLI::App& cmd, GenerateFlags* f) {
  if (f->config.empty()) return Status::Ok();
  proto::DemoGenConfig config;
  RETURN_IF_ERROR(LoadTextProto(f->config, &config));
  auto unset = [&](const char* name) { return cmd.get_option(name)->count() == 0; };
  if (unset("--env")) f->env.preset = config.env().preset();
  if (unset("--n-fires")) f->env.n_fires = config.env().n_fires();
  if (unset("--max-steps")) f->env.max_steps = config.env().max_steps();
  if (unset("--steps") && config.steps() != 0) f->steps = config.steps();
  if (unset("--seed")) f->seed = config.seed();
  if (unset("--with-comm")) f->with_comm = config.with_comm();
  if (f->env.preset.empty()) {
    return InvalidArgumentError(f->config + ": env.preset is required (or pass --env)");
  }
  return Status::Ok();
}

Status RunGenerate(const GenerateFlags& f) {
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(f.env.preset, {f.env.n_fires, f.env.max_steps}));
  if (f.steps <= 0) return InvalidArgumentError("--steps must be > 0");
  auto progress = [](int64_t steps, int64_t episodes) {
    std::fprintf(stderr, "\r%lld steps, %lld episodes", static_cast<long long>(steps),
                 static_cast<long long>(episodes));
  };
  ASSIGN_OR_RETURN(auto episodes, envs::GenerateDemos(spec, f.steps, f.seed, progress));
  std::fprintf(stderr, "\n");
  auto header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", f.seed,
                                     f.with_comm ? core::kCommSize : 0);
  if (f.with_comm) {
    LOG_INFO("clustering heuristic messages (K = {})", core::kCommSize);
    RETURN_IF_ERROR(envs::AddHeuristicComm(*spec, &episodes, f.seed));
    header.set_generator("heuristic+kmeans");
  }
  RETURN_IF_ERROR(envs::WriteDemoFile(f.out, header, episodes));
  int64_t total = 0;
  for (const auto& e : episodes) total += e.length();
  std::printf("wrote %s: %zu episodes, %lld steps\n", f.out.c_str(), episodes.size(),
              static_cast<long long>(total));
  return Status::Ok();
}

// What `demos inspect` reports of a file's episodes.
struct DemoSummary {
  envs::LengthStats lengths;  // episode lengths
  double won = 0;             // fraction of won episodes
  std::vector<double> seconds;  // human files: the demonstrator's time per step
  envs::LengthStats step_seconds;
};

DemoSummary SummarizeDemos(const envs::Demonstrations& demos) {
  DemoSummary d;
  std::vector<double> lengths;
  int wins = 0;
  for (const auto& e : demos.episodes) {
    lengths.push_back(e.length());
    wins += e.won();
  }
  d.lengths = envs::Summarize(lengths);
  d.won = lengths.empty() ? 0.0 : static_cast<double>(wins) / lengths.size();
  for (const auto& e : demos.episodes) {
    for (float v : e.step_seconds()) d.seconds.push_back(v);
  }
  d.step_seconds = envs::Summarize(d.seconds);
  return d;
}

void PrintInspectJson(const std::string& path, const proto::DemoHeader& h, const DemoSummary& d) {
  const envs::LengthStats& s = d.lengths;
  const envs::LengthStats& t = d.step_seconds;
  JsonObject classes;
  for (const auto& c : h.classes()) {
    classes.Add(c.name(), JsonObject()
                              .Add("count", c.count())
                              .Add("obs_size", c.obs_size())
                              .Add("num_actions", c.num_actions()));
  }
  JsonObject out;
  out.Add("file", path).Add("preset", h.preset()).Add("source",
      proto::DemoSource_Name(h.source())).Add("with_comm", h.with_comm());
  out.Add("episodes", static_cast<long long>(h.num_episodes()))
      .Add("steps", static_cast<long long>(h.num_steps()));
  out.Add("mean", s.mean).Add("std", s.std).Add("median", s.median).Add("max", s.max);
  out.Add("won_fraction", d.won).Add("max_steps", h.max_steps()).Add("classes", classes);
  if (!d.seconds.empty()) {
    out.Add("step_seconds_mean", t.mean).Add("step_seconds_median", t.median)
        .Add("step_seconds_max", t.max);
  }
  if (!h.participant().empty()) {
    out.Add("participant", h.participant()).Add("condition", h.condition())
        .Add("level", h.level());
  }
  std::printf("%s\n", out.ToString().c_str());
}

void PrintInspectText(const std::string& path, const proto::DemoHeader& h, const DemoSummary& d) {
  const envs::LengthStats& s = d.lengths;
  const envs::LengthStats& t = d.step_seconds;
  std::printf("%s: preset %s, source %s, %s, cap %d\n", path.c_str(), h.preset().c_str(),
              proto::DemoSource_Name(h.source()).c_str(),
              h.with_comm() ? "with comm (K = 26)" : "no comm", h.max_steps());
  std::printf("  %lld episodes, %lld steps; episode length mean %.3f std %.3f median %.1f "
              "max %.0f; won %.3f\n", static_cast<long long>(h.num_episodes()),
              static_cast<long long>(h.num_steps()), s.mean, s.std, s.median, s.max, d.won);
  for (const auto& c : h.classes()) {
    std::printf("  class %s x %d: obs %d, actions %d\n", c.name().c_str(), c.count(),
                c.obs_size(), c.num_actions());
  }
  if (!d.seconds.empty()) {
    std::printf("  demonstration time per step: mean %.2f s, median %.2f s, max %.2f s "
                "(%zu timed steps)\n", t.mean, t.median, t.max, d.seconds.size());
  }
  if (!h.participant().empty()) {
    std::printf("  participant %s, condition %s, level %s\n", h.participant().c_str(),
                h.condition().c_str(), h.level().c_str());
  }
}

Status RunInspect(const std::string& path, bool json) {
  ASSIGN_OR_RETURN(auto demos, envs::ReadDemoFile(path));
  const DemoSummary summary = SummarizeDemos(demos);
  if (json) {
    PrintInspectJson(path, demos.header, summary);
  } else {
    PrintInspectText(path, demos.header, summary);
  }
  return Status::Ok();
}

// The file's episodes under the eight symmetries of the grid (envs/demos/demo_augment.h).
Status RunAugment(const std::string& in, const std::string& out) {
  ASSIGN_OR_RETURN(auto demos, envs::ReadDemoFile(in));
  const auto& h = demos.header;
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(h.preset(), {h.n_fires(), h.max_steps()}));
  RETURN_IF_ERROR(envs::CheckDemoHeaderMatchesSpec(h, *spec));
  ASSIGN_OR_RETURN(auto episodes, envs::AugmentWithSymmetries(*spec, demos.episodes));
  proto::DemoHeader header = h;
  header.set_generator(h.generator() + "+symmetries");
  RETURN_IF_ERROR(envs::WriteDemoFile(out, header, episodes));
  std::printf("wrote %s: %zu episodes (%zu x 8 symmetries)\n", out.c_str(), episodes.size(),
              demos.episodes.size());
  return Status::Ok();
}

// Every episode's length, outcome, actions (and messages, seconds) as one JSON object:
// {"preset", "episodes": [{"length", "won", "actions": [[a per robot] per step], ...}]}.
Status RunExport(const std::string& path, bool with_obs) {
  ASSIGN_OR_RETURN(auto demos, envs::ReadDemoFile(path));
  const auto& h = demos.header;
  int n = 0;
  int64_t obs_size = 0;
  for (const auto& c : h.classes()) {
    n += c.count();
    obs_size += static_cast<int64_t>(c.count()) * c.obs_size();
  }
  auto rows = [](const auto& values, int64_t width, int64_t length) {
    nlohmann::json out = nlohmann::json::array();
    for (int64_t t = 0; t < length; ++t) {
      nlohmann::json row = nlohmann::json::array();
      for (int64_t k = 0; k < width; ++k) row.push_back(values[t * width + k]);
      out.push_back(std::move(row));
    }
    return out;
  };
  nlohmann::json episodes = nlohmann::json::array();
  for (const auto& e : demos.episodes) {
    nlohmann::json j = {{"length", e.length()}, {"won", e.won()},
                        {"actions", rows(e.actions(), n, e.length())}};
    if (h.with_comm()) j["messages"] = rows(e.messages(), n, e.length());
    if (e.step_seconds_size() > 0) {
      j["step_seconds"] = std::vector<float>(e.step_seconds().begin(), e.step_seconds().end());
    }
    if (e.away_seconds_size() > 0) {
      j["away_seconds"] = std::vector<float>(e.away_seconds().begin(), e.away_seconds().end());
    }
    if (e.choice_seconds_size() > 0) {
      auto floats = [](const google::protobuf::RepeatedField<float>& v) { return std::vector<float>(v.begin(), v.end()); };
      std::vector<float> c = floats(e.choice_seconds());
      nlohmann::json per_step = nlohmann::json::array();
      for (int64_t t = 0; t < e.length(); ++t) per_step.push_back(std::vector<float>(c.begin() + t * n, c.begin() + (t + 1) * n));
      j["choice_seconds"] = std::move(per_step);
      if (e.message_choice_seconds_size() > 0) {
        std::vector<float> m = floats(e.message_choice_seconds());
        nlohmann::json ms = nlohmann::json::array();
        for (int64_t t = 0; t < e.length(); ++t) ms.push_back(std::vector<float>(m.begin() + t * n, m.begin() + (t + 1) * n));
        j["message_choice_seconds"] = std::move(ms);
      }
    }
    if (with_obs) j["obs"] = rows(e.obs(), obs_size, e.length());
    episodes.push_back(std::move(j));
  }
  const nlohmann::json out = {{"file", path}, {"preset", h.preset()},
                              {"source", proto::DemoSource_Name(h.source())},
                              {"with_comm", h.with_comm()}, {"seed", h.seed()},
                              {"episodes", std::move(episodes)}};
  std::printf("%s\n", out.dump().c_str());
  return Status::Ok();
}

Status RunValidate(const std::string& path, const std::string& preset) {
  std::shared_ptr<const core::EnvSpec> spec;
  if (!preset.empty()) {
    ASSIGN_OR_RETURN(spec, core::MakeEnvSpec(preset));
  }
  ASSIGN_OR_RETURN(auto demos, envs::ReadDemoFile(path, spec.get()));
  std::printf("%s: OK (%lld episodes, %lld steps)\n", path.c_str(),
              static_cast<long long>(demos.header.num_episodes()),
              static_cast<long long>(demos.header.num_steps()));
  return Status::Ok();
}

}  // namespace

void RegisterDemosCommand(CLI::App& app, Status* result) {
  auto* demos = app.add_subcommand("demos", "generate, inspect and validate demonstration files");
  demos->require_subcommand(1);

  auto gen = std::make_shared<GenerateFlags>();
  auto* g = demos->add_subcommand("generate", "record heuristic demonstrations (whole episodes)");
  AddEnvFlags(g, &gen->env, /*required=*/false);
  g->add_option("--config", gen->config, "DemoGenConfig text proto (flags given override it)");
  g->add_option("--steps", gen->steps, "collect whole episodes until at least this many steps")
      ->capture_default_str();
  g->add_option("--seed", gen->seed, "base seed")->capture_default_str();
  g->add_flag("--with-comm", gen->with_comm, "add K-means heuristic messages (K = 26, §4.4)");
  g->add_option("--out", gen->out, "output file")->required();
  g->callback([g, gen, result] {
    *result = ApplyConfig(*g, gen.get());
    if (result->ok() && gen->env.preset.empty()) {
      *result = InvalidArgumentError("--env or --config is required");
    }
    if (result->ok()) *result = RunGenerate(*gen);
  });

  auto inspect_path = std::make_shared<std::string>();
  auto inspect_json = std::make_shared<bool>(false);
  auto* i = demos->add_subcommand("inspect", "print a demonstration file's summary");
  i->add_option("file", *inspect_path, "demonstration file")->required();
  i->add_flag("--json", *inspect_json, "print one JSON object");
  i->callback([=] { *result = RunInspect(*inspect_path, *inspect_json); });

  auto export_path = std::make_shared<std::string>();
  auto export_obs = std::make_shared<bool>(false);
  auto* x = demos->add_subcommand("export", "print a demonstration file's episodes as JSON");
  x->add_option("file", *export_path, "demonstration file")->required();
  x->add_flag("--json", "JSON output (the only format; accepted for clarity)");
  x->add_flag("--obs", *export_obs, "include the observations (large)");
  x->callback([=] { *result = RunExport(*export_path, *export_obs); });

  auto aug = std::make_shared<std::pair<std::string, std::string>>();
  auto aug_sym = std::make_shared<bool>(false);
  auto* a = demos->add_subcommand(
      "augment", "write a file with every episode under the grid's 8 symmetries (rotations, reflections)");
  a->add_option("file", aug->first, "demonstration file")->required();
  a->add_option("--out", aug->second, "output file (8x the episodes, the originals first)")->required();
  a->add_flag("--symmetries", *aug_sym, "the dihedral symmetries of the square (the one augmentation)");
  a->callback([=] {
    *result = *aug_sym ? RunAugment(aug->first, aug->second)
                       : InvalidArgumentError("demos augment: choose an augmentation (--symmetries)");
  });

  auto validate_path = std::make_shared<std::string>();
  auto validate_preset = std::make_shared<std::string>();
  auto* v = demos->add_subcommand("validate", "check a demonstration file end to end");
  v->add_option("file", *validate_path, "demonstration file")->required();
  v->add_option("--env", *validate_preset, "also require this preset's layout");
  v->callback([=] { *result = RunValidate(*validate_path, *validate_preset); });
}

}  // namespace mixture::tools
