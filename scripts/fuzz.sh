#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/) with clang + ASan + UBSan in build-asan/ and runs each
# for a bounded time on corpora seeded from our fixtures and, when present,
# the heads of the real shared files ($LANERCNN_DATA). Corpora, crash
# artifacts and the summary live in out/fuzz/ (git-ignored; the shared data is
# research-only and never enters the repository).
# Usage: scripts/fuzz.sh [--seconds N] [--jobs J] [--ci] [--no-install] [target-substring ...]
#   --ci  the CI budget: deterministic (libFuzzer -seed=1, a fixed number of
#         runs per target, about 10 s each here), seeded from the project's own
#         fixtures only, on a fresh corpus in out/fuzz-ci/ — so CI finds
#         exactly what this command finds on any machine.
# Exit status 1 when any target crashed, leaked or timed out.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=60
jobs=1
install=1
ci=0
filters=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --no-install) install=0; shift ;;
    --ci) ci=1; shift ;;
    *) filters+=("$1"); shift ;;
  esac
done
data="${LANERCNN_DATA:-../shared/data}"
# Runs per target in --ci mode (~10 s each on the 2-core development VM).
declare -A ci_runs=(
  [fuzz_map_argoverse1_csv]=100000 [fuzz_map_argoverse2_json]=3000
  [fuzz_map_commonroad_xml]=50000 [fuzz_map_lanelet2_osm]=5000 [fuzz_map_opendrive]=20000
  [fuzz_predict_request]=100 [fuzz_safetensors]=20000
  [fuzz_scenes_argoverse1]=5000 [fuzz_scenes_argoverse2]=30000
  [fuzz_scenes_argoverse2_sensor]=20000 [fuzz_scenes_commonroad]=50000
  [fuzz_scenes_interaction]=30000 [fuzz_scenes_scene_json]=50000
)
if [[ $install == 1 ]]; then scripts/install-deps.sh --fuzz; fi

# The fuzzers share build-asan/ with the sanitizer test suites (the same
# libraries, instrumented once); only the fuzz targets and the client are built.
scripts/build-sanitized.sh lanercnn-client fuzzers

out=out/fuzz
if [[ $ci == 1 ]]; then
  out=out/fuzz-ci
  rm -rf "$out"
  data=/nonexistent  # Fixtures only: the same seeds everywhere.
fi
mkdir -p "$out"
# seed TARGET FILE...: copies files (the first 64 KiB of each) into the seed corpus.
seed() {
  local target="$1"; shift
  mkdir -p "$out/seeds/$target"
  for f in "$@"; do
    [[ -f "$f" ]] || continue
    local name; name="$(basename "$f")"
    case "$f" in
      *.gz) zcat "$f" 2>/dev/null | head -c 65536 > "$out/seeds/$target/$name.head" || true ;;
      *) head -c 65536 "$f" > "$out/seeds/$target/$name.head" ;;
    esac
  done
}
shopt -s nullglob
first() { ls "$@" 2>/dev/null | head -1; }
seed fuzz_map_lanelet2_osm tests/fixtures/lanelet2/*.osm data/demo_intersection.osm "$data"/interaction/maps/DR_USA_Roundabout_FT.osm
seed fuzz_map_commonroad_xml tests/fixtures/commonroad/*.xml $(first "$data"/commonroad_ngsim/*.xml*)
seed fuzz_map_argoverse2_json tests/fixtures/argoverse/*.json $(first "$data"/argoverse2/forecasting/*/log_map_archive_*.json)
seed fuzz_map_argoverse1_csv tests/fixtures/argoverse/*.csv $(first "$data"/argoverse1/map_centerlines/*.csv)
seed fuzz_map_opendrive tests/fixtures/opendrive/*.xodr "$data"/opendrive/*.xodr
seed fuzz_scenes_interaction tests/fixtures/scenes/interaction/*/*.csv $(first "$data"/interaction/recorded_trackfiles/*/vehicle_tracks_*.csv*)
seed fuzz_scenes_commonroad tests/fixtures/scenes/commonroad/*.xml $(first "$data"/commonroad_ngsim/*.xml*)
seed fuzz_scenes_argoverse1 tests/fixtures/scenes/argoverse1/*.csv $(first "$data"/argoverse1/forecasting/*.csv)
seed fuzz_scenes_argoverse2 tests/fixtures/scenes/argoverse2/*/*.csv $(first "$data"/argoverse2/forecasting/*/scenario_*.csv)
seed fuzz_scenes_argoverse2_sensor tests/fixtures/scenes/argoverse2_sensor/*/*.csv
seed fuzz_scenes_scene_json tests/fixtures/scenes/json/*.json
seed fuzz_safetensors $(ls models/*.safetensors 2>/dev/null | head -1)
# PredictRequests in proto3 JSON, as the client builds them from scene files.
mkdir -p "$out/seeds/fuzz_predict_request"
i=0
for scene in client/examples/*.json tests/fixtures/scenes/json/*.json; do
  build-asan/client/lanercnn-client predict --print-request "$scene" \
    > "$out/seeds/fuzz_predict_request/request_$i.json" 2>/dev/null || rm -f "$out/seeds/fuzz_predict_request/request_$i.json"
  i=$((i + 1))
done

summary="$out/summary.md"
printf '| target | seconds | runs | coverage (edges) | corpus | crashes |\n|---|---:|---:|---:|---:|---:|\n' > "$summary"
status=0
for bin in build-asan/fuzz/fuzz_*; do
  target="$(basename "$bin")"
  if [[ ${#filters[@]} -gt 0 ]]; then
    keep=0; for f in "${filters[@]}"; do [[ "$target" == *"$f"* ]] && keep=1; done
    [[ $keep == 1 ]] || continue
  fi
  mkdir -p "$out/corpus/$target" "$out/artifacts/$target" "$out/seeds/$target"
  log="$out/$target.log"
  set +e
  started=$SECONDS
  if [[ $ci == 1 ]]; then
    budget=(-seed=1 -runs="${ci_runs[$target]:-10000}")
  else
    budget=(-max_total_time="$seconds" -jobs="$jobs" -workers="$jobs")
  fi
  "$bin" "${budget[@]}" -max_len=65536 -rss_limit_mb=4096 -timeout=20 -print_final_stats=1 \
    -artifact_prefix="$out/artifacts/$target/" "$out/corpus/$target" "$out/seeds/$target" > "$log" 2>&1
  rc=$?
  elapsed=$((SECONDS - started))
  set -e
  runs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | awk '{s+=$2} END {print s+0}')"
  cov="$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{print $2}')"
  crashes="$(ls "$out/artifacts/$target" | wc -l)"
  corpus="$(ls "$out/corpus/$target" | wc -l)"
  printf '| %s | %s | %s | %s | %s | %s |\n' "$target" "$elapsed" "$runs" "${cov:-?}" "$corpus" "$crashes" >> "$summary"
  if [[ $rc != 0 || $crashes != 0 ]]; then
    echo "fuzz: $target found something (exit $rc): see $log and $out/artifacts/$target/" >&2
    status=1
  fi
done
cat "$summary"
exit $status
