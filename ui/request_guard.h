// What every request to a page server must show before a route sees it (docs/security.md,
// "Browser servers"): a Host that is the server's own address (a DNS-rebinding page names its
// own domain), an Origin (when the browser sends one) equal to the server's own, a POST body
// declared as application/json (a cross-origin `no-cors` POST can only be text/plain, form or
// multipart), and — for `record` and `watch` — the per-launch secret of the URL the server
// printed, as Jupyter does: `?secret=` on the first page load sets an HttpOnly SameSite=Strict
// cookie (and redirects to the bare path), after which the page's own requests carry it;
// scripts send it as the X-Mixture-Secret header. Refusals are 403 with the reason.
// No socket here: the server (ui/http_server.cc), the tests and the fuzz target call it.
#pragma once

#include <string>

namespace mixture::ui {

struct GuardOptions {
  std::string bind;    // the address the server listens on ("127.0.0.1", "0.0.0.0", ...)
  int port = 0;        // the port it listens on
  std::string secret;  // "" = no launch secret (study serve: participants join with codes)
  bool tls = false;    // https: the Origin's scheme
};

struct GuardRequest {
  std::string method, path;
  std::string host, origin, content_type, cookie;  // headers ("" when absent)
  std::string header_secret;                       // X-Mixture-Secret
  std::string query_secret;                        // ?secret=
  bool has_query_secret = false;
};

struct GuardVerdict {
  int status = 0;              // 0: go on to the routes; 303: redirect; 403: refused
  std::string reason;          // for a 403
  std::string set_cookie;      // for a 303: the Set-Cookie header's value
  std::string location;        // for a 303
};

// The launch secret's cookie name: one per port, as cookies are not told apart by port.
std::string SecretCookieName(int port);

// A fresh secret: 32 hex digits from std::random_device.
std::string NewSecret();

// `is_asset`: a GET of a compiled-in script or style sheet (no secret needed: they hold no data).
GuardVerdict CheckRequest(const GuardOptions& options, const GuardRequest& request, bool is_asset);

}  // namespace mixture::ui
