#include "trainer_state.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "nlohmann/json.hpp"

namespace lanercnn::train {

std::string TrainerState::ToJson() const {
  nlohmann::json j = {{"step", step},
                      {"epoch", epoch},
                      {"position", position},
                      {"best_val", std::isfinite(best_val) ? nlohmann::json(best_val) : nlohmann::json()},
                      {"best_step", best_step},
                      {"train_seconds", train_seconds},
                      {"windows_seen", windows_seen}};
  return j.dump();
}

absl::StatusOr<TrainerState> TrainerState::FromJson(std::string_view text) {
  const auto j = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return absl::DataLossError("trainer_state: not JSON");
  TrainerState s;
  try {
    s.step = j.at("step").get<int64_t>();
    s.epoch = j.at("epoch").get<int32_t>();
    s.position = j.at("position").get<int64_t>();
    s.best_val = j.at("best_val").is_null() ? std::numeric_limits<double>::infinity()
                                            : j.at("best_val").get<double>();
    s.best_step = j.at("best_step").get<int64_t>();
    s.train_seconds = j.at("train_seconds").get<double>();
    s.windows_seen = j.at("windows_seen").get<int64_t>();
  } catch (const nlohmann::json::exception& e) {
    return absl::DataLossError(absl::StrFormat("trainer_state: %s", e.what()));
  }
  return s;
}

}  // namespace lanercnn::train
