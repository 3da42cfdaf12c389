#include "ui/http_server.h"

#include <atomic>
#include <csignal>
#include <cstdio>
#include <memory>
#include <thread>

#include <httplib.h>

#include "common/file_util.h"
#include "common/logging.h"
#include "ui/request_guard.h"

namespace mixture::ui {
namespace {

void SendJson(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_content(ReplyText(body), "application/json");
}

void SendError(httplib::Response& res, int status, const std::string& reason) {
  SendJson(res, status, nlohmann::json{{"error", reason}});
}

// The last path segment, or "" for a path ending in "/".
std::string LastSegment(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

void AddRoutes(httplib::Server& server, HttpApp& app) {
  server.Get(R"(/[A-Za-z0-9_./-]*)", [&app](const httplib::Request& req, httplib::Response& res) {
    const std::string last = LastSegment(req.path);
    std::string asset = last;
    if (last.empty()) {
      asset = app.Page(req.path);
      if (asset.empty()) return SendError(res, 404, "no such page: " + req.path);
    }
    if (const Asset* a = FindAsset(asset)) return res.set_content(a->data, a->size, a->content_type);
    if (last.empty()) return SendError(res, 404, "this build has no page " + asset + " (ui/assets)");
    const Reply r = HandleRequest(app, "GET", req.path, "");
    SendJson(res, r.status, r.body);
  });
  server.Post(R"(/[A-Za-z0-9_./-]*)", [&app](const httplib::Request& req, httplib::Response& res) {
    const Reply r = HandleRequest(app, "POST", req.path, req.body);
    SendJson(res, r.status, r.body);
  });
}

// One session at "/".
class SessionApp : public HttpApp {
 public:
  explicit SessionApp(PageSession& session) : session_(session) {}
  std::string Page(const std::string& path) override { return path == "/" ? "index.html" : ""; }
  Reply Handle(const std::string& method, const std::string& path,
               const nlohmann::json& body) override {
    return HandleSession(session_, method, path.substr(1), body);
  }

 private:
  PageSession& session_;
};

// Host, Origin, Content-Type and the launch secret, before any route (ui/request_guard.h).
void AddGuard(httplib::Server& server, const GuardOptions* guard) {
  server.set_pre_routing_handler([guard](const httplib::Request& req, httplib::Response& res) {
    GuardRequest g;
    g.method = req.method;
    g.path = req.path;
    g.host = req.get_header_value("Host");
    g.origin = req.get_header_value("Origin");
    g.content_type = req.get_header_value("Content-Type");
    g.cookie = req.get_header_value("Cookie");
    g.header_secret = req.get_header_value("X-Mixture-Secret");
    g.has_query_secret = req.has_param("secret");
    g.query_secret = req.get_param_value("secret");
    const std::string last = LastSegment(req.path);
    const bool asset = req.method == "GET" && !last.empty() && FindAsset(last) != nullptr;
    const GuardVerdict v = CheckRequest(*guard, g, asset);
    if (v.status == 0) return httplib::Server::HandlerResponse::Unhandled;
    if (v.status == 303) {
      res.set_header("Set-Cookie", v.set_cookie);
      res.set_redirect(v.location, 303);
    } else {
      SendError(res, v.status, v.reason);
    }
    return httplib::Server::HandlerResponse::Handled;
  });
}

void ConfigureServer(httplib::Server& server, const std::string& frame_ancestors) {
  server.set_payload_max_length(kMaxBodyBytes);
  server.new_task_queue = [] { return new httplib::ThreadPool(kServerThreads); };
  server.set_read_timeout(kReadTimeoutSeconds, 0);
  server.set_write_timeout(kReadTimeoutSeconds, 0);
  server.set_keep_alive_timeout(3);
  server.set_keep_alive_max_count(100);
  server.set_default_headers({{"X-Content-Type-Options", "nosniff"},
                              {"Cache-Control", "no-store"},
                              {"X-Frame-Options", frame_ancestors == "'self'" ? "SAMEORIGIN" : "DENY"},
                              {"Referrer-Policy", "no-referrer"},
                              {"Content-Security-Policy",
                               "default-src 'self'; img-src 'self' data:; style-src 'self'; frame-ancestors " +
                                   frame_ancestors}});
  // Errors without a body of their own (404 of unknown paths, 413, 400 of a bad request line).
  server.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;
    std::string reason = "request refused";
    if (res.status == 404) reason = "no such page: " + req.path;
    if (res.status == 413) {
      reason = "the body is larger than " + std::to_string(kMaxBodyBytes) + " bytes";
    }
    if (res.status == 405) reason = "method not allowed on " + req.path;
    if (res.status == 400) reason = "malformed HTTP request (a POST needs a Content-Length)";
    if (res.status == 303) return;  // the launch secret's redirect: no body
    SendError(res, res.status, reason);
  });
  server.set_exception_handler([](const httplib::Request&, httplib::Response& res,
                                  std::exception_ptr ep) {
    std::string what = "internal error";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = std::string("internal error: ") + e.what();
    } catch (...) {
    }
    LOG_ERROR("ui: {}", what);
    SendError(res, 500, what);
  });
}

}  // namespace

namespace {
std::atomic<bool> g_stop_requested{false};  // set by the SIGINT / SIGTERM handler
extern "C" void OnTerminationSignal(int) { g_stop_requested.store(true); }
}  // namespace

void InstallTerminationHandlers() {
  static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler needs a lock-free flag");
  struct sigaction sa {};
  sa.sa_handler = OnTerminationSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

std::string ReplyText(const nlohmann::json& body) {
  return body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

Reply HandleRequest(HttpApp& app, const std::string& method, const std::string& path,
                    const std::string& body_text) {
  nlohmann::json body = nlohmann::json::object();
  if (method == "POST" && !body_text.empty()) {
    body = nlohmann::json::parse(body_text, nullptr, /*allow_exceptions=*/false);
    if (body.is_discarded()) return Reply::Error(400, "the body is not valid JSON");
    if (!body.is_object()) return Reply::Error(400, "the body must be a JSON object");
  }
  return app.Handle(method, path, body);
}

Reply HandleSession(PageSession& session, const std::string& method, const std::string& rest,
                    const nlohmann::json& body) {
  if (method == "GET" && rest == "api/state") return Reply::Ok(session.State());
  if (method == "POST" && rest.rfind("api/", 0) == 0 && rest.find('/', 4) == std::string::npos) {
    return session.Post(rest.substr(4), body);
  }
  return Reply::Error(404, "no such page: " + rest);
}

Status ServePage(PageSession& session, const ServeOptions& o, const std::function<bool()>& stop) {
  SessionApp app(session);
  return ServeApp(app, o, stop);
}

namespace {

// A plain or a TLS server (both or neither of the certificate and key).
StatusOr<std::unique_ptr<httplib::Server>> MakeServer(const ServeOptions& o) {
  if (o.tls_cert.empty() != o.tls_key.empty()) {
    return InvalidArgumentError("--tls-cert and --tls-key go together");
  }
  if (o.tls_cert.empty()) return std::make_unique<httplib::Server>();
  for (const std::string& f : {o.tls_cert, o.tls_key}) {
    if (!ReadFile(f).ok()) return NotFoundError(f + ": cannot read (--tls-cert / --tls-key)");
  }
  auto server = std::make_unique<httplib::SSLServer>(o.tls_cert.c_str(), o.tls_key.c_str());
  if (!server->is_valid()) {
    return InvalidArgumentError(o.tls_cert + " / " + o.tls_key +
                                ": not a PEM certificate and its private key (deploy/tls-cert.sh makes a pair)");
  }
  return std::unique_ptr<httplib::Server>(std::move(server));
}

}  // namespace

Status ServeApp(HttpApp& app, const ServeOptions& o, const std::function<bool()>& stop) {
  if (o.port < 0 || o.port > 65535) return InvalidArgumentError("--port must be in [0, 65535]");
  ASSIGN_OR_RETURN(std::unique_ptr<httplib::Server> owned, MakeServer(o));
  httplib::Server& server = *owned;
  const bool tls = !o.tls_cert.empty();
  ConfigureServer(server, o.frame_ancestors);
  AddRoutes(server, app);
  GuardOptions guard{o.bind, o.port, o.launch_secret ? NewSecret() : "", tls};
  int port = o.port;
  if (port == 0) {
    port = server.bind_to_any_port(o.bind.c_str());
    if (port < 0) return UnavailableError("cannot bind " + o.bind + " (--bind)");
  } else if (!server.bind_to_port(o.bind.c_str(), port)) {
    return UnavailableError("cannot listen on " + o.bind + ":" + std::to_string(port) +
                            " (--bind / --port: in use or not an address of this host)");
  }
  guard.port = port;
  AddGuard(server, &guard);
  const std::string url = std::string(tls ? "https://" : "http://") + o.bind + ":" + std::to_string(port) + "/" +
                          (guard.secret.empty() ? "" : "?secret=" + guard.secret);
  std::printf("%s: serving %s %s\n", o.banner.c_str(), url.c_str(), o.detail.c_str());
  std::fflush(stdout);
  if (o.on_listening) o.on_listening(url);
  InstallTerminationHandlers();
  std::atomic<bool> done{false};
  Status poll_error;  // written by the poller, read after joining it
  std::thread poller([&] {
    try {
      while (!done && !g_stop_requested && !(stop && stop())) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    } catch (const std::exception& e) {  // the caller's stop check: ends the server, reported
      poll_error = InternalError(o.banner + ": the stop check failed: " + e.what());
    }
    server.stop();
  });
  server.listen_after_bind();
  done = true;
  poller.join();
  return poll_error;
}

}  // namespace mixture::ui
