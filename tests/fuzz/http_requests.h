// The request scripts the HTTP fuzz targets replay (record_http_fuzz, study_http_fuzz): one request
// per line, "METHOD PATH BODY" (BODY optional, the rest of the line), at most kMaxRequests; a
// mutated script is still a script, so the fuzzer explores sequences of requests.
#pragma once

#include <string>
#include <vector>

namespace mixture::fuzz {

inline constexpr size_t kMaxRequests = 64;

struct Request {
  std::string method, path, body;
};

inline std::vector<Request> ParseScript(const std::string& text) {
  std::vector<Request> out;
  size_t begin = 0;
  while (begin < text.size() && out.size() < kMaxRequests) {
    size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(begin, end - begin);
    begin = end + 1;
    const size_t a = line.find(' ');
    if (a == std::string::npos) continue;
    const size_t b = line.find(' ', a + 1);
    Request r{line.substr(0, a), line.substr(a + 1, b == std::string::npos ? std::string::npos : b - a - 1),
              b == std::string::npos ? "" : line.substr(b + 1)};
    out.push_back(std::move(r));
  }
  return out;
}

// A folder of this process under /dev/shm (or /tmp), for the files a handler writes.
std::string ScratchDir(const std::string& name);

}  // namespace mixture::fuzz
