// StudySite without a browser: the whole protocol through its HTTP handlers, what it stores, the
// refusals, and a resume after the server (or the tab) went away.
#include "study/serve.h"

#include <filesystem>
#include <thread>

#include <gtest/gtest.h>

#include "common/file_util.h"
#include "common/text_proto.h"
#include "envs/demos/demo_io.h"
#include "study/codes.h"
#include "study/participant.h"
#include "study/protocol.h"

namespace mixture::study {
namespace {

using nlohmann::json;

constexpr char kProtocol[] = R"pb(
  name: "test"
  levels { name: "easy" preset: "sfc_easy" max_steps: 6 }
  levels { name: "medium" preset: "sfc_medium" max_steps: 5 }
  conditions { name: "noComm" with_comm: false instructions: "actions only" }
  conditions { name: "withComm" with_comm: true instructions: "actions and messages" }
  practice_rounds: 2
  rounds_per_cell: 1
  order: "counterbalanced"
  seed: 5
  demographics { name: "age" label: "Age" choices: "18-24" choices: "25-34" }
  demographics { name: "note" label: "Anything else" }
)pb";

proto::StudyProtocol Protocol() {
  proto::StudyProtocol p;
  EXPECT_TRUE(ParseTextProto(kProtocol, "test", &p).ok());
  return p;
}

std::string FreshDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("mixture_study_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  return dir.string();
}

class Client {
 public:
  Client(StudySite& site, std::string id, std::string token)
      : site_(site), id_(std::move(id)), token_(std::move(token)) {}
  ui::Reply Post(const std::string& verb, const json& body = json::object()) {
    return site_.Handle("POST", "/api/p/" + id_ + "/" + token_ + "/" + verb, body);
  }
  json Status() {
    ui::Reply r = site_.Handle("GET", "/api/p/" + id_ + "/" + token_ + "/status", json::object());
    EXPECT_EQ(r.status, 200) << r.body.dump();
    return r.body;
  }
  // Plays the current round to its end: every robot stays, robot 0 walks right; with comm every
  // robot sends its index as message.
  void PlayRound() {
    const json s = Status();
    const std::string play = s["play_url"];
    ASSERT_EQ(site_.Handle("POST", play + "api/start", json::object()).status, 200);
    json state = site_.Handle("GET", play + "api/state", json::object()).body;
    const int n = static_cast<int>(state["robots"].size());
    while (state["status"] == "playing") {
      for (int i = 0; i < n; ++i) {
        if (state["with_comm"].get<bool>()) {
          ASSERT_EQ(site_.Handle("POST", play + "api/message", {{"robot", i}, {"message", i}}).status, 200);
        }
        ASSERT_EQ(site_.Handle("POST", play + "api/action", {{"robot", i}, {"action", i == 0 ? 1 : 4}})
                      .status, 200);
      }
      state = site_.Handle("GET", play + "api/state", json::object()).body;
    }
    EXPECT_EQ(state["status"], "round_over");
  }

 private:
  StudySite& site_;
  std::string id_, token_;
};

// Open join (ids): the flow's tests; StudySite.ParticipantsJoinOnlyWithTheirCodes the codes.
std::unique_ptr<StudySite> Site(const std::string& dir) {
  auto site = StudySite::Create(Protocol(), dir, /*open_join=*/true);
  EXPECT_TRUE(site.ok()) << site.status().message();
  return site.ok() ? std::move(*site) : nullptr;
}

json Join(StudySite& site, const json& body, int want = 200) {
  ui::Reply r = site.Handle("POST", "/api/join", body);
  EXPECT_EQ(r.status, want) << r.body.dump();
  return r.body;
}

const json kTlx = {{"mental", 35}, {"physical", 10}, {"temporal", 40}, {"performance", 20},
                   {"effort", 30}, {"frustration", 15}};
const json kSus = {{"answers", {4, 2, 4, 1, 5, 2, 4, 2, 4, 2}}};

TEST(StudySite, AParticipantWalksTheWholeProtocolAndEverythingIsStored) {
  const std::string dir = FreshDir("walk");
  auto site = Site(dir);
  const ui::Reply about = site->Handle("GET", "/api/study", json::object());
  EXPECT_EQ(about.status, 200);
  EXPECT_EQ(about.body["study"], "test");
  const json joined = Join(*site, json::object());
  EXPECT_EQ(joined["id"], "p001");
  Client c(*site, joined["id"], joined["token"]);
  EXPECT_EQ(c.Status()["stage"], "demographics");
  EXPECT_EQ(c.Post("demographics", {{"answers", {{"age", "99"}, {"note", "x"}}}}).status, 400);
  EXPECT_EQ(c.Post("demographics", {{"answers", {{"age", "18-24"}}}}).status, 400);
  EXPECT_EQ(c.Post("demographics", {{"answers", {{"age", "18-24"}, {"note", "a\nb"}}}}).status, 400);
  EXPECT_EQ(c.Post("demographics", {{"answers", {{"age", "18-24"}, {"note", "x"}, {"extra", "y"}}}}).status, 400);
  EXPECT_EQ(c.Post("tlx", kTlx).status, 409);  // out of turn
  ASSERT_EQ(c.Post("demographics", {{"answers", {{"age", "25-34"}, {"note", "hello"}}}}).status, 200);
  const std::vector<StudyCell> order = ParticipantOrder(Protocol(), "p001");
  for (int block = 0; block < 2; ++block) {
    json s = c.Status();
    ASSERT_EQ(s["stage"], "instructions");
    ASSERT_EQ(s["condition"], order[block * 2].condition);
    ASSERT_EQ(c.Post("continue").status, 200);
    ASSERT_EQ(c.Status()["stage"], "practice");
    c.PlayRound();  // one practice round, then go on
    ASSERT_EQ(c.Post("continue").status, 200);
    for (int level = 0; level < 2; ++level) {
      s = c.Status();
      ASSERT_EQ(s["stage"], "round");
      ASSERT_EQ(s["level"], order[block * 2 + level].level);
      c.PlayRound();
    }
    ASSERT_EQ(c.Status()["stage"], "tlx");
    EXPECT_EQ(c.Status()["cells_done"], (block + 1) * 2);
    json bad = kTlx;
    bad["mental"] = 103;
    EXPECT_EQ(c.Post("tlx", bad).status, 400);
    bad["mental"] = 33;
    EXPECT_EQ(c.Post("tlx", bad).status, 400);
    ASSERT_EQ(c.Post("tlx", kTlx).status, 200);
    EXPECT_EQ(c.Post("sus", {{"answers", {4, 2, 4, 1, 6, 2, 4, 2, 4, 2}}}).status, 400);
    EXPECT_EQ(c.Post("sus", {{"answers", {4, 2, 4}}}).status, 400);
    ASSERT_EQ(c.Post("sus", kSus).status, 200);
  }
  EXPECT_EQ(c.Status()["stage"], "done");
  const std::string folder = dir + "/participants/p001";
  auto text = ReadFile(folder + "/participant.json");
  ASSERT_TRUE(text.ok());
  auto p = ParseParticipant(*text, "participant.json");
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_TRUE(p->done);
  ASSERT_EQ(p->demographics.size(), 2u);
  EXPECT_EQ(p->demographics[0].second, "25-34");
  EXPECT_EQ(p->demographics[1].second, "hello");
  ASSERT_EQ(p->rounds.size(), 6u);  // 2 practice + 4 study rounds
  for (const StudyRound& r : p->rounds) {
    auto demo = envs::ReadDemoFile(folder + "/" + r.file);
    ASSERT_TRUE(demo.ok()) << r.file << ": " << demo.status().message();
    EXPECT_EQ(demo->header.participant(), "p001");
    EXPECT_EQ(demo->header.condition(), r.condition);
    EXPECT_EQ(demo->header.with_comm(), r.condition == "withComm");
    EXPECT_EQ(demo->episodes[0].length(), r.steps);
  }
  ASSERT_EQ(p->questionnaires.size(), 2u);
  EXPECT_DOUBLE_EQ(p->questionnaires.at("noComm").tlx_score, 25.0);  // (35+10+40+20+30+15)/6
  EXPECT_DOUBLE_EQ(p->questionnaires.at("withComm").sus_score, 80.0);
}

TEST(StudySite, TokensKeepParticipantsApartAndASecondTabIsRefused) {
  const std::string dir = FreshDir("tokens");
  auto site = Site(dir);
  const json a = Join(*site, {{"id", "alice"}});
  const json b = Join(*site, {{"id", "bob"}});
  Join(*site, {{"id", "alice"}}, 409);  // alice's tab is active
  Join(*site, {{"id", "../etc"}}, 400);
  Join(*site, {{"id", std::string(40, 'x')}}, 400);
  Join(*site, {{"id", 7}}, 400);
  const auto before = ReadFile(dir + "/participants/alice/participant.json");
  Client wrong(*site, "alice", b["token"]);  // bob's token on alice's data
  EXPECT_EQ(wrong.Post("demographics", {{"answers", {{"age", "18-24"}, {"note", "x"}}}}).status, 403);
  EXPECT_EQ(site->Handle("GET", "/api/p/alice/zz/status", json::object()).status, 403);
  EXPECT_EQ(site->Handle("GET", "/api/p/nobody/" + std::string(32, 'a') + "/status", json::object()).status, 404);
  EXPECT_EQ(*ReadFile(dir + "/participants/alice/participant.json"), *before);
  Client alice(*site, "alice", a["token"]);
  EXPECT_EQ(alice.Status()["id"], "alice");
  EXPECT_EQ(site->Handle("GET", "/study/p/alice/" + a["token"].get<std::string>() + "/play/x/api/state",
                         json::object()).status, 404);
}

TEST(StudySite, AClosedTabResumesAtTheSameRound) {
  const std::string dir = FreshDir("resume");
  std::string key;
  {
    auto site = Site(dir);
    const json j = Join(*site, {{"id", "carol"}});
    Client c(*site, "carol", j["token"]);
    ASSERT_EQ(c.Post("demographics", {{"answers", {{"age", "18-24"}, {"note", ""}}}}).status, 200);
    ASSERT_EQ(c.Post("continue").status, 200);
    c.PlayRound();
    ASSERT_EQ(c.Post("continue").status, 200);
    const json s = c.Status();
    key = s["round_key"];
    const std::string play = s["play_url"];
    ASSERT_EQ(site->Handle("POST", play + "api/start", json::object()).status, 200);
    ASSERT_EQ(site->Handle("POST", play + "api/action", {{"robot", 0}, {"action", 1}}).status, 200);
  }  // the server stops mid-round (the tab is gone with it)
  auto site = Site(dir);
  const json j = Join(*site, {{"id", "carol"}});
  Client c(*site, "carol", j["token"]);
  const json s = c.Status();
  EXPECT_EQ(s["stage"], "round");
  EXPECT_EQ(s["round_key"], key);
  EXPECT_EQ(s["practice_played"], 1);
  // Another protocol on the same directory is refused.
  proto::StudyProtocol other = Protocol();
  other.set_rounds_per_cell(2);
  EXPECT_FALSE(StudySite::Create(other, dir, true).ok());
}

// Codes (issue 30 §2): a study without codes is not served (unless open join); a participant
// joins with their code only, rejoins with it after a closed tab, and nobody takes a session over
// by naming an id or creates participants; unknown codes are throttled.
TEST(StudySite, ParticipantsJoinOnlyWithTheirCodes) {
  const std::string dir = FreshDir("codes");
  auto none = StudySite::Create(Protocol(), dir);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("mixture study codes"), std::string::npos) << none.status().message();
  auto issued = IssueCodes(dir, 2, "http://127.0.0.1:8080/");
  ASSERT_TRUE(issued.ok()) << issued.status().message();
  ASSERT_EQ(issued->size(), 2u);
  EXPECT_EQ((*issued)[0].id, "p001");
  EXPECT_EQ((*issued)[1].id, "p002");
  EXPECT_NE((*issued)[0].code, (*issued)[1].code);
  EXPECT_EQ(std::filesystem::status(dir + "/codes.tsv").permissions() & std::filesystem::perms::others_read,
            std::filesystem::perms::none) << "codes.tsv is the participants' keys";
  const std::string sheet = *ReadFile(dir + "/codes-sheet.txt");
  EXPECT_NE(sheet.find((*issued)[1].code), std::string::npos);
  auto site = StudySite::Create(Protocol(), dir);
  ASSERT_TRUE(site.ok()) << site.status().message();
  const ui::Reply about = (*site)->Handle("GET", "/api/study", json::object());
  EXPECT_EQ(about.body["join"], "code");
  Join(**site, {{"id", "p001"}}, 400);          // a bare id is no way in
  Join(**site, json::object(), 400);             // nor is "assign me one"
  Join(**site, {{"code", "zzzz-zzzz"}}, 403);   // an unknown code
  // The code as a person might type it: upper case, a space instead of the dash.
  std::string typed = (*issued)[0].code;
  for (char& ch : typed) ch = ch == '-' ? ' ' : static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  const json a = Join(**site, {{"code", typed}});
  EXPECT_EQ(a["id"], "p001");
  Join(**site, {{"code", (*issued)[0].code}}, 409);  // a second tab while the first is active
  EXPECT_FALSE(std::filesystem::exists(dir + "/participants/p002"));
  // Codes issued while the study is served work at once.
  auto later = IssueCodes(dir, 1, "");
  ASSERT_TRUE(later.ok());
  EXPECT_EQ((*later)[0].id, "p003");
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // the codes file is re-read at most once a second
  EXPECT_EQ(Join(**site, {{"code", (*later)[0].code}})["id"], "p003");
  // Guessing: after kMaxFailedJoinsPerMinute unknown codes (zzzz-zzzz was the first), 429 even
  // for a right one.
  for (size_t i = 1; i < kMaxFailedJoinsPerMinute; ++i) Join(**site, {{"code", "zzzz-zzz" + std::string(1, 'a' + i % 20)}}, 403);
  Join(**site, {{"code", (*issued)[1].code}}, 429);
  EXPECT_FALSE(std::filesystem::exists(dir + "/participants/p002"));
}

TEST(StudyProtocol, ErrorsNameTheField) {
  auto check = [](const std::string& text, const std::string& field) {
    proto::StudyProtocol p;
    ASSERT_TRUE(ParseTextProto(text, "t", &p).ok());
    Status st = ValidateProtocol(p, "p.pbtxt");
    ASSERT_FALSE(st.ok()) << text;
    EXPECT_NE(st.message().find(field), std::string::npos) << st.message();
  };
  const std::string ok_rest = R"(conditions { name: "noComm" } rounds_per_cell: 1 order: "fixed")";
  check(R"(levels { name: "e" preset: "nope" } )" + ok_rest, "levels[0].preset");
  check(R"(levels { name: "a/b" preset: "sfc_easy" } )" + ok_rest, "levels[0].name");
  check(R"(levels { name: "e" preset: "sfc_easy" } conditions { name: "withComm" } rounds_per_cell: 1 order: "fixed")",
        "conditions[0].with_comm");
  check(R"(levels { name: "e" preset: "sfc_easy" } conditions { name: "noComm" } rounds_per_cell: 0 order: "fixed")",
        "rounds_per_cell");
  check(R"(levels { name: "e" preset: "sfc_easy" } conditions { name: "noComm" } rounds_per_cell: 1 order: "random")",
        "order");
  check(R"(levels { name: "e" preset: "sfc_easy" } tick_seconds: -1 )" + ok_rest, "tick_seconds");
  auto paper = LoadProtocol(std::string(MIXTURE_SOURCE_DIR) + "/configs/study_fc.pbtxt");
  EXPECT_TRUE(paper.ok()) << paper.status().message();
}

TEST(StudyProtocol, OrdersAreCounterbalancedAndMapsPairedAcrossConditions) {
  const proto::StudyProtocol p = Protocol();
  int no_comm_first = 0;
  for (int k = 0; k < 200; ++k) {
    const auto order = ParticipantOrder(p, "p" + std::to_string(k));
    ASSERT_EQ(order.size(), 4u);
    EXPECT_EQ(order[0].condition, order[1].condition);  // a condition's levels stay together
    EXPECT_NE(order[1].condition, order[2].condition);
    no_comm_first += order[0].condition == "noComm";
  }
  EXPECT_GT(no_comm_first, 70);
  EXPECT_LT(no_comm_first, 130);
  EXPECT_EQ(RoundSeed(p, "a", "easy", 0, false), RoundSeed(p, "a", "easy", 0, false));
  EXPECT_NE(RoundSeed(p, "a", "easy", 0, false), RoundSeed(p, "b", "easy", 0, false));
  EXPECT_NE(RoundSeed(p, "a", "easy", 0, false), RoundSeed(p, "a", "easy", 0, true));
}

}  // namespace
}  // namespace mixture::study
