// libFuzzer target: the weights loader on arbitrary bytes — the safetensors
// header parser, then, for a file that parses, the checked load of a LaneRCNN
// network from it (config JSON, tensor spec, values).
#include <cstddef>
#include <cstdint>
#include <string>

#include "lanercnn/model/network.h"
#include "lanercnn/model/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto file = lanercnn::model::SafetensorsFile::Parse(
      std::string(reinterpret_cast<const char*>(data), size), "fuzz.safetensors");
  if (!file.ok()) return 0;
  for (const auto& t : file->tensors()) {
    if (t.shape.size() == 2) (void)file->ReadMatrix(t.name, t.shape[0], t.shape[1]);
  }
  (void)lanercnn::model::NetworkWeights::FromSafetensors(*file);
  return 0;
}
