// ui::HandleRequest and ui::ReplyText (ui/http_server.h) without a socket: what the routes do with
// a request's body, and replies that echo bytes of the request. The UTF-8 case was found by the
// fuzz targets tests/fuzz/record_http_fuzz.cc and study_http_fuzz.cc (docs/security.md, "Fuzzing").
#include "ui/http_server.h"

#include <unistd.h>

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "core/env_spec.h"
#include "ui/record_session.h"

namespace mixture::ui {
namespace {

class SessionAtRoot : public HttpApp {
 public:
  explicit SessionAtRoot(PageSession& s) : s_(s) {}
  std::string Page(const std::string&) override { return ""; }
  Reply Handle(const std::string& method, const std::string& path,
               const nlohmann::json& body) override {
    return HandleSession(s_, method, path.substr(1), body);
  }

 private:
  PageSession& s_;
};

std::unique_ptr<RecordSession> Session() {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("mixture_http_request_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  RecordOptions o;
  o.spec = *core::MakeEnvSpec("pp_easy");
  o.out = (dir / "rec.demo").string();
  std::filesystem::remove(o.out);
  auto s = RecordSession::Create(std::move(o));
  EXPECT_TRUE(s.ok()) << s.status().message();
  return std::move(*s);
}

TEST(HttpRequest, BodiesThatAreNotOneJsonObjectAre400WithTheReason) {
  auto session = Session();
  SessionAtRoot app(*session);
  Reply r = HandleRequest(app, "POST", "/api/start", "{not json");
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.body["error"], "the body is not valid JSON");
  r = HandleRequest(app, "POST", "/api/start", "[1, 2]");
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.body["error"], "the body must be a JSON object");
  r = HandleRequest(app, "POST", "/api/start", "");
  EXPECT_EQ(r.status, 200) << r.body.dump();
  r = HandleRequest(app, "POST", "/api/action", R"({"robot": 0, "action": 99999999999})");
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.body["error"], "field \"action\" is out of range");
}

// Found by the fuzzers: an error echoing a path with invalid UTF-8 made nlohmann::json's dump()
// throw (type_error 316), so the server answered 500 "internal error" instead of the 404.
TEST(HttpRequest, RepliesEchoingInvalidUtf8SerialiseWithReplacementCharacters) {
  auto session = Session();
  SessionAtRoot app(*session);
  const Reply r = HandleRequest(app, "POST", "/api/j\xf6in", "");
  EXPECT_EQ(r.status, 404);
  std::string text;
  ASSERT_NO_THROW(text = ReplyText(r.body));
  EXPECT_NE(text.find("unknown request /api/j\xef\xbf\xbdin"), std::string::npos) << text;
  EXPECT_EQ(ReplyText(nlohmann::json{{"ok", true}}), R"({"ok":true})");
}

}  // namespace
}  // namespace mixture::ui
