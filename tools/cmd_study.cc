// `mixture study serve|report`: the user study (docs/user-study.md).
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "study/codes.h"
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
  bool open_join = false;
  std::string tls_cert, tls_key;
};

bool IsLoopback(const std::string& bind) {
  return bind == "127.0.0.1" || bind == "localhost" || bind == "::1" || bind.rfind("127.", 0) == 0;
}

Status RunStudyServe(const ServeFlags& f) {
  ui::InstallTerminationHandlers();
  ASSIGN_OR_RETURN(auto protocol, study::LoadProtocol(f.protocol));
  if (f.port < 0 || f.port > 65535) return InvalidArgumentError("--port must be in [0, 65535]");
  if (f.open_join && !IsLoopback(f.bind)) {
    return InvalidArgumentError("--open-join is for a pilot on this machine (--bind 127.0.0.1): participants at "
                                "other machines join with codes (mixture study codes)");
  }
  ASSIGN_OR_RETURN(auto site, study::StudySite::Create(protocol, f.dir, f.open_join));
  ui::ServeOptions serve;
  serve.bind = f.bind;
  serve.port = f.port;
  serve.banner = "study";
  serve.frame_ancestors = "'self'";  // the study page frames its rounds
  serve.tls_cert = f.tls_cert;
  serve.tls_key = f.tls_key;
  serve.detail = "(" + protocol.name() + " -> " + f.dir + ")";
  return ui::ServeApp(*site, serve);
}

struct CodesFlags {
  std::string dir, url;
  int count = 0;
};

Status RunStudyCodes(const CodesFlags& f) {
  ASSIGN_OR_RETURN(const auto added, study::IssueCodes(f.dir, f.count, f.url));
  for (const auto& c : added) std::printf("%s\t%s\n", c.id.c_str(), c.code.c_str());
  std::fprintf(stderr, "study codes: %zu new codes in %s/codes.tsv; print %s/codes-sheet.txt\n", added.size(),
               f.dir.c_str(), f.dir.c_str());
  return Status::Ok();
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
  serve->add_flag("--open-join", f->open_join,
                  "participants join with a typed or assigned id instead of a code (a pilot on this "
                  "machine only: refused with another --bind)");
  serve->add_option("--tls-cert", f->tls_cert,
                    "HTTPS with this PEM certificate (with --tls-key; deploy/tls-cert.sh makes a pair): "
                    "for participants at other machines");
  serve->add_option("--tls-key", f->tls_key, "the certificate's private key (PEM)");
  serve->callback([f, result] { *result = RunStudyServe(*f); });
  auto codes = std::make_shared<CodesFlags>();
  auto* issue = study->add_subcommand(
      "codes", "issue participant codes: appends N to STUDY/codes.tsv and writes STUDY/codes-sheet.txt to print");
  issue->add_option("--dir", codes->dir, "study directory (created if needed)")->required();
  issue->add_option("--count", codes->count, "how many new codes")->required();
  issue->add_option("--url", codes->url, "the study page's address, printed on each slip");
  issue->callback([codes, result] { *result = RunStudyCodes(*codes); });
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
