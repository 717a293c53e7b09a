// lanercnn-eval: scores a predictor on recorded data, and writes the splits.
//
//   lanercnn-eval run --predictor NAME [--weights FILE | --random-weights SEED] [--data DIR] [--sources a,b] [--split val|train|all]
//                     [--k 6] [--past 20] [--future 30] [--stride 10] [--targets vehicles|focal|all]
//                     [--max-windows N] [--seed S] [--max-windows-per-track N] [--windows FILE]
//                     [--maps DB] [--splits DIR] [--out DIR] [--predictions FILE.jsonl]
//                     [--render N] [--render-window ID]...
//   lanercnn-eval write-splits [--data DIR] [--sources a,b] [--out scenes/splits]
//   lanercnn-eval fit-kinematic [--data DIR] [--sources a,b] [--splits DIR] [--past 20]
//                     [--future 30] [--stride 10] [--k 6] [--out DIR]
//
// Predictors: constant_velocity, ctrv, lane_following, kinematic_multimodal, and lanercnn (the
// engine: a weights file, or seeded random weights to exercise the pipeline). fit-kinematic
// fits kinematic_multimodal's modes on the train split (kinematic_fit.h) and writes them as
// C++ for model/src/kinematics.cc.
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "lanercnn/base/data_path.h"
#include "baselines.h"
#include "kinematic_fit.h"
#include "lanercnn/eval/lanercnn_predictor.h"
#include "lanercnn/eval/harness.h"
#include "render.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/scenes/dataset.h"
#include "lanercnn/scenes/splits.h"

namespace lanercnn::eval {
namespace {

int Fail(const absl::Status& s) {
  std::cerr << "lanercnn-eval: error: " << s.message() << "\n";
  return 1;
}

std::string DefaultDataDir() { return base::DataRoot().string(); }

absl::StatusOr<std::vector<scenes::Source>> ParseSources(const std::string& list) {
  std::vector<scenes::Source> out;
  std::stringstream in(list);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (name.empty()) continue;
    auto s = scenes::ParseSource(name);
    if (!s.ok()) return s.status();
    out.push_back(*s);
  }
  if (out.empty()) return absl::InvalidArgumentError("--sources names no source");
  return out;
}

struct RunArgs {
  std::string data = DefaultDataDir();
  std::string sources = "interaction";
  std::string split = "val";
  std::string predictor;
  std::string weights;
  int64_t random_weights = -1;
  int k = 6;
  int past = 20;
  int future = 30;
  int stride = 10;
  std::string targets = "vehicles";
  int64_t max_windows = 0;
  uint64_t seed = 0;
  int max_windows_per_track = 0;
  std::string windows_file;
  std::string maps = "out/eval_maps.db";
  std::string splits;
  std::string out = "out/eval";
  std::string predictions;
  int render = 0;
  std::vector<std::string> render_windows;
};

int RunEvaluation(const RunArgs& args, const std::string& command_line) {
  auto sources = ParseSources(args.sources);
  if (!sources.ok()) return Fail(sources.status());
  auto split = scenes::ParseSplit(args.split);
  if (!split.ok()) return Fail(split.status());
  std::unique_ptr<Predictor> predictor;
  LaneRcnnPredictor* engine_predictor = nullptr;
  if (args.predictor == "lanercnn") {
    if (args.weights.empty() == (args.random_weights < 0)) {
      std::cerr << "lanercnn-eval: error: --predictor lanercnn needs exactly one of --weights FILE "
                   "or --random-weights SEED\n";
      return 2;
    }
    std::unique_ptr<LaneRcnnPredictor> p;
    if (!args.weights.empty()) {
      auto loaded = MakeLaneRcnnPredictor(args.weights);
      if (!loaded.ok()) return Fail(loaded.status());
      p = *std::move(loaded);
    } else {
      p = MakeRandomLaneRcnnPredictor(static_cast<uint32_t>(args.random_weights));
    }
    engine_predictor = p.get();
    predictor = std::move(p);
  } else {
    if (!args.weights.empty() || args.random_weights >= 0) {
      std::cerr << "lanercnn-eval: error: --weights / --random-weights only apply to "
                   "--predictor lanercnn\n";
      return 2;
    }
    auto baseline = MakeBaseline(args.predictor);
    if (!baseline.ok()) return Fail(baseline.status());
    predictor = *std::move(baseline);
  }

  EvaluationOptions options;
  options.data_dir = args.data;
  options.sources = *sources;
  options.split = *split;
  options.windows.past_steps = args.past;
  options.windows.future_steps = args.future;
  options.windows.stride_steps = args.stride;
  options.windows.max_windows_per_track = args.max_windows_per_track;
  options.windows.seed = args.seed;
  if (args.targets == "focal") {
    options.windows.targets = scenes::TargetRule::kFocalOnly;
  } else if (args.targets == "all") {
    options.windows.targets = scenes::TargetRule::kAllFullyObserved;
  } else if (args.targets != "vehicles") {
    std::cerr << "lanercnn-eval: error: --targets must be vehicles, focal or all\n";
    return 2;
  }
  options.max_windows = args.max_windows;
  options.seed = args.seed;
  options.num_modes = args.k;
  // Metrics stay at K = 1 and 6 whatever --k asks the predictor for (1..6):
  // a smaller --k shows up as "fewer modes than 6" in the table's note.
  options.metrics.ks = {1, 6};
  options.map_store = args.maps;
  options.splits_dir = args.splits;
  if (!args.windows_file.empty()) {
    std::ifstream in(args.windows_file);
    if (!in) return Fail(absl::NotFoundError(absl::StrFormat("%s: cannot open", args.windows_file)));
    std::set<std::string> ids;
    for (std::string line; std::getline(in, line);) {
      if (!line.empty() && line[0] != '#') ids.insert(line);
    }
    options.window_ids = std::move(ids);
  }
  std::filesystem::create_directories(args.out);
  if (!args.maps.empty()) {
    std::filesystem::create_directories(std::filesystem::path(args.maps).parent_path().empty()
                                            ? "."
                                            : std::filesystem::path(args.maps).parent_path());
  }
  std::ofstream predictions_file;
  if (!args.predictions.empty()) {
    predictions_file.open(args.predictions);
    if (!predictions_file) {
      return Fail(absl::PermissionDeniedError(absl::StrFormat("%s: cannot write", args.predictions)));
    }
    options.predictions_out = &predictions_file;
  }
  const bool tty = isatty(STDERR_FILENO);
  options.progress = [tty](const EvaluationProgress& p) {
    const double rate = p.seconds > 0 ? p.windows_done / p.seconds : 0.0;
    if (p.windows_total > 0) {
      const double eta = rate > 0 ? (p.windows_total - p.windows_done) / rate : 0.0;
      std::fprintf(stderr, "%seval: %lld/%lld windows, %.1f windows/s, ETA %.0f s%s",
                   tty ? "\r" : "", static_cast<long long>(p.windows_done),
                   static_cast<long long>(p.windows_total), rate, eta, tty ? "   " : "\n");
    } else {
      std::fprintf(stderr, "%seval: %lld windows, %.1f windows/s%s", tty ? "\r" : "",
                   static_cast<long long>(p.windows_done), rate, tty ? "   " : "\n");
    }
  };
  // Pictures of chosen windows: the first --render windows, plus any named.
  std::set<std::string> named(args.render_windows.begin(), args.render_windows.end());
  int rendered = 0;
  std::unique_ptr<mapdb::MapStore> render_store;
  const auto render_dir = std::filesystem::path(args.out) / "render";
  options.on_window = [&](const input::Window& window,
                          const std::vector<MultiModalPrediction>& predictions) {
    const bool wanted = named.count(window.id) > 0 || rendered < args.render;
    if (!wanted) return;
    ++rendered;
    if (!render_store && !args.maps.empty()) {
      auto s = mapdb::MapStore::Open(args.maps);
      if (s.ok()) render_store = std::move(*s);
    }
    std::optional<mapdb::RegionGraph> region;
    if (render_store && !window.target_indices.empty()) {
      const auto& present = window.present(window.tracks[window.target_indices[0]]);
      auto r = render_store->LoadRegion(window.map_id, mapdb::Box2::Around({present.x, present.y}, 80));
      if (r.ok()) region.emplace(std::move(*r));
    }
    RenderOptions render_options;
    render_options.title = absl::StrFormat("%s (%s) — %s", window.id, window.source, args.predictor);
    const std::string svg = RenderWindowSvg(window, region ? &*region : nullptr, nullptr,
                                            predictions, render_options);
    std::filesystem::create_directories(render_dir);
    std::string name = window.id;
    for (char& c : name) {
      if (c == '/' || c == '@') c = '_';
    }
    std::ofstream(render_dir / (name + ".svg")) << svg;
  };

  auto result = Evaluate(*predictor, options);
  if (tty) std::fputc('\n', stderr);
  if (!result.ok()) return Fail(result.status());
  const std::string markdown =
      result->metrics.ToMarkdown() +
      "\nBy the manoeuvre of the ground truth (turn: heading change of at least 30 degrees; "
      "stationary: under 2 m of travel; windows: those with a target of the row, so a window "
      "counts in each of its rows):\n\n" +
      result->by_manoeuvre.ToMarkdown("manoeuvre") + "\nBy actor type:\n\n" +
      result->by_actor_type.ToMarkdown("actor type") +
      "\nINTERACTION misses by kind (lateral: no mode within 1 m of the path laterally; "
      "longitudinal: a mode on the path, none within the speed-scaled distance along it), by "
      "manoeuvre:\n\n" +
      result->by_manoeuvre.MissSplitMarkdown("manoeuvre");
  std::cout << markdown;
  std::printf("\n%lld recordings, %lld windows, %lld targets in %.1f s (%.1f windows/s); reads: %s\n",
              static_cast<long long>(result->recordings), static_cast<long long>(result->windows),
              static_cast<long long>(result->targets), result->seconds,
              result->seconds > 0 ? result->windows / result->seconds : 0.0,
              result->reads.Summary().c_str());
  if (engine_predictor != nullptr) {
    const LaneRcnnStats& st = engine_predictor->stats();
    const double n = st.windows > 0 ? static_cast<double>(st.windows) : 1.0;
    std::printf("engine: %lld windows, %lld targets (%lld without a LaneRoI, forecast "
                "kinematically); mean per window: region %.2f ms, LaneRoI %.2f ms, features %.2f "
                "ms, network %.2f ms, decode %.2f ms\n",
                static_cast<long long>(st.windows), static_cast<long long>(st.targets),
                static_cast<long long>(st.fallback_targets), st.total.region_ms / n,
                st.total.laneroi_ms / n, st.total.features_ms / n, st.total.network_ms / n,
                st.total.decode_ms / n);
  }
  if (result->recordings_unlisted > 0) {
    std::printf("note: %lld recordings are in no split file\n",
                static_cast<long long>(result->recordings_unlisted));
  }
  const auto out = std::filesystem::path(args.out);
  std::ofstream(out / "metrics.md") << "<!-- " << command_line << " -->\n" << markdown;
  nlohmann::json json = nlohmann::json::parse(result->metrics.ToJson(), nullptr, false);
  nlohmann::json doc = {{"command", command_line},
                        {"predictor", args.predictor},
                        {"data", args.data},
                        {"split", args.split},
                        {"recordings", result->recordings},
                        {"windows", result->windows},
                        {"targets", result->targets},
                        {"seconds", result->seconds},
                        {"metrics", json},
                        {"by_manoeuvre", nlohmann::json::parse(result->by_manoeuvre.ToJson(),
                                                               nullptr, false)},
                        {"by_actor_type", nlohmann::json::parse(result->by_actor_type.ToJson(),
                                                                nullptr, false)}};
  std::ofstream(out / "metrics.json") << doc.dump(2) << "\n";
  std::fprintf(stderr, "wrote %s and %s%s\n", (out / "metrics.md").c_str(),
               (out / "metrics.json").c_str(),
               rendered > 0 ? absl::StrFormat(" and %d pictures in %s", rendered, render_dir.string()).c_str() : "");
  return 0;
}

int WriteSplits(const std::string& data, const std::string& sources_arg, const std::string& out) {
  auto sources = ParseSources(sources_arg);
  if (!sources.ok()) return Fail(sources.status());
  std::filesystem::create_directories(out);
  for (scenes::Source source : *sources) {
    auto recordings = scenes::ListRecordings(data, source);
    if (!recordings.ok()) return Fail(recordings.status());
    std::vector<std::string> ids;
    for (const auto& r : *recordings) ids.push_back(r.recording_id);
    const std::string name(scenes::SourceName(source));
    const auto assignment = scenes::AssignSplits(name, ids);
    const auto path = std::filesystem::path(out) / (name + ".txt");
    std::ofstream(path) << scenes::MakeSplitFile(name, assignment);
    size_t val = 0;
    for (const auto& [id, s] : assignment) val += s == scenes::Split::kVal;
    std::printf("%s: %zu recordings, %zu train, %zu val -> %s\n", name.c_str(), ids.size(),
                ids.size() - val, val, path.c_str());
  }
  return 0;
}

struct FitArgs {
  std::string data = DefaultDataDir();
  std::string sources = "sind,argoverse2";
  std::string splits;
  int past = 20;
  int future = 30;
  int stride = 10;
  int k = 6;
  std::string out = "out/eval-fit-kinematic";
};

// The groups that get their own modes: KinematicModeTable's, by motion.
constexpr std::array<const char*, 3> kFitFamilies = {"pedestrian", "cyclist", "other"};
constexpr std::array<const char*, 3> kFitConstantNames = {"Pedestrian", "Cyclist", "Other"};

size_t FitFamily(input::ActorType t) {
  if (t == input::ActorType::kPedestrian) return 0;
  if (t == input::ActorType::kCyclist) return 1;
  return 2;
}

std::string Metres(double v) { return std::isfinite(v) ? absl::StrFormat("%.3f", v) : "-"; }

// Fits on every fully observed target of the train split, read through the
// harness exactly as `run --split train --targets all` reads it.
int FitKinematic(const FitArgs& args, const std::string& command_line) {
  auto sources = ParseSources(args.sources);
  if (!sources.ok()) return Fail(sources.status());
  EvaluationOptions options;
  options.data_dir = args.data;
  options.sources = *sources;
  options.split = scenes::Split::kTrain;
  options.splits_dir = args.splits;
  options.windows.past_steps = args.past;
  options.windows.future_steps = args.future;
  options.windows.stride_steps = args.stride;
  options.windows.targets = scenes::TargetRule::kAllFullyObserved;
  options.num_modes = 1;
  // samples[family][stationary]
  std::array<std::array<std::vector<KinematicFitSample>, 2>, 3> samples;
  absl::Status sample_error;
  options.on_window = [&](const input::Window& window, const std::vector<MultiModalPrediction>&) {
    for (int ti : window.target_indices) {
      const input::WindowTrack& track = window.tracks[ti];
      auto m = EstimateMotion(track, window.past_steps, window.dt);
      if (!m.ok()) {
        sample_error.Update(m.status());
        continue;
      }
      const Trajectory gt = GroundTruth(window, track);
      samples[FitFamily(track.type)][m->stationary ? 1 : 0].push_back({*m, gt.back()});
    }
  };
  ConstantVelocityPredictor cv;
  auto result = Evaluate(cv, options);
  if (!result.ok()) return Fail(result.status());
  if (!sample_error.ok()) return Fail(sample_error);
  const double horizon_s = args.future * options.windows.dt;

  std::string report = "<!-- " + command_line + " -->\n";
  report += absl::StrFormat(
      "Train split (%s): %d recordings, %d windows, %d targets; horizon %.1f s, K = %d.\n\n",
      args.sources, result->recordings, result->windows, result->targets, horizon_s, args.k);
  report += absl::StrCat("| group | motion | targets | CV minFDE1 | CV MR1 | set minFDE", args.k,
                         " | set MR", args.k,
                         " | most probable minFDE1 |\n|---|---|---:|---:|---:|---:|---:|---:|\n");
  std::string cpp;
  std::array<std::array<std::vector<model::KinematicMode>, 2>, 3> fitted;
  const std::array<std::vector<model::KinematicMode>, 2> candidates = {
      CandidateModes(DefaultMovingGrid()), CandidateModes(DefaultStationaryGrid())};
  for (size_t f = 0; f < kFitFamilies.size(); ++f) {
    for (int still = 0; still < 2; ++still) {
      const std::string motion = still ? "stationary" : "moving";
      const std::vector<KinematicFitSample>& group = samples[f][still];
      auto fit = FitKinematicModes(group, candidates[still], static_cast<size_t>(args.k),
                                   horizon_s);
      if (fit.ok()) {
        fitted[f][still] = fit->modes;
        report += absl::StrFormat("| %s | %s | %d | %s | %s | %s | %s | %s |\n", kFitFamilies[f],
                                  motion, fit->samples, Metres(fit->constant_velocity.mean_min_fde),
                                  Metres(fit->constant_velocity.miss_rate),
                                  Metres(fit->set.mean_min_fde), Metres(fit->set.miss_rate),
                                  Metres(fit->most_probable.mean_min_fde));
      } else {
        // No targets of the group: constant velocity alone.
        fitted[f][still] = {{0.0, 1.0, 0.0, 1.0}};
        report += absl::StrFormat("| %s | %s | 0 | - | - | - | - | - |\n", kFitFamilies[f],
                                  motion);
      }
      cpp += KinematicModesCpp(absl::StrFormat("k%s%sModes", kFitConstantNames[f],
                                               still ? "Stationary" : "Moving"),
                               fitted[f][still]);
    }
  }
  // Whether a group's own modes beat another group's on its targets.
  report += absl::StrFormat(
      "\nmin-FDE%d (m) of each group's targets (rows) under each group's modes (columns):\n\n"
      "| targets | motion | pedestrian modes | cyclist modes | other modes |\n"
      "|---|---|---:|---:|---:|\n",
      args.k);
  for (size_t f = 0; f < kFitFamilies.size(); ++f) {
    for (int still = 0; still < 2; ++still) {
      report += absl::StrFormat("| %s | %s |", kFitFamilies[f], still ? "stationary" : "moving");
      for (size_t g = 0; g < kFitFamilies.size(); ++g) {
        report += " " +
                  Metres(ScoreModes(samples[f][still], fitted[g][still],
                                    static_cast<size_t>(args.k), horizon_s)
                             .mean_min_fde) +
                  " |";
      }
      report += "\n";
    }
  }
  report += "\nFitted modes (heading offset, speed scale, start speed m/s, probability):\n\n```\n" +
            cpp + "```\n";
  std::cout << report;
  const auto out = std::filesystem::path(args.out);
  std::filesystem::create_directories(out);
  std::ofstream(out / "fit.md") << report;
  std::ofstream(out / "kinematic_modes.inc") << cpp;
  std::fprintf(stderr, "wrote %s and %s\n", (out / "fit.md").c_str(),
               (out / "kinematic_modes.inc").c_str());
  return 0;
}

}  // namespace
}  // namespace lanercnn::eval

int main(int argc, char** argv) {
  using namespace lanercnn::eval;
  std::string command_line;
  for (int i = 0; i < argc; ++i) command_line += (i ? " " : "") + std::string(argv[i]);
  CLI::App app{"lanercnn-eval: score predictors on recorded traffic"};
  app.require_subcommand(1);
  RunArgs run;
  auto* run_cmd = app.add_subcommand("run", "Evaluate a predictor and write a metrics table");
  run_cmd->add_option("--predictor", run.predictor,
                      "constant_velocity, ctrv, lane_following, kinematic_multimodal or lanercnn")
      ->required();
  run_cmd->add_option("--weights", run.weights, "lanercnn: the .safetensors weights file");
  run_cmd->add_option("--random-weights", run.random_weights,
                      "lanercnn: seeded random weights instead of a file (pipeline checks only)");
  run_cmd->add_option("--data", run.data, "Data folder laid out like shared/data")->default_val(run.data);
  run_cmd->add_option("--sources", run.sources,
                      "Comma list: interaction, sind, ngsim, highd, exid, argoverse1, argoverse2, argoverse2_sensor")
      ->default_val(run.sources);
  run_cmd->add_option("--split", run.split, "val, train or all")->default_val(run.split);
  run_cmd->add_option("--k", run.k, "Modes to ask for (metrics at K=1 and K=6)")->default_val(6)->check(CLI::Range(1, 6));
  run_cmd->add_option("--past", run.past, "Past steps incl. the present (20 = 2 s; 10 = INTERACTION's 1 s)")->default_val(20)->check(CLI::Range(1, 100));
  run_cmd->add_option("--future", run.future, "Future steps (30 = 3 s)")->default_val(30)->check(CLI::Range(1, 100));
  run_cmd->add_option("--stride", run.stride, "Steps between window presents")->default_val(10)->check(CLI::Range(1, 1000));
  run_cmd->add_option("--targets", run.targets, "vehicles (fully observed), focal, or all")->default_val(run.targets);
  run_cmd->add_option("--max-windows", run.max_windows, "Cap on windows (a sample fixed by --seed); 0 = all")->default_val(0);
  run_cmd->add_option("--seed", run.seed, "Seed of the window sample and per-track cap")->default_val(0);
  run_cmd->add_option("--max-windows-per-track", run.max_windows_per_track, "Cap per target actor; 0 = none")->default_val(0);
  run_cmd->add_option("--windows", run.windows_file, "File with one window id per line to evaluate");
  run_cmd->add_option("--maps", run.maps, "Map store (filled on demand)")->default_val(run.maps);
  run_cmd->add_option("--splits", run.splits, "Folder of split files (default: the committed split, built in)");
  run_cmd->add_option("--out", run.out, "Folder for metrics.md, metrics.json and pictures")->default_val(run.out);
  run_cmd->add_option("--predictions", run.predictions, "Write every prediction as JSON lines here");
  run_cmd->add_option("--render", run.render, "Render the first N evaluated windows to SVG")->default_val(0);
  run_cmd->add_option("--render-window", run.render_windows, "Render this window id (repeatable)");

  std::string data = DefaultDataDir(), sources = "interaction,sind,ngsim,highd,exid,argoverse1,argoverse2,argoverse2_sensor";
  std::string out = "scenes/splits";  // Run from the repository root.
  auto* splits_cmd = app.add_subcommand("write-splits", "Write the split files (done once; they are committed)");
  splits_cmd->add_option("--data", data, "Data folder")->default_val(data);
  splits_cmd->add_option("--sources", sources, "Comma list of sources")->default_val(sources);
  splits_cmd->add_option("--out", out, "Output folder")->default_val(out);

  FitArgs fit;
  auto* fit_cmd = app.add_subcommand(
      "fit-kinematic", "Fit kinematic_multimodal's modes on the train split and print them as C++");
  fit_cmd->add_option("--data", fit.data, "Data folder laid out like shared/data")->default_val(fit.data);
  fit_cmd->add_option("--sources", fit.sources, "Comma list of sources")->default_val(fit.sources);
  fit_cmd->add_option("--splits", fit.splits, "Folder of split files (default: the committed split, built in)");
  fit_cmd->add_option("--past", fit.past, "Past steps incl. the present")->default_val(20)->check(CLI::Range(1, 100));
  fit_cmd->add_option("--future", fit.future, "Future steps")->default_val(30)->check(CLI::Range(1, 100));
  fit_cmd->add_option("--stride", fit.stride, "Steps between window presents")->default_val(10)->check(CLI::Range(1, 1000));
  fit_cmd->add_option("--k", fit.k, "Modes per set")->default_val(6)->check(CLI::Range(1, 6));
  fit_cmd->add_option("--out", fit.out, "Folder for fit.md and kinematic_modes.inc")->default_val(fit.out);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (*run_cmd) return RunEvaluation(run, command_line);
  if (*splits_cmd) return WriteSplits(data, sources, out);
  if (*fit_cmd) return FitKinematic(fit, command_line);
  return 2;
}
