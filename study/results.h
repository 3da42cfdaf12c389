// `mixture results`: the Table 1 campaign (deploy/run-table1.sh) into docs/results.md's tables and
// learning curves, nothing typed by hand (issue 16 §2).
//
// A cell is one (preset, method, seed) run, read from either
//   * a run directory: summary.json (finished) or config.pbtxt without it (running), and
//     metrics.csv (the evaluation curve: rows whose eval_steps_to_win is set), or
//   * an archived cell, DIR/<preset>_<method>_s<seed>.json (written by ArchiveCells): the
//     summary, the build's commit and the evaluation curve, so that the tables can be
//     regenerated on a clone that lacks the run directories.
// The table has one row per (preset, method): the final §8.4 number of each seed, their mean and
// 95 % Student t interval, the paper's Table 1 value, win rate, iterations, env steps, wall time
// and the builds' commits; running seeds are listed in their row. The curves are one PNG per
// preset, as the paper's Fig. 2: every method's mean evaluation steps-to-win over its seeds and
// the min-max band, against env steps (gnuplot, run without a shell: study/plot.h).
// Every error is one line naming the file and field. Functions are thread-compatible.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/status.h"

namespace mixture::study {

// One evaluation of a run (100 episodes every eval_every iterations).
struct CurvePoint {
  int64_t iteration = 0;
  int64_t env_steps = 0;
  double steps_to_win = 0;
  double win_rate = 0;
};

// One (preset, method, seed) run.
struct ResultCell {
  std::string source;  // the run directory or archive file it was read from
  std::string preset, method;
  int64_t seed = 0;
  bool finished = false;
  int64_t iterations = 0;          // finished: done; running: the last row of metrics.csv
  int64_t planned_iterations = 0;  // config.pbtxt's iterations (running runs)
  int64_t env_steps = 0;
  double wall_seconds = 0;
  double steps_to_win_mean = 0, steps_to_win_std = 0, win_rate = 0;
  std::string commit = "unknown";  // the build that wrote summary.json
  nlohmann::ordered_json summary;  // summary.json as read (finished cells)
  std::string config_text;         // RUN/config.pbtxt, the resolved TrainConfig (archived too)
  // The protocol the cell belongs to: "table1" (docs/results/cells), "readme" (the README
  // configurations, docs/results/readme), "check" (runs that test an explanation,
  // docs/results/checks), or another name. An archive names it; an older one without the field
  // takes it from its folder's name; a run directory has the set it is archived into.
  std::string set = "table1";
  std::vector<CurvePoint> curve;   // by iteration
};

// Reads every cell under each root: a root is a run directory, a directory of run directories
// (a campaign root) or an archive directory (*.json cells), or a mix. Subdirectories with neither
// summary.json nor config.pbtxt are skipped. The same (preset, method, seed) from two sources is
// kept once when their summaries agree and is an error naming both otherwise. Cells of two sets
// (a README-configuration cell beside Table 1 cells) are an error naming both: one table holds
// one protocol.
// `run_set`: the set of the run directories among the roots.
StatusOr<std::vector<ResultCell>> LoadCells(const std::vector<std::string>& roots,
                                            const std::string& run_set = "table1");
StatusOr<ResultCell> LoadRunDirectory(const std::string& dir);
StatusOr<ResultCell> LoadArchivedCell(const std::string& file);

// The archive file of a finished cell: one JSON object, {"format", "commit", "summary", "curve":
// {"iteration": [...], "env_steps": [...], "eval_steps_to_win": [...], "eval_win_rate": [...]},
// "config": the resolved config.pbtxt (when known)}. The summary of a run since issue 31 holds
// its command, CPU, BLAS kernels, demonstration file (CRC-32, size, origin) and repeat means.
std::string ArchiveJson(const ResultCell& cell);
// Writes DIR/<preset>_<method>_s<seed>.json for every finished cell (atomically); `commit`
// replaces an unknown commit (runs whose summary.json predates the field). A run directory built
// from a modified tree (commit "...-dirty") is refused: an archived cell must name a commit that
// reruns it. Appends the written paths to *written.
Status ArchiveCells(const std::vector<ResultCell>& cells, const std::string& dir,
                    const std::string& commit, std::vector<std::string>* written);
// The set an archive without a "set" field belongs to, from its folder's name.
std::string SetOfFolder(const std::string& folder);

// The paper's Table 1 (steps to win, lower is better; the seeds file's Table 1, as in
// docs/results.md's "paper" column); nullopt for a preset or method it does not have.
std::optional<double> PaperStepsToWin(const std::string& preset, const std::string& method);
// The table's order of presets and methods (the paper's); unknown names sort after, by name.
int PresetRank(const std::string& preset);
int MethodRank(const std::string& method);

// Mean of `values` and the half-width of its two-sided 95 % Student t interval (t quantile with
// n - 1 degrees of freedom x sample std / sqrt(n)); the half-width is NaN for fewer than 2.
struct SeedInterval {
  int n = 0;
  double mean = 0;
  double half_width = 0;
};
SeedInterval MeanInterval95(const std::vector<double>& values);

// The difference mean(b) - mean(a) of two sets of seeds and the half-width of its two-sided 95 %
// Welch interval (Welch-Satterthwaite degrees of freedom); half-width and df NaN when a set has
// fewer than 2.
struct WelchDifference {
  int n_a = 0, n_b = 0;
  double difference = 0, half_width = 0, df = 0;
};
WelchDifference WelchInterval95(const std::vector<double>& a, const std::vector<double>& b);

// The comparison table: per preset, MixTURE against each baseline with at least two seeds each
// (the Welch interval of the baseline's minus MixTURE's steps-to-win, our verdict and the
// paper's); "" when no preset has such a pair.
std::string ComparisonMarkdown(const std::vector<ResultCell>& cells);
// Per preset of `reference` (the bc_dc_reference set): its BC+DC beside the paper's, the fixed
// BC+DC and MixTURE of `table1`, whether the paper's value is inside each 95 % interval, and the
// reference BC+DC minus MixTURE with its Welch interval; "" without reference cells.
std::string ReferenceComparisonMarkdown(const std::vector<ResultCell>& reference,
                                        const std::vector<ResultCell>& table1);

// The generated markdown: the table, the comparison table, the running seeds and, when `curve_files` (by preset) is not
// empty, the curves' image links, relative to `markdown_dir` (the directory of the .md file).
struct CurveFile {
  std::string preset, path;
};
std::string ResultsMarkdown(const std::vector<ResultCell>& cells,
                            const std::vector<CurveFile>& curve_files,
                            const std::string& markdown_dir);

// `text` with the part between the lines `<!-- results:begin -->` and `<!-- results:end -->`
// replaced by `block`; InvalidArgument naming `name` when the markers are missing, repeated or
// out of order.
inline constexpr const char* kResultsBegin = "<!-- results:begin -->";
inline constexpr const char* kResultsEnd = "<!-- results:end -->";
StatusOr<std::string> ReplaceResultsBlock(const std::string& text, const std::string& block,
                                          const std::string& name);

// The gnuplot script of one preset's curves (every finished method with env steps), and the
// PNG it renders; InvalidArgument when the preset has no curve to draw.
StatusOr<std::string> CurvesScript(const std::vector<ResultCell>& cells, const std::string& preset);
StatusOr<std::string> RenderCurves(const std::string& gnuplot,
                                   const std::vector<ResultCell>& cells, const std::string& preset);

// `mixture results`: everything above in one call.
struct ResultsOptions {
  std::vector<std::string> runs;
  std::string out;           // a markdown file with the block's content (optional)
  std::string update;        // a markdown file whose results block is replaced (optional)
  std::string curves_dir;    // curves_<preset>.png (optional)
  std::string archive_dir;   // archive every finished cell here (optional)
  std::string commit;        // for --archive: the commit of runs that do not record one
  std::string set = "table1";  // the set run directories belong to (archived with it)
  std::string summary_png;   // the Table 1 summary figure (optional)
  // Table 1 cells (set table1) to compare the cells with: ReferenceComparisonMarkdown is added
  // to the markdown (the bc_dc_reference set's page). Optional.
  std::vector<std::string> compare_with;
  std::string gnuplot = "gnuplot";
};
struct ResultsReport {
  int finished = 0, running = 0;
  std::vector<std::string> written;
};
StatusOr<ResultsReport> WriteResults(const ResultsOptions& options);

// The files `options` generates (curves, summary figure, --out, --update: the whole markdown file
// with its block replaced), in memory; nothing is archived or written.
struct GeneratedFile {
  std::string path, bytes;
};
StatusOr<std::vector<GeneratedFile>> GenerateResultFiles(const ResultsOptions& options);

// The gnuplot script of the summary figure: per preset (3 x 3 panels) each method's mean over
// seeds with its 95 % t interval, beside the paper's value.
StatusOr<std::string> SummaryScript(const std::vector<ResultCell>& cells);

// `mixture results --regenerate DOCS`: every generated results file from the archives under
// DOCS/results/ — cells/ (set table1) into DOCS/results.md, DOCS/img/curves_*.png and
// DOCS/img/table1_summary.png; bc_dc_reference/ into DOCS/results_bc_dc.md; readme/ into
// DOCS/results_readme.md and DOCS/img/readme/. With `check` nothing is written: every file is
// compared byte for byte with what is there, and the differing ones listed.
struct RegenerateReport {
  std::vector<std::string> written, compared, differing;
};
StatusOr<RegenerateReport> RegenerateResults(const std::string& docs, const std::string& gnuplot,
                                             bool check);

}  // namespace mixture::study
