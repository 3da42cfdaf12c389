// The rules of the tree (docs/architecture.md): every room includes only the rooms below it,
// LibTorch and DDS headers stay in the rooms that may use them, no file over 500 lines, no
// function over 60 lines except a role's main loop that lists its steps ("Steps:" in the comment
// above it). The link rules (replay without LibTorch, envs without LibTorch or DDS) are checked
// by CMake when the build is configured (cmake/architecture.cmake). Comments name only files
// that exist.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <string>
#include <vector>

namespace mixture {
namespace {

namespace fs = std::filesystem;

const std::string kSource = MIXTURE_SOURCE_DIR;

// Room -> the rooms its files may include (itself included). Longest prefix names the room.
const std::map<std::string, std::set<std::string>>& Allowed() {
  static const auto* rules = [] {
    const std::set<std::string> envs = {"core", "common", "envs", "envs/heuristics", "envs/demos"};
    auto with = [](std::set<std::string> base, std::initializer_list<std::string> more) {
      base.insert(more.begin(), more.end());
      return base;
    };
    auto* r = new std::map<std::string, std::set<std::string>>;
    (*r)["common"] = {"common"};
    (*r)["core"] = {"common", "core"};
    (*r)["envs"] = {"common", "core", "envs"};
    (*r)["envs/heuristics"] = {"common", "core", "envs", "envs/heuristics"};
    (*r)["envs/demos"] = envs;
    (*r)["common/dds"] = with(envs, {"common/dds", "idl"});
    (*r)["kernels"] = {"common", "kernels"};
    (*r)["model"] = {"common", "core", "kernels", "model"};
    (*r)["actor"] = with(envs, {"common/dds", "idl", "kernels", "model", "actor"});
    (*r)["replay"] = with(envs, {"common/dds", "idl", "replay"});
    (*r)["learner"] = with(envs, {"common/dds", "idl", "kernels", "model", "learner"});
    (*r)["run"] = with((*r)["learner"], {"actor", "replay", "run"});
    (*r)["ui"] = with(envs, {"common/dds", "idl", "kernels", "model", "actor", "ui"});
    (*r)["study"] = with((*r)["ui"], {"study"});
    return r;
  }();
  return *rules;
}

// Rooms whose files may include LibTorch / Cyclone DDS headers.
const std::set<std::string> kTorchRooms = {"model", "actor", "learner", "run", "tools"};
const std::set<std::string> kDdsRooms = {"common/dds", "actor", "replay", "learner", "run", "ui", "tools"};

std::string RoomOf(const std::string& rel) {
  std::string best;
  for (const auto& [room, deps] : Allowed()) {
    if (rel.rfind(room + "/", 0) == 0 && room.size() > best.size()) best = room;
  }
  if (best.empty() && rel.rfind("tools/", 0) == 0) best = "tools";
  return best;
}

std::vector<std::string> SourceFiles(bool with_tests) {
  std::vector<std::string> out;
  for (const char* top : {"common", "core", "envs", "kernels", "model", "actor", "replay", "learner",
                          "run", "ui", "study", "tools", "tests"}) {
    if (!with_tests && std::string(top) == "tests") continue;
    for (const auto& e : fs::recursive_directory_iterator(kSource + "/" + top)) {
      const std::string ext = e.path().extension();
      if (e.is_regular_file() && (ext == ".cc" || ext == ".h" || ext == ".c")) {
        out.push_back(fs::relative(e.path(), kSource).string());
      }
    }
  }
  return out;
}

std::vector<std::string> Lines(const std::string& rel) {
  std::ifstream in(kSource + "/" + rel);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(Architecture, EveryRoomIncludesOnlyTheRoomsBelowIt) {
  const std::regex project_include(R"re(^#include "([a-z_/]+)/[a-z_0-9]+\.h")re");
  const std::regex torch_include(R"re(^#include <(torch|ATen|c10)/)re");
  const std::regex dds_include(R"re(^#include <dds/|^#include "idl/)re");
  int checked = 0;
  for (const std::string& rel : SourceFiles(false)) {
    const std::string room = RoomOf(rel);
    ASSERT_FALSE(room.empty()) << rel << " is in no room";
    const std::vector<std::string> lines = Lines(rel);
    for (size_t k = 0; k < lines.size(); ++k) {
      const std::string where = rel + ":" + std::to_string(k + 1) + ": " + lines[k];
      std::smatch m;
      if (room != "tools" && std::regex_search(lines[k], m, project_include)) {
        std::string target = m[1];
        // "envs/heuristics/kmeans.h" -> room envs/heuristics; "common/dds/dds.h" -> common/dds.
        const std::set<std::string>& allowed = Allowed().at(room);
        EXPECT_TRUE(allowed.count(target) > 0) << where << " (" << room << " may not include " << target << ")";
        ++checked;
      }
      if (std::regex_search(lines[k], torch_include)) {
        EXPECT_TRUE(kTorchRooms.count(room) > 0) << where << " (no LibTorch in " << room << ")";
      }
      if (std::regex_search(lines[k], dds_include)) {
        EXPECT_TRUE(kDdsRooms.count(room) > 0) << where << " (no DDS in " << room << ")";
      }
    }
  }
  EXPECT_GT(checked, 300) << "the include scan found too few project includes: is MIXTURE_SOURCE_DIR right?";
}

TEST(Architecture, NoFileOverFiveHundredLines) {
  for (const std::string& rel : SourceFiles(true)) {
    EXPECT_LE(Lines(rel).size(), 500u) << rel;
  }
}

// A function definition at namespace scope starts in column 0 (our style) and ends at the
// next "}" in column 0.
TEST(Architecture, NoFunctionOverSixtyLinesExceptMainLoopsThatListTheirSteps) {
  const std::regex start(R"re(^[A-Za-z_][A-Za-z_0-9:<>,*& ]* [*&]?[A-Za-z_][A-Za-z_0-9:~]*\()re");
  const std::regex not_function(R"re(^(namespace|using|struct|class|enum|template|typedef|static_assert|TEST|return)\b)re");
  int functions = 0;
  for (const std::string& rel : SourceFiles(false)) {
    if (fs::path(rel).extension() != ".cc") continue;
    const std::vector<std::string> lines = Lines(rel);
    for (size_t k = 0; k < lines.size(); ++k) {
      if (!std::regex_search(lines[k], start) || std::regex_search(lines[k], not_function)) continue;
      size_t open = k;  // the signature may span lines; it ends with "{" (a definition) or ";"
      while (open < lines.size() && lines[open].find('{') == std::string::npos &&
             lines[open].find(';') == std::string::npos) {
        ++open;
      }
      if (open == lines.size() || lines[open].find('{') == std::string::npos) continue;
      size_t end = open;
      while (end < lines.size() && lines[end].rfind("}", 0) != 0) ++end;
      if (end == lines.size()) continue;
      ++functions;
      const size_t length = end - k + 1;
      bool lists_steps = false;
      for (size_t c = k; c > 0 && lines[c - 1].rfind("//", 0) == 0; --c) {
        lists_steps = lists_steps || lines[c - 1].find("Steps:") != std::string::npos;
      }
      if (!lists_steps) EXPECT_LE(length, 60u) << rel << ":" << k + 1 << ": " << lines[k];
      k = end;
    }
  }
  EXPECT_GT(functions, 500) << "the function scan found too few definitions";
}

// A comment that points the reader to a file of the tree (`see learner/fused_ppo.h`) names a
// file that exists: moved files left 8 such pointers behind once (issue 33).
TEST(Architecture, CommentsNameOnlyFilesThatExist) {
  const std::regex path(
      R"re((?:^|[^A-Za-z0-9_./-])((?:common|core|envs|kernels|model|actor|replay|learner|run|ui|study|tools|tests|)re"
      R"re(deploy|docs|configs|idl|cmake)/[A-Za-z0-9_./-]*\.(?:h|cc|md|sh|mjs|js|proto|pbtxt|html|css|c|idl))(?![A-Za-z0-9_]))re");
  int named = 0;
  for (const std::string& rel : SourceFiles(true)) {
    const std::vector<std::string> lines = Lines(rel);
    for (size_t k = 0; k < lines.size(); ++k) {
      const size_t comment = lines[k].find("//");
      if (comment == std::string::npos || lines[k].rfind("#include", 0) == 0) continue;
      const std::string text = lines[k].substr(comment);
      for (std::sregex_iterator m(text.begin(), text.end(), path), end; m != end; ++m) {
        std::string file = (*m)[1];
        while (!file.empty() && file.back() == '.') file.pop_back();
        ++named;
        EXPECT_TRUE(fs::exists(kSource + "/" + file)) << rel << ":" << k + 1 << " names " << file;
      }
    }
  }
  EXPECT_GT(named, 100) << "the comment scan found too few file names";
}

}  // namespace
}  // namespace mixture
