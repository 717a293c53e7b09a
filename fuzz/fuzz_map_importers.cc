// libFuzzer target: one map importer (chosen at build time by
// LANERCNN_FUZZ_MAP_FORMAT) on arbitrary bytes, then the 1 m segmentation of
// whatever it accepts. Any crash, sanitizer report or leak is a finding; an
// error Status is the expected outcome for most inputs.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/segmentation.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const auto format = static_cast<lanercnn::mapdb::MapFormat>(LANERCNN_FUZZ_MAP_FORMAT);
  auto graph = lanercnn::mapdb::ImportMap(bytes, "fuzz-input", format, {});
  if (graph.ok() && graph->lanes.size() < 2000) {
    (void)lanercnn::mapdb::SegmentLaneGraph(*graph);
  }
  return 0;
}
