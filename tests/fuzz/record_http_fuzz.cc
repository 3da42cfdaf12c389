// Fuzzes the record server's request handling (`mixture record`, docs/human-demos.md) without a
// socket: ui::HandleRequest (the body's JSON parse, then the route) over a fresh RecordSession per
// input, which writes its demo file to a scratch folder on every finished round. The input is a
// request script (tests/fuzz/http_requests.h); its first line may be "ENV PRESET [comm]" to pick
// the environment (default pp_easy, no comm).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <sstream>
#include <string>

#include "core/env_spec.h"
#include "tests/fuzz/http_requests.h"
#include "ui/http_server.h"
#include "ui/record_session.h"

namespace {

// Serves one RecordSession at "/", as ui::ServePage does.
class App : public mixture::ui::HttpApp {
 public:
  explicit App(mixture::ui::PageSession& s) : s_(s) {}
  std::string Page(const std::string& path) override { return path == "/" ? "index.html" : ""; }
  mixture::ui::Reply Handle(const std::string& method, const std::string& path,
                            const nlohmann::json& body) override {
    return mixture::ui::HandleSession(s_, method, path.empty() ? path : path.substr(1), body);
  }

 private:
  mixture::ui::PageSession& s_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  static const std::string dir = mixture::fuzz::ScratchDir("record");
  const std::string script(reinterpret_cast<const char*>(bytes), size);
  mixture::ui::RecordOptions o;
  std::string preset = "pp_easy";
  if (script.rfind("ENV ", 0) == 0) {
    std::istringstream first(script.substr(4, script.find('\n') - 4));
    std::string comm;
    first >> preset >> comm;
    o.with_comm = comm == "comm";
  }
  auto spec = mixture::core::MakeEnvSpec(preset);
  if (!spec.ok()) return 0;
  o.spec = *spec;
  o.out = dir + "/rec.demo";
  o.episodes = 3;
  std::filesystem::remove(o.out);
  auto session = mixture::ui::RecordSession::Create(std::move(o));
  if (!session.ok()) __builtin_trap();  // a fresh file in a fresh folder must work
  App app(**session);
  for (const auto& r : mixture::fuzz::ParseScript(script)) {
    const mixture::ui::Reply reply = mixture::ui::HandleRequest(app, r.method, r.path, r.body);
    if (reply.status >= 500) __builtin_trap();  // bad input is the client's error, never ours
    (void)mixture::ui::ReplyText(reply.body);
  }
  return 0;
}
