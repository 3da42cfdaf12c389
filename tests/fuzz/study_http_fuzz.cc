// Fuzzes the study server's request handling (`mixture study serve`, docs/user-study.md) without
// a socket: ui::HandleRequest over a fresh StudySite per input (configs/study_test.pbtxt's
// protocol, the study folder in a scratch folder, emptied first). The input is a request script
// (tests/fuzz/http_requests.h); "$ID" and "$TOKEN" in a path are replaced by the id and token of
// the last successful join and "$KEY" by the last round_key a status named, so that scripts
// reach the participant's pages and their rounds.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "common/text_proto.h"
#include "study/serve.h"
#include "tests/fuzz/http_requests.h"
#include "ui/http_server.h"

namespace {

void ReplaceAll(std::string* s, const std::string& what, const std::string& with) {
  for (size_t p = s->find(what); p != std::string::npos; p = s->find(what, p + with.size())) {
    s->replace(p, what.size(), with);
  }
}

const mixture::proto::StudyProtocol& Protocol() {
  static const auto* p = [] {
    auto* out = new mixture::proto::StudyProtocol;
    if (!mixture::LoadTextProto(MIXTURE_SOURCE_DIR "/configs/study_test.pbtxt", out).ok()) {
      __builtin_trap();
    }
    return out;
  }();
  return *p;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  static const std::string dir = mixture::fuzz::ScratchDir("study") + "/study";
  std::filesystem::remove_all(dir);
  auto site = mixture::study::StudySite::Create(Protocol(), dir, /*open_join=*/true);
  if (!site.ok()) __builtin_trap();
  std::string id = "p001", token = "0", key = "k";
  const std::string script(reinterpret_cast<const char*>(bytes), size);
  for (auto r : mixture::fuzz::ParseScript(script)) {
    ReplaceAll(&r.path, "$ID", id);
    ReplaceAll(&r.path, "$TOKEN", token);
    ReplaceAll(&r.path, "$KEY", key);
    const mixture::ui::Reply reply = mixture::ui::HandleRequest(**site, r.method, r.path, r.body);
    if (reply.status >= 500) __builtin_trap();  // bad input is the client's error, never ours
    if (reply.status == 200 && reply.body.contains("token") && reply.body["token"].is_string()) {
      id = reply.body.value("id", id);
      token = reply.body["token"].get<std::string>();
    }
    if (reply.body.contains("round_key") && reply.body["round_key"].is_string()) {
      key = reply.body["round_key"].get<std::string>();
    }
    (void)mixture::ui::ReplyText(reply.body);
  }
  return 0;
}
