// Fitting the multi-modal kinematic forecaster's modes (model/kinematics.h,
// KinematicMode) to recorded targets, and the report of the fit.
//
// The procedure, in two sentences: starting from constant velocity, greedily
// add the candidate of a fixed grid of (heading offset, speed scale, start
// speed) modes that most lowers the mean over the targets of the smallest
// final displacement error among the chosen modes until there are K, then
// swap a chosen mode (never constant velocity) for a candidate while a swap
// lowers that mean; each mode's probability is how often it is the best of
// the K (ties to the earlier slot), add-one smoothed, and the modes are
// sorted by it.
//
// Promises: deterministic (the same samples in the same order give the same
// modes, bit for bit; ties go to the lower candidate index), no state, no
// exceptions; the result always holds constant velocity, so its mean min-FDE
// is never above constant velocity's.
#ifndef LANERCNN_EVAL_SRC_KINEMATIC_FIT_H_
#define LANERCNN_EVAL_SRC_KINEMATIC_FIT_H_

#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/model/kinematics.h"

namespace lanercnn::eval {

// One recorded target: its present motion state (read off its past only) and
// where it was at the last step of the horizon.
struct KinematicFitSample {
  model::MotionState motion;
  mapdb::Point2 final_truth;
};

// The candidates are every combination of these; combinations that give the
// same velocity for every actor (no speed: any heading offset stays put) are
// kept once.
struct KinematicCandidateGrid {
  std::vector<double> heading_offsets_deg;
  std::vector<double> speed_scales;
  std::vector<double> start_speeds_mps;
};

// Moving actors: headings up to +-90 degrees and 180, speeds 0 to 2 x the
// present one, no start speed.
KinematicCandidateGrid DefaultMovingGrid();
// Stationary actors: staying put, constant velocity, or starting off at up
// to 4 m/s in one of 12 directions relative to the heading.
KinematicCandidateGrid DefaultStationaryGrid();

// The grid's modes, constant velocity (0, 1, 0) first, probabilities 0.
std::vector<model::KinematicMode> CandidateModes(const KinematicCandidateGrid& grid);

// Final displacement error of `mode` for `sample` after `horizon_s`.
double ModeFde(const KinematicFitSample& sample, const model::KinematicMode& mode,
               double horizon_s);

// The mean over samples of the smallest ModeFde among the first
// min(k, size) of `modes`, and the fraction of samples where that exceeds
// the miss threshold (2 m, Argoverse's).
struct KinematicSetScore {
  double mean_min_fde = 0.0;
  double miss_rate = 0.0;
};
KinematicSetScore ScoreModes(std::span<const KinematicFitSample> samples,
                             std::span<const model::KinematicMode> modes, size_t k,
                             double horizon_s);

struct KinematicFit {
  std::vector<model::KinematicMode> modes;  // By decreasing probability, summing to 1.
  // By slot: constant velocity, then the greedy picks (as swapped in place).
  std::vector<model::KinematicMode> chosen_order;
  size_t samples = 0;
  KinematicSetScore constant_velocity;  // Constant velocity alone.
  KinematicSetScore set;                // All the modes.
  KinematicSetScore most_probable;      // modes[0] alone.
};

// Runs the procedure above. InvalidArgument when there are no samples,
// num_modes < 1, horizon_s is not positive and finite, or `candidates` do
// not start with constant velocity.
absl::StatusOr<KinematicFit> FitKinematicModes(std::span<const KinematicFitSample> samples,
                                               std::span<const model::KinematicMode> candidates,
                                               size_t num_modes, double horizon_s);

// `modes` as a C++ definition for model/src/kinematics.cc:
//   constexpr std::array<KinematicMode, N> <name> = {{
//       {Deg(10), 0.9, 0.0, 0.215371},  // ...
//   }};
std::string KinematicModesCpp(std::string_view name,
                              std::span<const model::KinematicMode> modes);

}  // namespace lanercnn::eval

#endif  // LANERCNN_EVAL_SRC_KINEMATIC_FIT_H_
