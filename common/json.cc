#include "common/json.h"

#include <cmath>

namespace mixture {
namespace {

// Non-finite numbers are written as null (JSON has no NaN or infinity).
nlohmann::ordered_json Number(double value) {
  return std::isfinite(value) ? nlohmann::ordered_json(value) : nlohmann::ordered_json(nullptr);
}

// The library writes every key, string and number; only the layout is ours: one line, a space
// after every ':' and ',' (as the files and outputs have always been).
std::string Format(const nlohmann::ordered_json& j) {
  if (j.is_object()) {
    std::string out = "{";
    for (auto it = j.begin(); it != j.end(); ++it) {
      out += (it == j.begin() ? "" : ", ") + nlohmann::ordered_json(it.key()).dump() + ": " + Format(it.value());
    }
    return out + "}";
  }
  if (j.is_array()) {
    std::string out = "[";
    for (size_t i = 0; i < j.size(); ++i) out += (i ? ", " : "") + Format(j[i]);
    return out + "]";
  }
  return j.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}


}  // namespace

std::string JsonEscape(const std::string& s) { return nlohmann::ordered_json(s).dump(); }

JsonObject& JsonObject::Add(const std::string& key, double value) {
  json_[key] = Number(value);
  return *this;
}

JsonObject& JsonObject::Add(const std::string& key, long long value) {
  json_[key] = value;
  return *this;
}

JsonObject& JsonObject::Add(const std::string& key, const std::string& value) {
  json_[key] = value;
  return *this;
}

JsonObject& JsonObject::Add(const std::string& key, bool value) {
  json_[key] = value;
  return *this;
}

JsonObject& JsonObject::Add(const std::string& key, const std::vector<double>& values) {
  nlohmann::ordered_json array = nlohmann::ordered_json::array();
  for (double v : values) array.push_back(Number(v));
  json_[key] = std::move(array);
  return *this;
}

JsonObject& JsonObject::Add(const std::string& key, const JsonObject& object) {
  json_[key] = object.json_;
  return *this;
}

std::string JsonObject::ToString() const { return Format(json_); }

}  // namespace mixture
