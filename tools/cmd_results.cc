// `mixture results`: docs/results.md's tables and learning curves from the campaign's run
// directories and archived cells (study/results.h; issue 16 §2).
#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "study/results.h"
#include "tools/commands.h"

namespace mixture::tools {
namespace {

Status RunResults(const study::ResultsOptions& options) {
  ASSIGN_OR_RETURN(study::ResultsReport report, study::WriteResults(options));
  std::printf("results: %d finished and %d running runs\n", report.finished, report.running);
  for (const std::string& f : report.written) std::printf("  wrote %s\n", f.c_str());
  return Status::Ok();
}

}  // namespace

void RegisterResultsCommand(CLI::App& app, Status* result) {
  auto o = std::make_shared<study::ResultsOptions>();
  auto* r = app.add_subcommand(
      "results", "Table 1 rows (mean and 95 % t interval over seeds, the paper's value) and "
                 "learning-curve PNGs from run directories or archived cells");
  r->add_option("--runs", o->runs,
                "run directory, campaign root (<preset>_<method>_s<seed>/ run directories) or "
                "archive directory (*.json cells); repeat for several")
      ->required();
  r->add_option("--out", o->out, "write the generated markdown (table, running seeds, curves) here");
  r->add_option("--update", o->update,
                "replace the block between '<!-- results:begin -->' and '<!-- results:end -->' "
                "of this markdown file");
  r->add_option("--curves", o->curves_dir, "write curves_<preset>.png (gnuplot) into this directory");
  r->add_option("--archive", o->archive_dir,
                "copy every finished cell as <preset>_<method>_s<seed>.json (summary, commit, "
                "evaluation curve) into this directory");
  r->add_option("--set", o->set,
                "the set the run directories belong to (table1, readme, check, ...): archived with "
                "them; cells of two sets are never mixed in one table")
      ->capture_default_str();
  r->add_option("--commit", o->commit,
                "with --archive: the commit to record for runs whose summary.json has none");
  r->add_option("--gnuplot", o->gnuplot, "gnuplot program (run without a shell)")
      ->capture_default_str();
  r->callback([o, result] { *result = RunResults(*o); });
}

}  // namespace mixture::tools
