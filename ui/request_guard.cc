#include "ui/request_guard.h"

#include <cctype>
#include <random>

namespace mixture::ui {
namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool IsLoopbackBind(const std::string& bind) {
  return bind == "127.0.0.1" || bind == "localhost" || bind == "::1" || bind.rfind("127.", 0) == 0;
}

// An IPv4 literal, or an IPv6 one in brackets: no DNS name, so no rebinding through it.
bool IsIpLiteral(const std::string& h) {
  if (h.size() > 2 && h.front() == '[' && h.back() == ']') {
    return h.find_first_not_of("0123456789abcdefABCDEF:.", 1) == h.size() - 1;
  }
  int dots = 0;
  for (char c : h) {
    if (c == '.') ++dots;
    else if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  return dots == 3;
}

// Whether `host` (the Host header: name[:port]) names this server.
bool HostIsOurs(const GuardOptions& o, const std::string& host_header) {
  const std::string host = Lower(host_header);
  const std::string port = std::to_string(o.port);
  const size_t colon = host.rfind(':');
  if (colon == std::string::npos || host.substr(colon + 1) != port) return false;
  const std::string name = host.substr(0, colon);
  if (name == "localhost" || name == "127.0.0.1" || name == "[::1]") return true;
  if (IsLoopbackBind(o.bind)) return false;
  // Listening on another address: its own literal, or any IP literal for 0.0.0.0 / ::.
  if (name == Lower(o.bind) || name == "[" + Lower(o.bind) + "]") return true;
  return (o.bind == "0.0.0.0" || o.bind == "::") && IsIpLiteral(name);
}

bool CookieHas(const std::string& cookies, const std::string& name, const std::string& value) {
  size_t at = 0;
  while (at < cookies.size()) {
    size_t end = cookies.find(';', at);
    if (end == std::string::npos) end = cookies.size();
    std::string pair = cookies.substr(at, end - at);
    const size_t first = pair.find_first_not_of(' ');
    pair = first == std::string::npos ? "" : pair.substr(first);
    if (pair == name + "=" + value) return true;
    at = end + 1;
  }
  return false;
}

// Constant-time equality (the secret is compared with what a stranger sends).
bool SameSecret(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

GuardVerdict Refuse(std::string reason) { return GuardVerdict{403, std::move(reason), "", ""}; }

}  // namespace

std::string SecretCookieName(int port) { return "mixture_secret_" + std::to_string(port); }

std::string NewSecret() {
  std::random_device rd;
  static const char kHex[] = "0123456789abcdef";
  std::string s;
  for (int i = 0; i < 32; ++i) s += kHex[rd() % 16];
  return s;
}

GuardVerdict CheckRequest(const GuardOptions& o, const GuardRequest& r, bool is_asset) {
  if (r.host.empty()) return Refuse("a request without a Host header");
  if (!HostIsOurs(o, r.host)) {
    return Refuse("Host '" + r.host.substr(0, 80) + "' is not this server's address (open the URL it printed)");
  }
  if (!r.origin.empty()) {
    const std::string ours = std::string(o.tls ? "https://" : "http://") + Lower(r.host);
    if (Lower(r.origin) != ours) {
      return Refuse("a request from another origin (" + r.origin.substr(0, 80) + ") is not served here");
    }
  }
  if (r.method == "POST" && Lower(r.content_type).rfind("application/json", 0) != 0) {
    return Refuse("a POST must have Content-Type: application/json");
  }
  if (o.secret.empty() || is_asset) return {};
  const std::string cookie = SecretCookieName(o.port);
  if (SameSecret(r.header_secret, o.secret) || CookieHas(r.cookie, cookie, o.secret)) return {};
  if (r.method == "GET" && r.has_query_secret && SameSecret(r.query_secret, o.secret)) {
    return GuardVerdict{303, "", cookie + "=" + o.secret + "; Path=/; HttpOnly; SameSite=Strict", r.path};
  }
  return Refuse("this server needs the secret of the URL it printed at launch (…/?secret=…); open that URL");
}

}  // namespace mixture::ui
