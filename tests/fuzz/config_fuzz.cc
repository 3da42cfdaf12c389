// Fuzzes the text-proto configs (common/text_proto.h) and their validation. The first byte picks
// the config: a training config (proto.TrainConfig, resolved and validated as `train --config`
// does, core/trainer_config.h), a study protocol (proto.StudyProtocol, study/protocol.h's
// ValidateProtocol as `study serve` does), or the demos / env configs (parsed only: their checks
// live in the command); the rest is the file's text.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/text_proto.h"
#include "config.pb.h"
#include "core/trainer_config.h"
#include "study.pb.h"
#include "study/protocol.h"

namespace {

void TrainConfig(const std::string& text) {
  mixture::proto::TrainConfig file;
  if (!mixture::ParseTextProto(text, "fuzz.pbtxt", &file).ok()) return;
  auto config = mixture::core::ResolveTrainerConfig(file, "", "");
  if (config.ok()) (void)mixture::core::ValidateTrainerConfig(*config);
  config = mixture::core::ResolveTrainerConfig(file, "pp_easy", "mixture");
  if (config.ok()) (void)mixture::core::ValidateTrainerConfig(*config);
}

void StudyProtocol(const std::string& text) {
  mixture::proto::StudyProtocol protocol;
  if (!mixture::ParseTextProto(text, "fuzz.pbtxt", &protocol).ok()) return;
  if (!mixture::study::ValidateProtocol(protocol, "fuzz.pbtxt").ok()) return;
  (void)mixture::study::ParticipantOrder(protocol, "p001");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(bytes) + 1, size - 1);
  switch (bytes[0] % 4) {
    case 0: TrainConfig(text); break;
    case 1: StudyProtocol(text); break;
    case 2: {
      mixture::proto::DemoGenConfig c;
      (void)mixture::ParseTextProto(text, "fuzz.pbtxt", &c);
      break;
    }
    default: {
      mixture::proto::EnvConfig c;
      (void)mixture::ParseTextProto(text, "fuzz.pbtxt", &c);
    }
  }
  return 0;
}
