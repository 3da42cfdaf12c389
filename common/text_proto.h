// Loading protobuf text-format config files. Errors name the file, line, column and field.
#pragma once

#include <string>

#include "common/status.h"

namespace google::protobuf {
class Message;
}

namespace mixture {

// Parses the text-format file at `path` into `message` (cleared first). Unknown fields, bad
// values and syntax errors give InvalidArgument "FILE:LINE:COL: <parser message>".
Status LoadTextProto(const std::string& path, google::protobuf::Message* message);

// Same, for text already in memory; `source_name` is used in error messages.
Status ParseTextProto(const std::string& text, const std::string& source_name,
                      google::protobuf::Message* message);

}  // namespace mixture
