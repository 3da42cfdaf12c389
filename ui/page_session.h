// PageSession: what the HTTP server (ui/http_server.h) serves. One game or viewing session
// behind the page's JSON API (docs/human-demos.md, "HTTP API"): the server parses and size-
// checks the request, the session validates its fields and answers. Implementations are
// thread-safe (the server calls them from several threads; a tick thread may run inside).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace mixture::ui {

// One answer: an HTTP status and a JSON body. Errors carry {"error": "<one line>"}.
struct Reply {
  int status = 200;
  nlohmann::json body;

  static Reply Ok(nlohmann::json body) { return Reply{200, std::move(body)}; }
  static Reply Error(int status, const std::string& reason) {
    return Reply{status, nlohmann::json{{"error", reason}}};
  }
};

class PageSession {
 public:
  virtual ~PageSession() = default;
  // GET /api/state: the whole state the page draws (see docs/human-demos.md).
  virtual nlohmann::json State() = 0;
  // POST /api/<verb> with a parsed JSON object body. Unknown verbs: 404.
  virtual Reply Post(const std::string& verb, const nlohmann::json& body) = 0;
  // "record" or "watch" (the page's mode).
  virtual std::string Mode() const = 0;
};

}  // namespace mixture::ui
