// Reading the campaign's cells (run directories and archived cells) and archiving them.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <tuple>

#include "common/csv.h"
#include "common/file_util.h"
#include "study/results.h"

namespace mixture::study {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

constexpr const char* kArchiveFormat = "mixture-results-cell/1";

bool IsFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

StatusOr<Json> ParseJson(const std::string& path) {
  ASSIGN_OR_RETURN(std::string text, ReadFile(path));
  Json j = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return InvalidArgumentError(path + ": not valid JSON");
  if (!j.is_object()) return InvalidArgumentError(path + ": not a JSON object");
  return j;
}

Status NumberField(const Json& j, const std::string& path, const char* key, double* out) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number() || !std::isfinite(it->get<double>())) {
    return InvalidArgumentError(path + ": field '" + key + "' missing or not a finite number");
  }
  *out = it->get<double>();
  return Status::Ok();
}

Status IntField(const Json& j, const std::string& path, const char* key, int64_t* out) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number_integer()) {
    return InvalidArgumentError(path + ": field '" + key + "' missing or not an integer");
  }
  *out = it->get<int64_t>();
  return Status::Ok();
}

Status StringField(const Json& j, const std::string& path, const char* key, std::string* out) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_string() || it->get<std::string>().empty()) {
    return InvalidArgumentError(path + ": field '" + key + "' missing or not a string");
  }
  *out = it->get<std::string>();
  return Status::Ok();
}

// The summary.json fields of a finished cell (`path` names the file in errors).
Status ReadSummary(const Json& s, const std::string& path, ResultCell* c) {
  RETURN_IF_ERROR(StringField(s, path, "preset", &c->preset));
  RETURN_IF_ERROR(StringField(s, path, "method", &c->method));
  RETURN_IF_ERROR(IntField(s, path, "seed", &c->seed));
  RETURN_IF_ERROR(IntField(s, path, "iterations", &c->iterations));
  RETURN_IF_ERROR(IntField(s, path, "env_steps", &c->env_steps));
  RETURN_IF_ERROR(NumberField(s, path, "wall_seconds", &c->wall_seconds));
  RETURN_IF_ERROR(NumberField(s, path, "steps_to_win_mean", &c->steps_to_win_mean));
  RETURN_IF_ERROR(NumberField(s, path, "steps_to_win_std", &c->steps_to_win_std));
  RETURN_IF_ERROR(NumberField(s, path, "win_rate", &c->win_rate));
  auto commit = s.find("commit");
  if (commit != s.end() && commit->is_string() && !commit->get<std::string>().empty()) {
    c->commit = commit->get<std::string>();
  }
  c->summary = s;
  c->finished = true;
  return Status::Ok();
}

bool ParseNumber(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*out);
}

// metrics.csv: the last iteration and the evaluation rows (eval_steps_to_win >= 0); a repeated
// iteration (a resumed run) keeps its last row.
Status ReadMetrics(const std::string& path, ResultCell* c) {
  ASSIGN_OR_RETURN(std::string text, ReadFile(path));
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line)) return InvalidArgumentError(path + ": empty file");
  const auto header = SplitCsvLine(line);
  auto col = [&](const char* name) {
    auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  };
  const int it_col = col("iteration"), x = col("env_steps"), y = col("eval_steps_to_win"),
            w = col("eval_win_rate");
  for (auto [name, k] : {std::pair{"iteration", it_col}, {"env_steps", x},
                         {"eval_steps_to_win", y}, {"eval_win_rate", w}}) {
    if (k < 0) return InvalidArgumentError(path + ": no column '" + name + "'");
  }
  std::map<int64_t, CurvePoint> evals;
  int64_t last = 0;
  for (int row = 2; std::getline(in, line); ++row) {
    if (line.empty()) continue;
    const auto v = SplitCsvLine(line);
    double it = 0, steps = 0, stw = 0, win = 0;
    if (static_cast<int>(v.size()) <= std::max({it_col, x, y, w}) || !ParseNumber(v[it_col], &it) ||
        !ParseNumber(v[x], &steps)) {
      return InvalidArgumentError(path + ":" + std::to_string(row) +
                                  ": short row or no iteration / env_steps");
    }
    last = static_cast<int64_t>(it);
    evals.erase(last);
    if (!ParseNumber(v[y], &stw) || stw < 0) continue;
    if (!ParseNumber(v[w], &win)) win = -1;  // as metrics.csv writes "none"
    evals[last] = {last, static_cast<int64_t>(steps), stw, win};
  }
  c->curve.clear();
  for (const auto& [it, p] : evals) c->curve.push_back(p);
  if (!c->finished) {
    c->iterations = last;
    if (!c->curve.empty()) c->env_steps = c->curve.back().env_steps;
  }
  return Status::Ok();
}

// A running run: preset, method, seed and iterations from config.pbtxt (text format, one
// `key: value` per line).
Status ReadConfig(const std::string& path, ResultCell* c) {
  ASSIGN_OR_RETURN(std::string text, ReadFile(path));
  std::map<std::string, std::string> kv;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string value = line.substr(colon + 1);
    value.erase(0, value.find_first_not_of(' '));
    if (value.size() >= 2 && value.front() == '"' && value.back() == '"') {
      value = value.substr(1, value.size() - 2);
    }
    kv.emplace(line.substr(0, colon), value);
  }
  for (const char* key : {"preset", "method", "seed", "iterations"}) {
    if (kv[key].empty()) return InvalidArgumentError(path + ": no '" + key + "'");
  }
  c->preset = kv["preset"];
  c->method = kv["method"];
  c->seed = std::atoll(kv["seed"].c_str());
  c->planned_iterations = std::atoll(kv["iterations"].c_str());
  return Status::Ok();
}

bool IsRunDirectory(const fs::path& dir) {
  return IsFile(dir / "summary.json") || IsFile(dir / "config.pbtxt");
}

// Two reads of one cell agree when their final numbers do (a run and its archive).
bool SameResult(const ResultCell& a, const ResultCell& b) {
  return a.finished == b.finished && a.iterations == b.iterations && a.env_steps == b.env_steps &&
         a.steps_to_win_mean == b.steps_to_win_mean && a.win_rate == b.win_rate;
}

Status AddCell(ResultCell cell, std::vector<ResultCell>* cells) {
  for (const ResultCell& c : *cells) {
    if (c.set != cell.set) {
      return InvalidArgumentError("cells of two sets cannot be mixed in one table: " + c.source + " (set " + c.set +
                                  ") and " + cell.source + " (set " + cell.set + "); give one set's folder");
    }
  }
  for (const ResultCell& c : *cells) {
    if (c.preset != cell.preset || c.method != cell.method || c.seed != cell.seed) continue;
    if (SameResult(c, cell)) return Status::Ok();
    return InvalidArgumentError(cell.preset + " " + cell.method + " seed " +
                                std::to_string(cell.seed) + " twice with different results: " +
                                c.source + " and " + cell.source);
  }
  cells->push_back(std::move(cell));
  return Status::Ok();
}

Status LoadRoot(const std::string& root, const std::string& run_set, std::vector<ResultCell>* cells) {
  std::error_code ec;
  if (IsFile(root) && fs::path(root).extension() == ".json") {
    ASSIGN_OR_RETURN(ResultCell c, LoadArchivedCell(root));
    return AddCell(std::move(c), cells);
  }
  if (!fs::is_directory(root, ec)) return NotFoundError(root + ": no such directory");
  if (IsRunDirectory(root)) {
    ASSIGN_OR_RETURN(ResultCell c, LoadRunDirectory(root));
    c.set = run_set;
    return AddCell(std::move(c), cells);
  }
  std::vector<fs::path> entries;
  for (const auto& e : fs::directory_iterator(root, ec)) entries.push_back(e.path());
  if (ec) return NotFoundError(root + ": cannot list (" + ec.message() + ")");
  std::sort(entries.begin(), entries.end());
  for (const fs::path& p : entries) {
    StatusOr<ResultCell> c = InvalidArgumentError("");
    if (fs::is_directory(p, ec) && IsRunDirectory(p)) {
      c = LoadRunDirectory(p.string());
      if (c.ok()) c->set = run_set;
    } else if (IsFile(p) && p.extension() == ".json") {
      c = LoadArchivedCell(p.string());
    } else {
      continue;
    }
    if (!c.ok()) return c.status();
    RETURN_IF_ERROR(AddCell(std::move(*c), cells));
  }
  return Status::Ok();
}

template <typename T, typename F>
Json Column(const std::vector<CurvePoint>& curve, F get) {
  Json a = Json::array();
  for (const CurvePoint& p : curve) a.push_back(static_cast<T>(get(p)));
  return a;
}

}  // namespace

StatusOr<ResultCell> LoadRunDirectory(const std::string& dir) {
  ResultCell c;
  c.source = dir;
  const fs::path d(dir);
  if (IsFile(d / "summary.json")) {
    const std::string path = (d / "summary.json").string();
    ASSIGN_OR_RETURN(Json s, ParseJson(path));
    RETURN_IF_ERROR(ReadSummary(s, path, &c));
  } else {
    RETURN_IF_ERROR(ReadConfig((d / "config.pbtxt").string(), &c));
  }
  if (IsFile(d / "config.pbtxt")) {
    ASSIGN_OR_RETURN(c.config_text, ReadFile((d / "config.pbtxt").string()));
  }
  if (IsFile(d / "metrics.csv")) {
    RETURN_IF_ERROR(ReadMetrics((d / "metrics.csv").string(), &c));
  } else if (!c.finished) {
    return NotFoundError((d / "metrics.csv").string() + ": missing (a run without iterations)");
  }
  return c;
}

StatusOr<ResultCell> LoadArchivedCell(const std::string& file) {
  ASSIGN_OR_RETURN(Json j, ParseJson(file));
  if (j.value("format", "") != kArchiveFormat) {
    return InvalidArgumentError(file + ": field 'format' is not \"" + kArchiveFormat +
                                "\" (not an archived results cell)");
  }
  ResultCell c;
  c.source = file;
  auto summary = j.find("summary");
  if (summary == j.end() || !summary->is_object()) {
    return InvalidArgumentError(file + ": field 'summary' missing or not an object");
  }
  RETURN_IF_ERROR(ReadSummary(*summary, file + ": summary", &c));
  RETURN_IF_ERROR(StringField(j, file, "commit", &c.commit));
  c.set = SetOfFolder(fs::path(file).parent_path().filename().string());
  if (auto set = j.find("set"); set != j.end()) {
    if (!set->is_string() || set->get<std::string>().empty()) {
      return InvalidArgumentError(file + ": field 'set' is not a name");
    }
    c.set = set->get<std::string>();
  }
  if (auto config = j.find("config"); config != j.end()) {
    if (!config->is_string()) return InvalidArgumentError(file + ": field 'config' is not a string");
    c.config_text = config->get<std::string>();
  }
  auto curve = j.find("curve");
  if (curve == j.end() || !curve->is_object()) {
    return InvalidArgumentError(file + ": field 'curve' missing or not an object");
  }
  const char* keys[] = {"iteration", "env_steps", "eval_steps_to_win", "eval_win_rate"};
  size_t n = 0;
  for (const char* k : keys) {
    auto a = curve->find(k);
    if (a == curve->end() || !a->is_array()) {
      return InvalidArgumentError(file + ": field 'curve." + k + "' missing or not an array");
    }
    if (k != keys[0] && a->size() != n) {
      return InvalidArgumentError(file + ": field 'curve." + k + "' has " +
                                  std::to_string(a->size()) + " values, 'curve.iteration' " +
                                  std::to_string(n));
    }
    n = a->size();
  }
  const Json& cv = *curve;
  for (size_t i = 0; i < n; ++i) {
    for (const char* k : keys) {
      if (!cv[k][i].is_number()) {
        return InvalidArgumentError(file + ": field 'curve." + k + "[" + std::to_string(i) +
                                    "]' is not a number");
      }
    }
    c.curve.push_back({cv["iteration"][i].get<int64_t>(), cv["env_steps"][i].get<int64_t>(),
                       cv["eval_steps_to_win"][i].get<double>(),
                       cv["eval_win_rate"][i].get<double>()});
  }
  return c;
}

StatusOr<std::vector<ResultCell>> LoadCells(const std::vector<std::string>& roots, const std::string& run_set) {
  std::vector<ResultCell> cells;
  for (const std::string& root : roots) RETURN_IF_ERROR(LoadRoot(root, run_set, &cells));
  std::sort(cells.begin(), cells.end(), [](const ResultCell& a, const ResultCell& b) {
    return std::tuple(PresetRank(a.preset), a.preset, MethodRank(a.method), a.method, a.seed) <
           std::tuple(PresetRank(b.preset), b.preset, MethodRank(b.method), b.method, b.seed);
  });
  return cells;
}

std::string ArchiveJson(const ResultCell& c) {
  // One key per line and each curve column on one line: small, and diffs read per field.
  Json head = Json::object();
  head["format"] = kArchiveFormat;
  head["commit"] = c.commit;
  std::string out = "{\n \"format\": " + head["format"].dump() + ",\n \"set\": " + Json(c.set).dump() +
                    ",\n \"commit\": " + head["commit"].dump() + ",\n \"summary\": " + c.summary.dump() +
                    ",\n \"curve\": {\n";
  const std::pair<const char*, Json> columns[] = {
      {"iteration", Column<int64_t>(c.curve, [](const CurvePoint& p) { return p.iteration; })},
      {"env_steps", Column<int64_t>(c.curve, [](const CurvePoint& p) { return p.env_steps; })},
      {"eval_steps_to_win",
       Column<double>(c.curve, [](const CurvePoint& p) { return p.steps_to_win; })},
      {"eval_win_rate", Column<double>(c.curve, [](const CurvePoint& p) { return p.win_rate; })}};
  for (size_t i = 0; i < 4; ++i) {
    out += "  \"" + std::string(columns[i].first) + "\": " + columns[i].second.dump() +
           (i < 3 ? ",\n" : "\n");
  }
  out += " }";
  if (!c.config_text.empty()) out += ",\n \"config\": " + Json(c.config_text).dump();
  return out + "\n}\n";
}

std::string SetOfFolder(const std::string& folder) {
  if (folder == "readme") return "readme";
  if (folder == "checks") return "check";
  return "table1";
}

Status ArchiveCells(const std::vector<ResultCell>& cells, const std::string& dir,
                    const std::string& commit, std::vector<std::string>* written) {
  RETURN_IF_ERROR(MakeDirs(dir));
  for (ResultCell c : cells) {
    if (!c.finished) continue;
    if (c.commit == "unknown" && !commit.empty()) c.commit = commit;
    const bool from_run = fs::path(c.source).extension() != ".json";
    const std::string dirty = "-dirty";
    if (from_run && c.commit.size() > dirty.size() &&
        c.commit.compare(c.commit.size() - dirty.size(), dirty.size(), dirty) == 0) {
      return FailedPreconditionError(c.source + ": built from a modified tree (commit " + c.commit +
                                     "): archive only runs of a committed build, which a rerun can check out");
    }
    const std::string path = (fs::path(dir) / (c.preset + "_" + c.method + "_s" +
                                               std::to_string(c.seed) + ".json")).string();
    RETURN_IF_ERROR(WriteFileAtomically(path, ArchiveJson(c)));
    written->push_back(path);
  }
  return Status::Ok();
}

}  // namespace mixture::study
