// ModelConfig: every hyper-parameter of a LaneRCNN network and of the
// non-learned code around it (LaneRoI, features, pooling radii, decoding).
//
// The config travels inside the weights file (safetensors metadata key
// "lanercnn_config", as JSON), so a weights file always carries the exact
// settings it was trained with; the engine and the libtorch trainer build
// the same network from it. ExpectedTensors() is the one list of tensor
// names and shapes both sides use: the trainer exports exactly these, the
// engine refuses a file that does not hold exactly these.
//
// Tensor naming follows PyTorch: a linear map is "<name>.weight" [out, in]
// (plus "<name>.bias" [out] where it has one), a LayerNorm is
// "<name>.weight" / "<name>.bias" [C], a 1-D convolution is "<name>.weight"
// [out, in, kernel] and "<name>.bias" [out]. docs/model.md ("Network") gives
// the arithmetic of every block.
#ifndef LANERCNN_MODEL_MODEL_CONFIG_H_
#define LANERCNN_MODEL_MODEL_CONFIG_H_

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/base/json_fields.h"
#include "lanercnn/model/safetensors.h"

namespace lanercnn::model {

struct ModelConfig {
  // Network.
  int channels = 64;
  int num_scales = 6;            // Pre/suc hops 1, 2, 4, ..., 2^(num_scales-1).
  int encoder_blocks = 2;        // Encoder: this many x (LaneConv, LaneConv, shortcut).
  int interactor_convs = 4;      // LaneConvs on the global graph.
  int decoder_blocks = 2;        // After the interactor: this many x (LaneConv, LaneConv, shortcut).
  int convs_per_block = 2;
  int cnn_kernel = 3;            // 1-D CNN of the shortcut / refinement: kernel, stride 2.
  bool use_shortcut = true;      // Ablations: the blocks' shortcut layers are skipped.
  bool use_interactor = true;    //   the interactor is skipped;
  bool use_refinement = true;    //   proposals are returned unrefined.

  // Time.
  int past_steps = 20;           // Including the present.
  int future_steps = 30;
  double dt = 0.1;

  // LaneRoI and features.
  double roi_buffer_m = 20.0;    // D = speed * horizon + buffer.
  double actor_clamp_m = 5.0;    // Motion features only on nodes this close to the actor.

  // LanePool neighbourhoods (centre distance).
  double shortcut_radius_m = 3.0;
  double interactor_radius_m = 2.0;
  double refine_radius_m = 3.0;

  // Decoding (decode.h states the rules; none of these is learned, so a
  // weights file without a key decodes with the default here).
  int num_modes = 6;
  // Goal NMS (SelectGoals). With goal_nms_across_m = 0 it is isotropic: the
  // lower-scored of two goals closer than goal_dedup_m is dropped (the rule
  // before 2026-12-22). Otherwise a goal is dropped when its offset from a
  // higher-scored accepted goal, in that goal's frame, lies inside the
  // ellipse with semi-axes across = goal_nms_across_m and along =
  // goal_nms_along_m at speeds up to 1.4 m/s, goal_nms_along_fast_m from
  // 11 m/s, linear between (the shape of the INTERACTION rule's longitudinal
  // threshold). Defaults: the INTERACTION train-sample sweep in
  // docs/evaluation.md ("Goal selection").
  double goal_dedup_m = 2.0;
  double goal_nms_across_m = 2.0;
  double goal_nms_along_m = 1.5;
  double goal_nms_along_fast_m = 2.0;
  // Stay rule: an actor slower than stay_speed_mps (0: never) whose selected
  // goals include one within stay_radius_m of its present position gets a
  // stay goal at the present position, first, instead of those goals.
  double stay_speed_mps = 0.2;
  double stay_radius_m = 1.0;

  int num_relations() const { return 2 * num_scales + 2; }
  int node_feature_dim() const { return 11 + 4 * (past_steps - 1); }
  int past_vectors() const { return past_steps - 1; }
  double horizon_s() const { return future_steps * dt; }
  // Sequence length after each stride-2 convolution: ceil(n / 2) until <= 3... see CnnLengths.
  std::string ToJson() const;
  // Strict (base/json_fields.h): unknown keys, wrong types and out-of-range
  // values are InvalidArgument naming the key. Missing keys keep their defaults.
  static absl::StatusOr<ModelConfig> FromJson(std::string_view json);
  // The same for an object nested in a larger config at `prefix` (errors name
  // "prefix.key").
  static absl::StatusOr<ModelConfig> FromJsonObject(const base::Json& object,
                                                    std::string_view prefix = "");
};

// Sequence lengths through a shortcut's 1-D CNN: the input length, then
// ceil(n / 2) per stride-2 layer, with layers added while the length exceeds 4
// (19 -> 10 -> 5 -> 3; 30 -> 15 -> 8 -> 4). The CNN has size() - 1 layers.
std::vector<int> CnnLengths(int input_length);

// Every tensor of the network the config describes, in a fixed order.
std::vector<TensorSpec> ExpectedTensors(const ModelConfig& config);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_MODEL_CONFIG_H_
