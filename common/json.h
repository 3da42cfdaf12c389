// JsonObject: builds one JSON object for --json outputs and summary files (numbers, strings,
// booleans, arrays of numbers, nested objects) on nlohmann::ordered_json, which escapes every
// key and string and formats every number; keys keep insertion order and are unique (adding a
// key again replaces its value). ToString writes one line, `{"key": value, ...}`.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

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
  std::string ToString() const;
  const nlohmann::ordered_json& json() const { return json_; }

 private:
  nlohmann::ordered_json json_ = nlohmann::ordered_json::object();
};

// A JSON string literal of `s` (quoted, escaped).
std::string JsonEscape(const std::string& s);

}  // namespace mixture
