#include "study/codes.h"

#include <sys/stat.h>

#include <cctype>
#include <cstdio>
#include <filesystem>
#include <random>
#include <set>
#include <sstream>

#include "common/file_util.h"

namespace mixture::study {
namespace {

constexpr char kAlphabet[] = "abcdefghjkmnpqrstuvwxyz23456789";  // no i, l, o, 0, 1
constexpr int kCodeLetters = 8;

std::string CodesFile(const std::string& dir) { return dir + "/codes.tsv"; }

std::string NewCode(std::random_device& rd) {
  std::string c;
  const size_t n = sizeof(kAlphabet) - 1;
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  for (int i = 0; i < kCodeLetters; ++i) {
    if (i == kCodeLetters / 2) c += '-';
    c += kAlphabet[pick(rd)];
  }
  return c;
}

std::string SheetText(const std::vector<ParticipantCode>& codes, const std::string& url) {
  std::string s = "Participant codes of this study (keep this sheet; cut one slip per participant)\n\n";
  for (const auto& c : codes) {
    s += "------------------------------------------------------------\n";
    s += "  Participant " + c.id + "    code: " + c.code + "\n";
    s += "  Open " + (url.empty() ? std::string("the study page") : url) + " and enter your code.\n";
  }
  return s + "------------------------------------------------------------\n";
}

}  // namespace

std::string CanonicalCode(const std::string& typed) {
  std::string letters;
  for (char ch : typed) {
    const char c = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (c == ' ' || c == '-' || c == '\t') continue;
    if (std::string(kAlphabet).find(c) == std::string::npos) return "";
    letters += c;
  }
  if (letters.size() != kCodeLetters) return "";
  return letters.substr(0, kCodeLetters / 2) + "-" + letters.substr(kCodeLetters / 2);
}

StatusOr<std::vector<ParticipantCode>> ReadCodes(const std::string& dir) {
  const std::string path = CodesFile(dir);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return NotFoundError(path + ": no participant codes");
  ASSIGN_OR_RETURN(const std::string text, ReadFile(path));
  std::vector<ParticipantCode> codes;
  std::istringstream in(text);
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    const size_t tab = line.find('\t');
    ParticipantCode c;
    if (tab != std::string::npos) c = {line.substr(0, tab), line.substr(tab + 1)};
    if (tab == std::string::npos || c.id.empty() || CanonicalCode(c.code) != c.code) {
      return DataLossError(path + ":" + std::to_string(number) + ": expected \"id<TAB>code\"");
    }
    codes.push_back(c);
  }
  return codes;
}

StatusOr<std::vector<ParticipantCode>> IssueCodes(const std::string& dir, int count, const std::string& url) {
  if (count < 1 || count > kMaxCodesPerCall) {
    return InvalidArgumentError("--count must be in [1, " + std::to_string(kMaxCodesPerCall) + "]");
  }
  RETURN_IF_ERROR(MakeDirs(dir));
  std::vector<ParticipantCode> all;
  auto existing = ReadCodes(dir);
  if (existing.ok()) all = *existing;
  else if (existing.status().code() != StatusCode::kNotFound) return existing.status();
  std::set<std::string> used, ids;
  for (const auto& c : all) used.insert(c.code), ids.insert(c.id);
  std::random_device rd;
  std::vector<ParticipantCode> added;
  for (int k = 1; static_cast<int>(added.size()) < count; ++k) {
    char id[16];
    std::snprintf(id, sizeof(id), "p%03d", k);
    if (ids.count(id) || std::filesystem::exists(dir + "/participants/" + id)) continue;
    std::string code;
    do code = NewCode(rd); while (used.count(code));
    used.insert(code);
    ids.insert(id);
    added.push_back({id, code});
  }
  all.insert(all.end(), added.begin(), added.end());
  std::string tsv;
  for (const auto& c : all) tsv += c.id + "\t" + c.code + "\n";
  const mode_t old = umask(077);  // the codes are the participants' keys
  Status st = WriteFileAtomically(CodesFile(dir), tsv);
  if (st.ok()) st = WriteFileAtomically(dir + "/codes-sheet.txt", SheetText(all, url));
  umask(old);
  RETURN_IF_ERROR(st);
  return added;
}

}  // namespace mixture::study
