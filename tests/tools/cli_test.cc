// End-to-end checks of the `mixture` binary: --help everywhere, one-line errors with a non-zero
// exit on bad input, JSON outputs with the documented keys, and generate -> inspect -> validate.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace {

struct Result {
  int code;
  std::string out;  // stdout
  std::string err;  // stderr
};

std::string TempDir() {
  auto dir = std::filesystem::temp_directory_path() / ("mixture_cli_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return dir.string();
}

Result RunCli(const std::string& args) {
  const std::string err_path = TempDir() + "/stderr.txt";
  const std::string cmd = std::string(MIXTURE_BIN) + " " + args + " 2>" + err_path;
  Result r;
  FILE* pipe = popen(cmd.c_str(), "r");
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), pipe)) > 0) r.out.append(buf, n);
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(err_path);
  r.err.assign(std::istreambuf_iterator<char>(in), {});
  return r;
}

int Lines(const std::string& s) {
  int lines = 0;
  for (char c : s) lines += c == '\n';
  return lines;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void Spit(const std::string& path, const std::string& data) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << data;
}

// The standard CRC-32 (zlib's), to forge weight files whose checksum is valid.
uint32_t Crc32(const std::string& data) {
  uint32_t crc = 0xffffffffu;
  for (unsigned char c : data) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

// Expects a non-zero exit and one "mixture: " line on stderr that contains every `needle`.
void ExpectOneLineError(const std::string& args, const std::vector<std::string>& needles) {
  Result r = RunCli(args);
  EXPECT_NE(r.code, 0) << args;
  EXPECT_GT(r.code, 0) << args << " (killed by a signal): " << r.err;
  EXPECT_EQ(Lines(r.err), 1) << args << ": " << r.err;
  EXPECT_EQ(r.err.rfind("mixture: ", 0), 0u) << args << ": " << r.err;
  for (const std::string& n : needles) {
    EXPECT_NE(r.err.find(n), std::string::npos) << n << " in " << r.err;
  }
}

TEST(Cli, EverySubcommandHasHelp) {
  for (const char* cmd : {"", "envs", "envs stats", "envs list", "demos", "demos generate",
                          "demos inspect", "demos validate", "bench", "bench envs",
                          "bench learner", "bench gemm", "bench ingest", "bench weights", "train", "eval",
                          "actor", "replay", "learner", "top", "plot", "publish-demos",
                          "demos export", "demos augment", "record", "watch", "study",
                          "study serve", "study report", "study compare", "results"}) {
    Result r = RunCli(std::string(cmd) + " --help");
    EXPECT_EQ(r.code, 0) << cmd;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << cmd;
  }
}

TEST(Cli, BadInputIsOneLineAndNonZero) {
  for (const char* args : {"envs stats --env nowhere", "envs stats --env pp_easy --policy smart",
                           "envs stats --env pp_easy --episodes 0", "demos inspect /no/such/file",
                           "bench envs --env pp_easy --seconds -1", "bench gemm --rows 0", "frobnicate",
                           "envs stats --env pp_easy --n-fires 2", "--log-level loud envs list",
                           "actor --run-id 'bad id' --preset pp_easy --method mixture",
                           "actor --run-id r1 --preset nowhere --method mixture",
                           "replay --run-id r1 --preset pp_easy --method mixture --demos /no/such.demo",
                           "learner --run-id r1 --dir /nonexistent/x/y",
                           "eval --run-id r1", "top --run-id r1 --domain 999 --once",
                           "plot --csv /no/such.csv --out /tmp/x.png",
                           "train --preset pp_easy --method mixture --out /tmp/x --actors 0"}) {
    Result r = RunCli(args);
    EXPECT_NE(r.code, 0) << args;
    EXPECT_EQ(Lines(r.err), 1) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("mixture: ", 0), 0u) << r.err;
  }
}

TEST(Cli, EnvStatsJsonHasTheDocumentedKeys) {
  Result r = RunCli("envs stats --env fc_easy --policy stay --episodes 20 --seed 3 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* key : {"\"env\"", "\"policy\"", "\"episodes\"", "\"mean\"", "\"std\"",
                          "\"median\"", "\"max\"", "\"won_fraction\"", "\"burning_cells\"",
                          "\"t1\"", "\"t80\""}) {
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  }
  Result pp = RunCli("envs stats --env pp_easy --policy random --episodes 20 --json");
  EXPECT_EQ(pp.out.find("burning_cells"), std::string::npos);
}

// Every product of `bench gemm` is given against the core's measured FMA peak (a positive
// measurement, in the JSON), as a share of it; the shape list includes a minibatch step (rows / 8).
TEST(Cli, BenchGemmReadsEachProductAgainstTheFmaPeak) {
  Result r = RunCli("bench gemm --hidden 32 --rows 64 --seconds 0.03 --json");
  if (r.code != 0 && r.err.find("SmallGemm is off") != std::string::npos) GTEST_SKIP() << r.err;
  ASSERT_EQ(r.code, 0) << r.err;
  const size_t at = r.out.find("\"fma_peak_gflops\":");
  ASSERT_NE(at, std::string::npos) << r.out;
  const double peak = std::strtod(r.out.c_str() + at + std::strlen("\"fma_peak_gflops\":"), nullptr);
  EXPECT_GT(peak, 1.0) << r.out;
  int rows = 0;
  for (size_t p = r.out.find("\"blas_of_peak\":"); p != std::string::npos;
       p = r.out.find("\"blas_of_peak\":", p + 1), ++rows) {
    const double share = std::strtod(r.out.c_str() + p + std::strlen("\"blas_of_peak\":"), nullptr);
    EXPECT_GT(share, 0.0) << r.out;
  }
  EXPECT_EQ(rows, 9) << r.out;
  EXPECT_NE(r.out.find("\"GRU rows/8 h W^T m8\""), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"fma_peak_avx512_gflops\":"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"blas_core\": \""), std::string::npos) << r.out;
}

TEST(Cli, GenerateInspectValidate) {
  const std::string file = TempDir() + "/pcp.demo";
  Result g = RunCli("demos generate --env pcp_easy --steps 500 --seed 4 --with-comm --out " + file);
  ASSERT_EQ(g.code, 0) << g.err;
  Result i = RunCli("demos inspect " + file + " --json");
  ASSERT_EQ(i.code, 0) << i.err;
  EXPECT_NE(i.out.find("\"preset\": \"pcp_easy\""), std::string::npos) << i.out;
  EXPECT_NE(i.out.find("\"with_comm\": true"), std::string::npos) << i.out;
  EXPECT_EQ(RunCli("demos validate " + file).code, 0);
  EXPECT_EQ(RunCli("demos validate " + file + " --env pcp_easy").code, 0);
  Result wrong = RunCli("demos validate " + file + " --env pp_easy");
  EXPECT_NE(wrong.code, 0);
  EXPECT_NE(wrong.err.find(file), std::string::npos) << wrong.err;
  // Truncate: validate fails naming the file.
  const auto size = std::filesystem::file_size(file);
  std::filesystem::resize_file(file, size - 7);
  Result cut = RunCli("demos validate " + file);
  EXPECT_NE(cut.code, 0);
  EXPECT_EQ(Lines(cut.err), 1) << cut.err;
  EXPECT_NE(cut.err.find(file), std::string::npos) << cut.err;
}

TEST(Cli, GenerateFromAConfigFileAndReportBadFields) {
  const std::string dir = TempDir();
  std::ofstream(dir + "/gen.pbtxt") << "env { preset: \"fc_easy\" }\nsteps: 300\nseed: 9\n";
  Result ok = RunCli("demos generate --config " + dir + "/gen.pbtxt --out " + dir + "/fc.demo");
  ASSERT_EQ(ok.code, 0) << ok.err;
  EXPECT_NE(RunCli("demos inspect " + dir + "/fc.demo").out.find("fc_easy"), std::string::npos);
  std::ofstream(dir + "/bad.pbtxt") << "env { preset: \"fc_easy\" }\nstep: 300\n";
  Result bad = RunCli("demos generate --config " + dir + "/bad.pbtxt --out " + dir + "/x.demo");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.err.find("bad.pbtxt:2:"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("step"), std::string::npos) << bad.err;
  EXPECT_EQ(Lines(bad.err), 1) << bad.err;
}

// `plot` runs gnuplot without a shell: a title or path with quotes and shell syntax is drawn as
// text, never run.
TEST(Cli, PlotTitlesAreTextNotCommands) {
  const std::string dir = TempDir() + "/plot";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/evals.csv") << "iteration,env_steps,eval_steps_to_win\n0,0,19\n10,4000,15\n";
  const std::string marker = dir + "/pwned";
  const std::string title = "x'; system('touch " + marker + "'); print '$(touch " + marker + ")";
  std::string quoted = "'";  // the test's own shell must pass the title through untouched
  for (char c : title) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  quoted += "'";
  Result r = RunCli("plot --csv " + dir + "/evals.csv --out " + dir + "/curve.png --title " + quoted);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(std::filesystem::exists(marker));
  std::ifstream png(dir + "/curve.png", std::ios::binary);
  std::string head(4, '\0');
  png.read(head.data(), 4);
  EXPECT_EQ(head.substr(1, 3), "PNG");
}

// JSON string literal of `text` (the test's hand-made archive).
std::string JsonString(const std::string& text) {
  std::string out = "\"";
  for (char c : text) {
    if (c == '"' || c == '\\') out += '\\', out += c;
    else if (c == '\n') out += "\\n";
    else out += c;
  }
  return out + "\"";
}

// `mixture results --rerun CELL` (issue 31 §1): an archived cell is rerun from its record alone
// (its resolved config, its command's threads, the demonstrations train generates again) and
// the record is printed beside the rerun: a deterministic run reproduces every number.
TEST(Cli, ResultsRerunReproducesAnArchivedCell) {
  const std::string dir = TempDir() + "/rerun";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  Spit(dir + "/small.pbtxt", "rollout_steps: 256\neval_episodes: 10\nfinal_repeats: 2\ndemo_steps: 300\n");
  const std::string run = dir + "/run";
  Result t = RunCli("train --inprocess --preset pp_easy --method nc_ma_gail --iterations 2 --seed 3 --config " + dir +
                    "/small.pbtxt --out " + run + " --blas-threads 1 --update-threads 1 --quiet");
  ASSERT_EQ(t.code, 0) << t.err;
  // The archive `results --archive` writes (built here: a test's build may be a modified tree,
  // whose cells --archive refuses).
  const std::string cell = dir + "/pp_easy_nc_ma_gail_s3.json";
  const std::string curve = "{\"iteration\": [], \"env_steps\": [], \"eval_steps_to_win\": [], \"eval_win_rate\": []}";
  Spit(cell, "{\"format\": \"mixture-results-cell/1\", \"set\": \"check\", \"commit\": \"abc1234\", \"summary\": " +
                 Slurp(run + "/summary.json") + ", \"curve\": " + curve + ", \"config\": " +
                 JsonString(Slurp(run + "/config.pbtxt")) + "}\n");
  Result r = RunCli("results --rerun " + cell + " --out " + dir + "/again");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("rerunning pp_easy_nc_ma_gail_s3 (2 iterations)"), std::string::npos) << r.err;
  for (const char* field : {"steps_to_win_mean", "steps_to_win_std", "win_rate", "best_eval", "iterations",
                            "env_steps", "demos crc32"}) {
    const size_t at = r.out.find(std::string("\n") + field + " ");
    ASSERT_NE(at, std::string::npos) << field << " in " << r.out;
    const std::string line = r.out.substr(at + 1, r.out.find('\n', at + 1) - at - 1);
    EXPECT_EQ(line.find("(differs)"), std::string::npos) << line;
  }
  EXPECT_EQ(Slurp(run + "/summary.json").substr(0, 60), Slurp(dir + "/again/summary.json").substr(0, 60));

  // Refused, one line each: no --out, an --out that exists, an archive without its config, a
  // config whose demo_file is not the one the cell trained on.
  std::string no_config = Slurp(cell);
  no_config = no_config.substr(0, no_config.find(", \"config\"")) + "}\n";
  Spit(dir + "/old_s3.json", no_config);
  Spit(dir + "/other.demo", "not the demonstrations");
  std::string other = Slurp(cell);
  other.replace(other.find("demo_file: \\\"\\\""), 15, "demo_file: \\\"" + dir + "/other.demo\\\"");
  Spit(dir + "/other_s3.json", other);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"results --rerun " + cell, "--rerun needs --out DIR"},
      {"results --rerun " + cell + " --out " + run, "exists: a rerun starts in a new directory"},
      {"results --rerun " + dir + "/old_s3.json --out " + dir + "/x", "no 'config'"},
      {"results --rerun " + dir + "/other_s3.json --out " + dir + "/y", "other.demo has CRC-32"},
      {"results --rerun " + cell + " --runs " + dir + " --out " + dir + "/z", "exactly one of"},
  };
  for (const auto& [args, reason] : bad) {
    Result b = RunCli(args);
    EXPECT_NE(b.code, 0) << args;
    EXPECT_EQ(Lines(b.err), 1) << args << ": " << b.err;
    EXPECT_NE(b.err.find(reason), std::string::npos) << args << ": " << b.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/x"));
}

TEST(Cli, TrainThenEvalTheBestCheckpoint) {
  const std::string dir = TempDir() + "/train";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/small.pbtxt")
      << "rollout_steps: 256\neval_episodes: 10\nfinal_repeats: 2\ndemo_steps: 300\n";
  const std::string run = dir + "/run";
  Result t = RunCli("train --preset pp_easy --method nc_ma_gail --iterations 2 --config " + dir +
                    "/small.pbtxt --out " + run + " --quiet");
  ASSERT_EQ(t.code, 0) << t.err;
  EXPECT_NE(t.out.find("\"iterations\": 2"), std::string::npos) << t.out;
  for (const char* f : {"config.pbtxt", "metrics.csv", "summary.json", "best/weights.bin",
                        "best/manifest.pbtxt", "state/manifest.pbtxt"}) {
    EXPECT_TRUE(std::filesystem::exists(run + "/" + f)) << f;
  }
  Result e = RunCli("eval --checkpoint " + run + "/best --episodes 10 --repeats 2 --json");
  ASSERT_EQ(e.code, 0) << e.err;
  EXPECT_EQ(Lines(e.out), 1) << e.out;
  for (const char* key : {"preset", "method", "seed", "iterations", "env_steps", "wall_seconds",
                          "steps_to_win_mean", "steps_to_win_std", "win_rate"}) {
    EXPECT_NE(e.out.find(std::string("\"") + key + "\": "), std::string::npos)
        << key << " in " << e.out;
  }
  EXPECT_NE(e.out.find("\"preset\": \"pp_easy\""), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("\"method\": \"nc_ma_gail\""), std::string::npos) << e.out;

  // Bad input: a non-zero exit and exactly one "mixture: " line on stderr.
  std::ofstream(dir + "/bad.pbtxt") << "rollout_steps: 256\nrollout_step: 256\n";
  for (const std::string& args :
       {"train --preset pp_easy --method frobnicate --out " + dir + "/unknown_method --quiet",
        std::string("train --preset pp_easy --method nc_ma_gail --quiet"),
        "eval --checkpoint " + dir + "/no_such_run/best --episodes 10 --repeats 2 --json",
        "train --preset pp_easy --method nc_ma_gail --config " + dir + "/bad.pbtxt --out " + dir +
            "/bad_config --quiet"}) {
    Result r = RunCli(args);
    EXPECT_NE(r.code, 0) << args;
    EXPECT_EQ(Lines(r.err), 1) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("mixture: ", 0), 0u) << args << ": " << r.err;
  }
  Result bad = RunCli("train --preset pp_easy --method nc_ma_gail --config " + dir +
                      "/bad.pbtxt --out " + dir + "/bad_config --quiet");
  EXPECT_NE(bad.err.find("bad.pbtxt:2:"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("rollout_step"), std::string::npos) << bad.err;
  EXPECT_NE(RunCli("train --preset pp_easy --method frobnicate --out " + dir + "/m --quiet")
                .err.find("frobnicate"),
            std::string::npos);
  std::filesystem::remove_all(dir);
}


TEST(Cli, AnUnknownSubcommandIsNamedWithTheList) {
  Result r = RunCli("frobnicate");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(Lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("unknown subcommand 'frobnicate'"), std::string::npos) << r.err;
  for (const char* sub : {"envs", "demos", "train", "eval", "learner", "watch", "study"}) {
    EXPECT_NE(r.err.find(sub), std::string::npos) << sub << " in " << r.err;
  }
  EXPECT_NE(RunCli("--log-level warn frobnicate").err.find("unknown subcommand 'frobnicate'"),
            std::string::npos);
  // `mixture frobnicate --help` printed the main help and exited 0 (issue 33 §7).
  Result help = RunCli("frobnicate --help");
  EXPECT_EQ(help.code, 2);
  EXPECT_NE(help.err.find("unknown subcommand 'frobnicate'"), std::string::npos) << help.err;
  EXPECT_EQ(RunCli("--help").code, 0);
}

TEST(Cli, ResumeRefusesAMissingRunDirectory) {
  const std::string missing = TempDir() + "/no_such_run";
  std::filesystem::remove_all(missing);
  for (const std::string& args :
       {"train --resume " + missing + " --inprocess --quiet",
        "train --resume " + missing + " --quiet", "learner --run-id r1 --dir " + missing + " --resume"}) {
    ExpectOneLineError(args, {missing + ": no such run directory"});
    EXPECT_FALSE(std::filesystem::exists(missing)) << args;
  }
}

// Damaged files in a finished run: each refused with one line naming the file (and the line or
// field), never an abort.
TEST(Cli, ResumeAndEvalRefuseDamagedRunFiles) {
  const std::string dir = TempDir() + "/damaged";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/small.pbtxt")
      << "rollout_steps: 256\neval_episodes: 10\nfinal_repeats: 2\ndemo_steps: 300\n";
  const std::string run = dir + "/run";
  Result t = RunCli("train --preset pp_easy --method nc_ma_gail --iterations 2 --inprocess " +
                    ("--config " + dir + "/small.pbtxt --out " + run + " --quiet"));
  ASSERT_EQ(t.code, 0) << t.err;
  const std::string original = dir + "/original";
  std::filesystem::copy(run, original, std::filesystem::copy_options::recursive);
  auto restore = [&] {
    std::filesystem::remove_all(run);
    std::filesystem::copy(original, run, std::filesystem::copy_options::recursive);
  };

  // metrics.csv: a row whose iteration is not a number.
  const std::string csv = Slurp(run + "/metrics.csv");
  Spit(run + "/metrics.csv", csv + "garbage,1,2\n");
  ExpectOneLineError("train --resume " + run + " --inprocess --quiet",
                     {run + "/metrics.csv:" + std::to_string(Lines(csv) + 1) + ":", "garbage"});
  restore();

  // A manifest whose config does not validate: eval, and resume.
  for (const char* sub : {"best", "state"}) {
    std::string manifest = Slurp(run + "/" + sub + "/manifest.pbtxt");
    const size_t at = manifest.find("hidden: ");
    ASSERT_NE(at, std::string::npos) << manifest;
    manifest.replace(at, manifest.find('\n', at) - at, "hidden: 0");
    Spit(run + "/" + sub + "/manifest.pbtxt", manifest);
  }
  ExpectOneLineError("eval --checkpoint " + run + "/best --episodes 2 --repeats 1",
                     {run + "/best/manifest.pbtxt", "hidden"});
  ExpectOneLineError("train --resume " + run + " --inprocess --quiet",
                     {run + "/state/manifest.pbtxt", "hidden"});
  restore();

  // Weights: a NaN with a valid CRC; a count that overflows the size check (CRC valid).
  std::string w = Slurp(run + "/best/weights.bin");
  ASSERT_GT(w.size(), 32u);
  auto forge = [&](std::string data) {
    data.resize(data.size() - 4);
    const uint32_t crc = Crc32(data);
    data.append(reinterpret_cast<const char*>(&crc), 4);
    Spit(run + "/best/weights.bin", data);
  };
  std::string nan = w;
  const uint32_t nan_bits = 0x7fc00000u;
  std::memcpy(nan.data() + 24, &nan_bits, 4);
  forge(nan);
  ExpectOneLineError("eval --checkpoint " + run + "/best --episodes 2 --repeats 1",
                     {run + "/best/weights.bin", "not finite"});
  std::string huge = w;
  uint64_t count = 0;
  std::memcpy(&count, huge.data() + 16, 8);
  count += uint64_t{1} << 62;  // 4 * count wraps to the same byte size
  std::memcpy(huge.data() + 16, &count, 8);
  forge(huge);
  ExpectOneLineError("eval --checkpoint " + run + "/best --episodes 2 --repeats 1",
                     {run + "/best/weights.bin"});
  std::filesystem::remove_all(dir);
}

// `train --prepare` refuses what the started roles (or an in-process run) would refuse: a
// missing or corrupt demo_file, a directory as --config, role flags out of range, --inprocess.
// Nothing is written for a refused run (issue 15 §3).
TEST(Cli, PrepareChecksWhatTrainingChecks) {
  const std::string dir = TempDir() + "/prepare";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  Spit(dir + "/missing.pbtxt", "demo_file: \"" + dir + "/no_such.demo\"\n");
  Spit(dir + "/corrupt.demo", "MXDEMO\r\n\x01\x00\x00\x00garbage");
  Spit(dir + "/corrupt.pbtxt", "demo_file: \"" + dir + "/corrupt.demo\"\n");
  const std::string base = "train --preset pp_easy --method mixture --quiet --out " + dir + "/run";
  for (const char* mode : {" --prepare", " --inprocess"}) {
    ExpectOneLineError(base + mode + " --config " + dir + "/missing.pbtxt", {dir + "/no_such.demo"});
    ExpectOneLineError(base + mode + " --config " + dir + "/corrupt.pbtxt", {dir + "/corrupt.demo"});
    ExpectOneLineError(base + mode + " --config " + dir, {dir + ": is a directory"});
    ExpectOneLineError(base + mode + " --update-threads 65", {"--update-threads"});
    ExpectOneLineError(base + mode + " --threads 0", {"--threads"});
  }
  ExpectOneLineError(base + " --prepare --actors 100000", {"--actors"});
  ExpectOneLineError(base + " --prepare --envs-per-actor 100000", {"--envs-per-actor"});
  ExpectOneLineError(base + " --prepare --eval-repeats 100000", {"--eval-repeats"});
  ExpectOneLineError(base + " --prepare --inprocess", {"--prepare"});
  EXPECT_FALSE(std::filesystem::exists(dir + "/run/run_id"));
  std::filesystem::remove_all(dir);
}

// --secure DIR on every command that joins a run (docs/security.md): a directory without the
// command's role identity, certificates of another run or domain, or a key readable by others
// are refused with one line naming the file, before any DDS participant exists.
TEST(Cli, SecureRefusesMissingOrMismatchingCertificates) {
  const std::string dir = TempDir() + "/secure";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir + "/certs");
  const std::string certs = dir + "/certs";
  Spit(certs + "/ca.pem", "x");
  Spit(certs + "/governance.p7s", "x");
  Spit(certs + "/run.txt", "run_id r9\npartition mixture.r9\ndomain 141\n");
  Spit(dir + "/config.pbtxt", "preset: \"pp_easy\"\nmethod: \"mixture\"\n");
  const std::string run = " --run-id r9 --domain 141 --secure " + certs;
  const std::string roles = " --preset pp_easy --method mixture" + run;
  const std::vector<std::pair<std::string, std::string>> commands = {
      {"learner --dir " + dir + roles, "learner"},
      {"actor" + roles, "actor"},
      {"replay" + roles, "replay"},
      {"eval --dir " + dir + run, "eval"},
      {"top --once" + run, "observer"},
      {"publish-demos --file " + dir + "/none.demo" + run, "demos"},
      {"record --env pp_easy --out " + dir + "/rec.demo" + run, "demos"},
      {"watch --config " + dir + "/config.pbtxt" + run, "watch"},
      {"bench ingest --domain 141 --secure " + certs, "all"},
      {"bench weights --domain 141 --secure " + certs, "all"}};
  for (const auto& [args, role] : commands) {
    ExpectOneLineError(args, {"--secure", certs + "/" + role + ".pem", "missing"});
  }
  ExpectOneLineError("top --once --run-id r9 --secure " + dir + "/none", {dir + "/none", "no such security directory"});
  for (const char* role : {"observer", "all"}) {
    for (const std::string suffix : {".pem", ".key", ".xml"}) Spit(certs + "/" + role + suffix, "x");
    Spit(certs + "/permissions-" + role + ".p7s", "x");
    std::filesystem::permissions(certs + "/" + role + ".key", std::filesystem::perms::owner_read |
                                                                  std::filesystem::perms::owner_write);
  }
  ExpectOneLineError("top --once --run-id r8 --domain 141 --secure " + certs, {certs + "/run.txt", "mixture.r8"});
  ExpectOneLineError("top --once --run-id r9 --domain 142 --secure " + certs, {certs + "/run.txt", "domain 141"});
  ExpectOneLineError("bench weights --domain 141 --secure " + certs, {certs + "/run.txt", "without --run-id"});
  std::filesystem::permissions(certs + "/observer.key", std::filesystem::perms::group_read,
                               std::filesystem::perm_options::add);
  ExpectOneLineError("top --once" + run, {certs + "/observer.key", "chmod 600"});
  ExpectOneLineError("eval --secure " + certs, {"--run-id"});
  ExpectOneLineError("watch --checkpoint " + dir + " --secure " + certs, {"--secure", "--run-id"});
  ExpectOneLineError("record --env pp_easy --out " + dir + "/rec.demo --secure " + certs, {"--secure", "--run-id"});
  std::filesystem::remove_all(dir);
}

}  // namespace
