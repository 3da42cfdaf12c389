#include "common/text_proto.h"

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/message.h>
#include <google/protobuf/text_format.h>

#include "common/file_util.h"

namespace mixture {
namespace {

// Keeps the first error the parser reports, with its position.
class FirstErrorCollector : public google::protobuf::io::ErrorCollector {
 public:
  FirstErrorCollector(std::string source, const std::string& text)
      : source_(std::move(source)), text_(text) {}
  // Keeps the first error and quotes its line, so that the field is named even when the
  // parser's message only describes the value.
  void AddError(int line, google::protobuf::io::ColumnNumber column,
                const std::string& message) override {
    if (!first_.empty()) return;
    first_ = source_ + ":" + std::to_string(line + 1) + ":" + std::to_string(column + 1) + ": " +
             message;
    const std::string quoted = LineText(line);
    if (!quoted.empty()) first_ += " (in '" + quoted + "')";
  }
  const std::string& first() const { return first_; }

 private:
  std::string LineText(int line) const {
    size_t begin = 0;
    for (int l = 0; l < line && begin != std::string::npos; ++l) {
      begin = text_.find('\n', begin);
      if (begin != std::string::npos) ++begin;
    }
    if (begin == std::string::npos || begin >= text_.size()) return "";
    size_t end = text_.find('\n', begin);
    std::string out = text_.substr(begin, end == std::string::npos ? end : end - begin);
    while (!out.empty() && (out.front() == ' ' || out.front() == '\t')) out.erase(0, 1);
    return out.size() > 120 ? out.substr(0, 120) + "..." : out;
  }

  std::string source_;
  const std::string& text_;
  std::string first_;
};

}  // namespace

Status ParseTextProto(const std::string& text, const std::string& source_name,
                      google::protobuf::Message* message) {
  message->Clear();
  FirstErrorCollector errors(source_name, text);
  google::protobuf::TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(text, message)) {
    return InvalidArgumentError(errors.first().empty() ? source_name + ": cannot parse"
                                                       : errors.first());
  }
  return Status::Ok();
}

Status LoadTextProto(const std::string& path, google::protobuf::Message* message) {
  ASSIGN_OR_RETURN(std::string text, ReadFile(path));
  return ParseTextProto(text, path, message);
}

}  // namespace mixture
