// Argoverse and INTERACTION metrics for one target, and their aggregation.
//
// ComputeTargetMetrics is one pass over the top max(K) modes: each mode's FDE
// is computed once, a running best (strict `<`, so ties keep the earlier mode)
// and running probability sum serve every K, and the ADE is computed only for
// the best-FDE mode of each K (cached across Ks when it is the same mode).
#include "lanercnn/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_format.h"
#include "nlohmann/json.hpp"

namespace lanercnn::eval {
namespace {

constexpr char kAllName[] = "all";

// Plain sqrt of the squared components, as Argoverse's get_fde/get_ade do;
// std::hypot would be no more exact for these magnitudes and is slower.
double Distance(const mapdb::Point2& a, const mapdb::Point2& b) {
  const double dx = a.x - b.x;
  const double dy = a.y - b.y;
  return std::sqrt(dx * dx + dy * dy);
}

double AverageDisplacement(const Trajectory& mode, const Trajectory& gt) {
  double sum = 0.0;
  for (size_t t = 0; t < gt.size(); ++t) sum += Distance(mode[t], gt[t]);
  return sum / static_cast<double>(gt.size());
}

}  // namespace

absl::StatusOr<FinalState> EstimateFinalState(const Trajectory& gt, double dt_s,
                                              double min_heading_displacement_m,
                                              double fallback_heading_rad) {
  if (gt.size() < 2) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "cannot estimate the final heading and speed from %d ground-truth point(s); need 2",
        gt.size()));
  }
  if (absl::Status s = ValidateTrajectory(gt, "ground truth"); !s.ok()) return s;
  if (!std::isfinite(dt_s) || dt_s <= 0.0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("time step must be a positive finite number of seconds, got %g", dt_s));
  }
  if (!std::isfinite(min_heading_displacement_m) || min_heading_displacement_m < 0.0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "min_heading_displacement_m must be finite and >= 0, got %g", min_heading_displacement_m));
  }
  if (!std::isfinite(fallback_heading_rad)) {
    return absl::InvalidArgumentError("fallback_heading_rad must be finite");
  }
  const mapdb::Point2& last = gt.back();
  FinalState state;
  state.speed_mps = Distance(last, gt[gt.size() - 2]) / dt_s;
  state.heading_rad = fallback_heading_rad;
  for (size_t i = gt.size() - 1; i-- > 0;) {
    const double d = Distance(last, gt[i]);
    // d > 0 too, so a threshold of 0 still never takes atan2(0, 0).
    if (d > 0.0 && d >= min_heading_displacement_m) {
      state.heading_rad = std::atan2(last.y - gt[i].y, last.x - gt[i].x);
      break;
    }
  }
  if (!std::isfinite(state.speed_mps)) {
    return absl::InvalidArgumentError("estimated final speed overflows");
  }
  return state;
}

double InteractionLongitudinalThreshold(double speed_mps) {
  if (speed_mps < kInteractionLowSpeedMps) return kInteractionLowLongitudinalM;
  if (speed_mps > kInteractionHighSpeedMps) return kInteractionHighLongitudinalM;
  // Written as 1 + (v - 1.4) / (11 - 1.4) so that round numbers stay exact
  // (6.2 m/s gives exactly 1.5 m).
  return kInteractionLowLongitudinalM +
         (kInteractionHighLongitudinalM - kInteractionLowLongitudinalM) *
             (speed_mps - kInteractionLowSpeedMps) /
             (kInteractionHighSpeedMps - kInteractionLowSpeedMps);
}

FrameError ErrorInHeadingFrame(const mapdb::Point2& predicted, const mapdb::Point2& truth,
                               double heading_rad) {
  const double dx = predicted.x - truth.x;
  const double dy = predicted.y - truth.y;
  const double c = std::cos(heading_rad);
  const double s = std::sin(heading_rad);
  return FrameError{.longitudinal_m = dx * c + dy * s, .lateral_m = -dx * s + dy * c};
}

bool InteractionModeMisses(const mapdb::Point2& predicted_final, const mapdb::Point2& gt_final,
                           const FinalState& final_state) {
  const FrameError e = ErrorInHeadingFrame(predicted_final, gt_final, final_state.heading_rad);
  return std::abs(e.lateral_m) > kInteractionLateralThresholdM ||
         std::abs(e.longitudinal_m) > InteractionLongitudinalThreshold(final_state.speed_mps);
}

const MetricsAtK* TargetMetrics::At(size_t k) const {
  for (const MetricsAtK& m : by_k) {
    if (m.k == k) return &m;
  }
  return nullptr;
}

absl::Status ValidateMetricsOptions(const MetricsOptions& options) {
  if (options.ks.empty()) return absl::InvalidArgumentError("metrics need at least one K");
  for (size_t i = 0; i < options.ks.size(); ++i) {
    if (options.ks[i] == 0) return absl::InvalidArgumentError("K must be >= 1");
    if (i > 0 && options.ks[i] <= options.ks[i - 1]) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "K values must be strictly increasing (%d follows %d)", options.ks[i], options.ks[i - 1]));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<TargetMetrics> ComputeTargetMetrics(const MultiModalPrediction& prediction,
                                                   const Trajectory& gt,
                                                   const FinalState& final_state,
                                                   const MetricsOptions& options) {
  if (absl::Status s = ValidateMetricsOptions(options); !s.ok()) return s;
  if (absl::Status s = ValidateTrajectory(gt, "ground truth"); !s.ok()) return s;
  if (absl::Status s = ValidatePrediction(prediction, gt.size()); !s.ok()) return s;
  if (!std::isfinite(final_state.heading_rad) || !std::isfinite(final_state.speed_mps) ||
      final_state.speed_mps < 0.0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("final state needs a finite heading and a finite speed >= 0, got "
                        "heading %g rad, speed %g m/s",
                        final_state.heading_rad, final_state.speed_mps));
  }

  const size_t num_modes = prediction.modes.size();
  const mapdb::Point2& gt_last = gt.back();
  TargetMetrics out;
  out.num_modes = num_modes;
  out.by_k.reserve(options.ks.size());

  double best_fde = std::numeric_limits<double>::infinity();
  size_t best = 0;
  double probability_sum = 0.0;
  bool all_interaction_miss = true;
  bool some_mode_on_path = false;
  size_t ade_mode = num_modes;  // Which mode `ade` belongs to; none yet.
  double ade = 0.0;
  size_t ki = 0;
  for (size_t m = 0; m < num_modes && ki < options.ks.size(); ++m) {
    const Trajectory& mode = prediction.modes[m];
    const double fde = Distance(mode.back(), gt_last);
    if (fde < best_fde) {
      best_fde = fde;
      best = m;
    }
    probability_sum += prediction.probabilities[m];
    all_interaction_miss =
        all_interaction_miss && InteractionModeMisses(mode.back(), gt_last, final_state);
    some_mode_on_path =
        some_mode_on_path ||
        std::abs(ErrorInHeadingFrame(mode.back(), gt_last, final_state.heading_rad).lateral_m) <=
            kInteractionLateralThresholdM;

    const size_t used = m + 1;
    // Every K not yet emitted is >= used (ks increase), so emit those equal to
    // `used` now, and on the last mode all the rest (fewer modes than K).
    while (ki < options.ks.size() && (options.ks[ki] == used || used == num_modes)) {
      if (ade_mode != best) {
        ade = AverageDisplacement(prediction.modes[best], gt);
        ade_mode = best;
      }
      if (!std::isfinite(best_fde) || !std::isfinite(ade)) {
        return absl::InvalidArgumentError(
            "prediction errors overflow a double (coordinates too far apart)");
      }
      MetricsAtK r;
      r.k = options.ks[ki];
      r.modes_used = used;
      r.best_mode = best;
      r.min_fde = best_fde;
      r.min_ade = ade;
      r.miss = best_fde > kArgoverseMissThresholdM;
      r.best_probability = probability_sum > 0.0
                               ? prediction.probabilities[best] / probability_sum
                               : 1.0 / static_cast<double>(used);
      const double q = 1.0 - r.best_probability;
      r.brier_min_fde = best_fde + q * q;
      r.interaction_miss = all_interaction_miss;
      r.interaction_longitudinal_miss = all_interaction_miss && some_mode_on_path;
      r.fewer_modes_than_k = used < r.k;
      out.by_k.push_back(r);
      ++ki;
    }
  }
  return out;
}

// ---- MetricsAccumulator ------------------------------------------------------

void MetricsAccumulator::Sum::Add(double x) {
  const double t = sum + x;
  // Neumaier: keep the low-order bits lost by whichever operand is smaller.
  if (std::abs(sum) >= std::abs(x)) {
    compensation += (sum - t) + x;
  } else {
    compensation += (x - t) + sum;
  }
  sum = t;
}

MetricsAccumulator::MetricsAccumulator(std::vector<size_t> ks) : ks_(std::move(ks)) {
  all_.by_k.resize(ks_.size());
}

void MetricsAccumulator::AddTo(Group& group, const TargetMetrics& metrics) const {
  if (group.by_k.size() != ks_.size()) group.by_k.resize(ks_.size());
  ++group.targets;
  for (size_t i = 0; i < ks_.size(); ++i) {
    const MetricsAtK& m = metrics.by_k[i];
    KSums& s = group.by_k[i];
    s.min_ade.Add(m.min_ade);
    s.min_fde.Add(m.min_fde);
    s.miss.Add(m.miss ? 1.0 : 0.0);
    s.brier_min_fde.Add(m.brier_min_fde);
    s.interaction_miss.Add(m.interaction_miss ? 1.0 : 0.0);
    s.interaction_longitudinal_miss.Add(m.interaction_longitudinal_miss ? 1.0 : 0.0);
    if (m.fewer_modes_than_k) ++s.fewer_modes;
  }
}

absl::Status MetricsAccumulator::Add(std::string_view source, std::string_view window_id,
                                     const TargetMetrics& metrics) {
  if (source.empty()) return absl::InvalidArgumentError("source name must not be empty");
  if (source == kAllName) {
    return absl::InvalidArgumentError(
        "source name \"all\" is reserved for the overall row; rename the source");
  }
  if (absl::Status s = ValidateMetricsOptions(MetricsOptions{ks_}); !s.ok()) return s;
  bool same_ks = metrics.by_k.size() == ks_.size();
  for (size_t i = 0; same_ks && i < ks_.size(); ++i) same_ks = metrics.by_k[i].k == ks_[i];
  if (!same_ks) {
    return absl::InvalidArgumentError(
        "target metrics were computed for other K values than this accumulator's");
  }
  for (const MetricsAtK& m : metrics.by_k) {
    if (!std::isfinite(m.min_ade) || !std::isfinite(m.min_fde) ||
        !std::isfinite(m.brier_min_fde)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("target metrics at K=%d are not finite", m.k));
    }
  }
  auto it = sources_.find(source);
  if (it == sources_.end()) it = sources_.emplace(std::string(source), Group{}).first;
  Group& group = it->second;
  if (group.windows.emplace(window_id).second) {
    ++group.window_count;
    ++all_.window_count;
  }
  AddTo(group, metrics);
  AddTo(all_, metrics);
  return absl::OkStatus();
}

MetricsRow MetricsAccumulator::RowOf(const std::string& name, const Group& group) const {
  MetricsRow row;
  row.name = name;
  row.windows = group.window_count;
  row.targets = group.targets;
  const double n = static_cast<double>(group.targets);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (size_t i = 0; i < ks_.size(); ++i) {
    MeanMetricsAtK mean;
    mean.k = ks_[i];
    if (group.targets == 0 || i >= group.by_k.size()) {
      mean.min_ade = mean.min_fde = mean.miss_rate = mean.brier_min_fde =
          mean.interaction_miss_rate = mean.interaction_longitudinal_miss_rate =
              mean.interaction_lateral_miss_rate = nan;
    } else {
      const KSums& s = group.by_k[i];
      mean.min_ade = s.min_ade.Value() / n;
      mean.min_fde = s.min_fde.Value() / n;
      mean.miss_rate = s.miss.Value() / n;
      mean.brier_min_fde = s.brier_min_fde.Value() / n;
      mean.interaction_miss_rate = s.interaction_miss.Value() / n;
      mean.interaction_longitudinal_miss_rate = s.interaction_longitudinal_miss.Value() / n;
      mean.interaction_lateral_miss_rate =
          (s.interaction_miss.Value() - s.interaction_longitudinal_miss.Value()) / n;
      mean.targets_with_fewer_modes = s.fewer_modes;
    }
    row.by_k.push_back(mean);
  }
  return row;
}

std::vector<MetricsRow> MetricsAccumulator::Rows() const {
  std::vector<MetricsRow> rows;
  rows.reserve(sources_.size() + 1);
  for (const auto& [name, group] : sources_) rows.push_back(RowOf(name, group));
  rows.push_back(RowOf(kAllName, all_));
  return rows;
}

namespace {

std::string Cell(double v) { return std::isfinite(v) ? absl::StrFormat("%.3f", v) : "-"; }

// A source name must not break the table: escape the column separator and
// flatten line breaks.
std::string MarkdownText(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    if (c == '|') {
      out += "\\|";
    } else if (c == '\n' || c == '\r') {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out;
}

}  // namespace

std::string MetricsAccumulator::ToMarkdown(std::string_view row_label) const {
  const std::vector<MetricsRow> rows = Rows();
  std::string header =
      absl::StrFormat("| %s | windows | targets |", MarkdownText(std::string(row_label)));
  std::string rule = "| --- | ---: | ---: |";
  for (size_t k : ks_) {
    header += absl::StrFormat(" minADE%d | minFDE%d | MR%d |", k, k, k);
    rule += " ---: | ---: | ---: |";
  }
  if (!ks_.empty()) {
    const size_t kmax = ks_.back();
    header += absl::StrFormat(" brier-minFDE%d | INTERACTION MR%d |", kmax, kmax);
    rule += " ---: | ---: |";
  }
  std::string out = header + "\n" + rule + "\n";
  for (const MetricsRow& row : rows) {
    out += absl::StrFormat("| %s | %d | %d |", MarkdownText(row.name), row.windows, row.targets);
    for (const MeanMetricsAtK& m : row.by_k) {
      out += absl::StrFormat(" %s | %s | %s |", Cell(m.min_ade), Cell(m.min_fde),
                             Cell(m.miss_rate));
    }
    if (!row.by_k.empty()) {
      const MeanMetricsAtK& m = row.by_k.back();
      out += absl::StrFormat(" %s | %s |", Cell(m.brier_min_fde), Cell(m.interaction_miss_rate));
    }
    out += "\n";
  }
  const MetricsRow& all = rows.back();
  for (const MeanMetricsAtK& m : all.by_k) {
    if (m.targets_with_fewer_modes == 0) continue;
    out += absl::StrFormat(
        "\nNote: %d of %d targets had fewer than %d modes; their K=%d metrics use the modes "
        "given (no padding, as in Argoverse).\n",
        m.targets_with_fewer_modes, all.targets, m.k, m.k);
  }
  return out;
}

std::string MetricsAccumulator::MissSplitMarkdown(std::string_view row_label) const {
  if (ks_.empty()) return "";
  const size_t kmax = ks_.back();
  std::string out = absl::StrFormat(
      "| %s | targets | INTERACTION MR%d | lateral | longitudinal | longitudinal share |\n"
      "| --- | ---: | ---: | ---: | ---: | ---: |\n",
      MarkdownText(std::string(row_label)), kmax);
  for (const MetricsRow& row : Rows()) {
    const MeanMetricsAtK& m = row.by_k.back();
    const double share = m.interaction_miss_rate > 0.0
                             ? m.interaction_longitudinal_miss_rate / m.interaction_miss_rate
                             : std::numeric_limits<double>::quiet_NaN();
    out += absl::StrFormat("| %s | %d | %s | %s | %s | %s |\n", MarkdownText(row.name),
                           row.targets, Cell(m.interaction_miss_rate),
                           Cell(m.interaction_lateral_miss_rate),
                           Cell(m.interaction_longitudinal_miss_rate), Cell(share));
  }
  return out;
}

std::string MetricsAccumulator::ToJson() const {
  using Json = nlohmann::ordered_json;
  // JSON has no NaN; an empty row's means are null.
  auto number = [](double v) -> Json { return std::isfinite(v) ? Json(v) : Json(nullptr); };
  Json doc = Json::object();
  doc["ks"] = ks_;
  doc["miss_threshold_m"] = kArgoverseMissThresholdM;
  Json rows = Json::array();
  for (const MetricsRow& row : Rows()) {
    Json r = Json::object();
    r["name"] = row.name;
    r["windows"] = row.windows;
    r["targets"] = row.targets;
    Json by_k = Json::array();
    for (const MeanMetricsAtK& m : row.by_k) {
      Json e = Json::object();
      e["k"] = m.k;
      e["minADE"] = number(m.min_ade);
      e["minFDE"] = number(m.min_fde);
      e["MR"] = number(m.miss_rate);
      e["brier_minFDE"] = number(m.brier_min_fde);
      e["interaction_MR"] = number(m.interaction_miss_rate);
      e["interaction_MR_lateral"] = number(m.interaction_lateral_miss_rate);
      e["interaction_MR_longitudinal"] = number(m.interaction_longitudinal_miss_rate);
      e["targets_with_fewer_modes"] = m.targets_with_fewer_modes;
      by_k.push_back(std::move(e));
    }
    r["by_k"] = std::move(by_k);
    rows.push_back(std::move(r));
  }
  doc["rows"] = std::move(rows);
  // `replace` keeps a source name that is not valid UTF-8 from throwing.
  return doc.dump(2, ' ', false, Json::error_handler_t::replace);
}

}  // namespace lanercnn::eval
