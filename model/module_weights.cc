#include "model/module_weights.h"

#include <torch/torch.h>

#include <cstring>
#include <sstream>

#include "common/logging.h"

namespace mixture::model {
namespace {

// Parameters then buffers, in registration order.
std::vector<std::pair<std::string, torch::Tensor>> NamedTensors(const torch::nn::Module& m) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& p : m.named_parameters(/*recurse=*/true))
    out.emplace_back("p:" + p.key(), p.value());
  for (const auto& b : m.named_buffers(/*recurse=*/true))
    out.emplace_back("b:" + b.key(), b.value());
  return out;
}

std::string Describe(const core::TensorLayout& t) {
  std::ostringstream s;
  s << "'" << t.name << "' [";
  for (size_t k = 0; k < t.shape.size(); ++k) s << (k ? ", " : "") << t.shape[k];
  s << "]";
  return s.str();
}

std::string Hex(uint64_t v) {
  std::ostringstream s;
  s << "0x" << std::hex << v;
  return s.str();
}

// Names the first difference between a sender's layout and the module's.
std::string LayoutDifference(const std::vector<core::TensorLayout>& sent,
                             const std::vector<core::TensorLayout>& mine) {
  for (size_t k = 0; k < sent.size() && k < mine.size(); ++k) {
    if (!(sent[k] == mine[k])) {
      return "tensor " + std::to_string(k) + " is " + Describe(sent[k]) + " in the weights but " +
             Describe(mine[k]) + " in the module";
    }
  }
  return "the weights have " + std::to_string(sent.size()) + " tensors, the module " +
         std::to_string(mine.size());
}

}  // namespace

std::vector<core::TensorLayout> ModuleLayout(const torch::nn::Module& module) {
  std::vector<core::TensorLayout> layout;
  for (const auto& [name, t] : NamedTensors(module)) layout.push_back({name, t.sizes().vec()});
  return layout;
}

core::FlatWeights FlattenModule(const torch::nn::Module& module) {
  core::FlatWeights w;
  w.layout = ModuleLayout(module);
  w.layout_hash = core::LayoutHash(w.layout);
  for (const auto& [name, t] : NamedTensors(module)) {
    MIXTURE_CHECK(t.scalar_type() == torch::kFloat);
    const torch::Tensor cpu = t.detach().to(torch::kCPU).contiguous();
    const float* data = cpu.data_ptr<float>();
    w.values.insert(w.values.end(), data, data + cpu.numel());
  }
  return w;
}

Status UnflattenModule(const core::FlatWeights& weights, torch::nn::Module& module) {
  if (!weights.layout.empty()) {
    const std::vector<core::TensorLayout> mine = ModuleLayout(module);
    if (weights.layout != mine) {
      return InvalidArgumentError("flat weights do not fit the module: " +
                                  LayoutDifference(weights.layout, mine));
    }
  }
  return UnflattenModule(weights.values.data(), weights.values.size(), weights.layout_hash, module);
}

Status UnflattenModule(const float* values, size_t count, uint64_t layout_hash,
                       torch::nn::Module& module) {
  const std::vector<core::TensorLayout> mine = ModuleLayout(module);
  const uint64_t my_hash = core::LayoutHash(mine);
  size_t total = 0;
  for (const core::TensorLayout& t : mine) total += static_cast<size_t>(t.numel());
  if (layout_hash != my_hash || count != total) {
    return InvalidArgumentError("flat weights do not fit the module: layout hash " +
                                Hex(layout_hash) + " with " + std::to_string(count) +
                                " floats, the module has " + Hex(my_hash) + " with " +
                                std::to_string(total));
  }
  const auto tensors = NamedTensors(module);
  for (const auto& [name, t] : tensors) {
    if (t.scalar_type() != torch::kFloat) {
      return InvalidArgumentError("module tensor '" + name + "' is not float32");
    }
  }
  torch::NoGradGuard no_grad;
  size_t offset = 0;
  for (const auto& [name, t] : tensors) {
    const torch::Tensor src =
        torch::from_blob(const_cast<float*>(values + offset), t.sizes(), torch::kFloat);
    t.copy_(src);
    offset += static_cast<size_t>(t.numel());
  }
  return Status::Ok();
}

}  // namespace mixture::model
