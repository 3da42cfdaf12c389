// `mixture study serve|report`: the user study (docs/user-study.md).
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "study/compare.h"
#include "study/protocol.h"
#include "study/serve.h"
#include "tools/commands.h"
#include "ui/http_server.h"

namespace mixture::tools {
namespace {

struct ServeFlags {
  std::string protocol;
  std::string dir;
  std::string bind = "127.0.0.1";
  int port = 8080;
};

Status RunStudyServe(const ServeFlags& f) {
  ui::InstallTerminationHandlers();
  ASSIGN_OR_RETURN(auto protocol, study::LoadProtocol(f.protocol));
  if (f.port < 0 || f.port > 65535) return InvalidArgumentError("--port must be in [0, 65535]");
  ASSIGN_OR_RETURN(auto site, study::StudySite::Create(protocol, f.dir));
  ui::ServeOptions serve;
  serve.bind = f.bind;
  serve.port = f.port;
  serve.banner = "study";
  serve.detail = "(" + protocol.name() + " -> " + f.dir + ")";
  return ui::ServeApp(*site, serve);
}

}  // namespace

void RegisterStudyCommands(CLI::App& app, Status* result) {
  auto* study = app.add_subcommand("study", "run the user study (serve) and analyse it (report)");
  study->require_subcommand(1);
  auto f = std::make_shared<ServeFlags>();
  auto* serve = study->add_subcommand(
      "serve", "serve the study's pages: participants join, play the protocol's rounds, answer the forms");
  serve->add_option("--protocol", f->protocol, "StudyProtocol text proto (e.g. configs/study_fc.pbtxt)")
      ->required();
  serve->add_option("--dir", f->dir, "study directory (created; resumed when it exists)")->required();
  serve->add_option("--bind", f->bind, "address to listen on")->capture_default_str();
  serve->add_option("--port", f->port, "port (0 = any free port)")->capture_default_str();
  serve->callback([f, result] { *result = RunStudyServe(*f); });
  auto runs = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  auto* compare = study->add_subcommand(
      "compare", "Fig. 3: steps-to-win of the runs trained on a study's data, per level and method");
  compare->add_option("--run", *runs, "LEVEL=RUN_DIR (repeat; RUN_DIR/summary.json names the method)")
      ->required();
  compare->add_option("--out", *out, "output folder (compare.md, compare.csv, compare.png)")->required();
  compare->callback([runs, out, result] {
    std::vector<study::CompareRun> parsed;
    for (const std::string& r : *runs) {
      auto run = study::ParseCompareRun(r);
      if (!run.ok()) {
        *result = run.status();
        return;
      }
      parsed.push_back(*run);
    }
    *result = study::WriteComparison(parsed, *out);
    if (result->ok()) std::printf("wrote %s/compare.md, compare.csv, compare.png\n", out->c_str());
  });
  RegisterStudyReportCommand(study, result);
}

}  // namespace mixture::tools
