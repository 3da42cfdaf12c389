// The page's HTTP server (cpp-httplib): GET / and the page's assets (compiled into the binary),
// GET /api/state, POST /api/<verb> with a JSON object body (docs/human-demos.md, "HTTP API").
// Every request is checked before the session sees it: Host, Origin, Content-Type and the launch
// secret (ui/request_guard.h) get 403, bodies over kMaxBodyBytes 413, a body that is not a JSON
// object 400, unknown paths 404, each with {"error": "<one line>"}. Connections are bounded:
// kServerThreads workers, kReadTimeoutSeconds to send a request, keep-alive for a few seconds.
#pragma once

#include <functional>
#include <string>

#include "common/status.h"
#include "ui/page_session.h"

namespace mixture::ui {

inline constexpr size_t kMaxBodyBytes = 4096;
inline constexpr int kServerThreads = 32;
inline constexpr int kReadTimeoutSeconds = 5;

struct ServeOptions {
  std::string bind = "127.0.0.1";
  int port = 8080;       // 0 = any free port
  std::string banner;    // first word of the line that prints the URL, e.g. "record"
  std::string detail;    // printed after the URL, e.g. "pp_easy -> out.demo"
  // Called once the server listens, with its URL (tests, study server).
  std::function<void(const std::string& url)> on_listening;
  // record and watch: a per-launch secret, printed in the URL (?secret=...), that every request
  // but the compiled-in scripts and style sheets must carry (ui/request_guard.h).
  bool launch_secret = false;
  // Who may frame the pages: "'none'" (record, watch) or "'self'" (the study page frames its
  // rounds).
  std::string frame_ancestors = "'none'";
  // HTTPS (cpp-httplib with OpenSSL) with this certificate and key (PEM files; both or
  // neither; deploy/tls-cert.sh makes a pair): for participants at other machines.
  std::string tls_cert, tls_key;
};

// One embedded asset: its bytes and content type; null when `path` is not an asset.
struct Asset {
  const char* data;
  size_t size;
  const char* content_type;
};
const Asset* FindAsset(const std::string& path);

// Makes SIGINT / SIGTERM stop the server (ServeApp returns, the command ends normally) instead of
// killing the process: call it first, before a long set-up (ServeApp installs it too).
void InstallTerminationHandlers();

// A site behind the server. GET of a path whose last segment names an asset ("app.js") serves the
// asset; GET of a path ending in "/" serves the asset Page(path) names (404 when empty); every
// other request goes to Handle with its method ("GET" / "POST"), path and body (a JSON object,
// empty for GET). Implementations are thread-safe.
class HttpApp {
 public:
  virtual ~HttpApp() = default;
  virtual std::string Page(const std::string& path) = 0;
  virtual Reply Handle(const std::string& method, const std::string& path,
                       const nlohmann::json& body) = 0;
};

// What the routes do with a request cpp-httplib has read (size-limited) that is not an asset: a
// non-empty POST body must be a JSON object (400 with its reason otherwise), then app.Handle
// (GET with an empty object). No socket: tests/fuzz calls it directly.
Reply HandleRequest(HttpApp& app, const std::string& method, const std::string& path,
                    const std::string& body_text);

// A reply's body as sent. Never throws: invalid UTF-8 (a request path or field echoed in an error)
// becomes U+FFFD, where nlohmann::json's dump() would throw and turn a 404 into a 500.
std::string ReplyText(const nlohmann::json& body);

// Serves `app` until SIGINT or SIGTERM (or `stop` returns true, polled every 100 ms).
// Prints "<banner>: serving http://ADDR:PORT/ <detail>" on stdout when listening.
Status ServeApp(HttpApp& app, const ServeOptions& options,
                const std::function<bool()>& stop = nullptr);

// Serves one page session at "/" (index.html, GET /api/state, POST /api/<verb>).
Status ServePage(PageSession& session, const ServeOptions& options,
                 const std::function<bool()>& stop = nullptr);

// The PageSession's routes, for sites that mount a session under a prefix: `rest` is the path
// after the prefix ("api/state", "api/action").
Reply HandleSession(PageSession& session, const std::string& method, const std::string& rest,
                    const nlohmann::json& body);

}  // namespace mixture::ui
