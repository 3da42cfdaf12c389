#include <string>

#include "core/env_spec.h"
#include "tools/commands.h"

namespace mixture::tools {

void AddEnvFlags(CLI::App* cmd, EnvFlags* flags, bool required) {
  std::string presets;
  for (const auto& n : core::PresetNames()) presets += (presets.empty() ? "" : " ") + n;
  auto* env = cmd->add_option("--env", flags->preset, "environment preset: " + presets);
  if (required) env->required();
  cmd->add_option("--n-fires", flags->n_fires,
                  "FireCommander initial fires (default: the preset's, 1)");
  cmd->add_option("--max-steps", flags->max_steps, "episode cap (default: the preset's)");
}

}  // namespace mixture::tools
