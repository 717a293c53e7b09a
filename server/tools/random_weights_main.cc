// lanercnn-random-weights: writes seeded random LaneRCNN weights in the
// shipped shape, for smoke tests, demos and load tests before trained
// weights exist. The forecasts they give are meaningless.
//
//   lanercnn-random-weights OUT.safetensors [--seed N]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "lanercnn/model/network.h"
#include "lanercnn/model/safetensors.h"

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help") {
    std::fprintf(stderr,
                 "usage: lanercnn-random-weights OUT.safetensors [--seed N]\n"
                 "Random weights for tests and demos only: forecasts are meaningless.\n");
    return 2;
  }
  uint32_t seed = 7;
  if (argc == 4 && std::string(argv[2]) == "--seed") {
    seed = static_cast<uint32_t>(std::strtoul(argv[3], nullptr, 10));
  } else if (argc != 2) {
    std::fprintf(stderr, "usage: lanercnn-random-weights OUT.safetensors [--seed N]\n");
    return 2;
  }
  using namespace lanercnn::model;
  NetworkWeights w = NetworkWeights::Random(ModelConfig{}, seed);
  SafetensorsWriter writer;
  writer.SetMetadata("lanercnn_note", "random weights for tests and demos; not trained");
  if (absl::Status s = w.AddTo(writer); !s.ok()) {
    std::fprintf(stderr, "lanercnn-random-weights: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  if (absl::Status s = writer.Write(argv[1]); !s.ok()) {
    std::fprintf(stderr, "lanercnn-random-weights: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  std::printf("wrote random (untrained) weights to %s\n", argv[1]);
  return 0;
}
