// `mixture study report STUDY --out DIR`: the user study's tables, tests, figures and training
// sets (paper §5.2; layout and definitions in study/report.h and docs/user-study.md).
#include <cstdio>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "study/report.h"
#include "tools/commands.h"

namespace mixture::tools {
namespace {

struct StudyReportFlags {
  study::ReportOptions options;
  double min_rating = 0;
};

Status RunStudyReport(const CLI::App& cmd, StudyReportFlags flags) {
  if (cmd.get_option("--min-rating")->count() > 0) flags.options.min_rating = flags.min_rating;
  ASSIGN_OR_RETURN(study::ReportSummary summary, study::WriteStudyReport(flags.options));
  std::printf("%s: %d participants, %zu files, %lld training episodes; see %s/report.md\n",
              flags.options.study_dir.c_str(), summary.participants, summary.files.size(),
              static_cast<long long>(summary.training_episodes), flags.options.out_dir.c_str());
  return Status::Ok();
}

}  // namespace

void RegisterStudyReportCommand(CLI::App* study, Status* result) {
  auto flags = std::make_shared<StudyReportFlags>();
  auto* r = study->add_subcommand(
      "report", "tables, tests (Shapiro-Wilk, Levene, paired t, Wilcoxon), figures and merged "
                "training sets of a study directory");
  r->add_option("study", flags->options.study_dir,
                "study directory (STUDY/participants/<id>/participant.json and round files)")
      ->required();
  r->add_option("--out", flags->options.out_dir,
                "output directory: report.md, *.csv, fig4/fig5 PNGs, demos/<level>_<cond>.demo")
      ->required();
  r->add_flag("--wins-only", flags->options.wins_only,
              "training sets: only rounds the team won (statistics always use every round)");
  auto* min_rating = r->add_option("--min-rating", flags->min_rating,
                                   "training sets: only participants rated >= this (needs "
                                   "--ratings)");
  auto* ratings = r->add_option("--ratings", flags->options.ratings_file,
                                "JSON file {\"<participant id>\": rating} for --min-rating");
  min_rating->needs(ratings);
  ratings->needs(min_rating);
  r->add_flag("--free-text", flags->options.free_text,
              "list the answers of free-text demographic questions in report.md (escaped; they "
              "are in participant.json either way)");
  r->add_flag("--no-plots", [flags](int64_t) { flags->options.plots = false; },
              "skip the PNG figures (no gnuplot needed)");
  r->add_option("--gnuplot", flags->options.gnuplot,
                "gnuplot program to run (name in PATH or path; run without a shell)")
      ->capture_default_str();
  r->callback([r, flags, result] { *result = RunStudyReport(*r, *flags); });
}

}  // namespace mixture::tools
