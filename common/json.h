// JsonObject: builds one flat JSON object for --json outputs (numbers, strings, arrays of
// numbers, nested objects). Keys keep insertion order.
#pragma once

#include <string>
#include <vector>

namespace mixture {

class JsonObject {
 public:
  JsonObject& Add(const std::string& key, double value);
  JsonObject& Add(const std::string& key, long long value);
  JsonObject& Add(const std::string& key, int value) { return Add(key, static_cast<long long>(value)); }
  JsonObject& Add(const std::string& key, const std::string& value);
  JsonObject& Add(const std::string& key, const char* value) { return Add(key, std::string(value)); }
  JsonObject& Add(const std::string& key, bool value);
  JsonObject& Add(const std::string& key, const std::vector<double>& values);
  JsonObject& Add(const std::string& key, const JsonObject& object);
  std::string ToString() const { return "{" + body_ + "}"; }

 private:
  void Key(const std::string& key);
  std::string body_;
};

std::string JsonEscape(const std::string& s);
std::string JsonNumber(double value);

}  // namespace mixture
