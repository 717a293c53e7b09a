#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/) with clang + ASan + UBSan and runs each
# for a bounded time on corpora seeded from our fixtures and, when present,
# the heads of the real shared files ($LANERCNN_DATA). Corpora, crash
# artifacts and the summary live in out/fuzz/ (git-ignored; the shared data is
# research-only and never enters the repository).
# Usage: scripts/fuzz.sh [--seconds N] [--jobs J] [--no-install] [target-substring ...]
# Exit status 1 when any target crashed, leaked or timed out.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=60
jobs=1
install=1
filters=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --no-install) install=0; shift ;;
    *) filters+=("$1"); shift ;;
  esac
done
data="${LANERCNN_DATA:-../shared/data}"
if [[ $install == 1 ]]; then scripts/install-deps.sh --fuzz; fi

CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DLANERCNN_BUILD_FUZZERS=ON \
  -DLANERCNN_BUILD_TESTS=OFF -DLANERCNN_BUILD_BENCHMARKS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  >/dev/null
ninja -C build-fuzz lanercnn-client \
  $(ninja -C build-fuzz -t targets all | sed -n 's/^\(fuzz_[a-z0-9_]*\): .*/\1/p' | sort -u)

out=out/fuzz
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
seed fuzz_map_lanelet2_osm tests/fixtures/lanelet2/*.osm data/demo_intersection.osm "$data"/interaction/maps/DR_USA_Roundabout_FT.osm
seed fuzz_map_commonroad_xml tests/fixtures/commonroad/*.xml $(ls "$data"/commonroad_ngsim/*.xml* 2>/dev/null | head -2)
seed fuzz_map_argoverse2_json tests/fixtures/argoverse/*.json $(ls "$data"/argoverse2/forecasting/*/log_map_archive_*.json 2>/dev/null | head -1)
seed fuzz_map_argoverse1_csv tests/fixtures/argoverse/*.csv
seed fuzz_scenes_interaction tests/fixtures/scenes/interaction/*/*.csv $(ls "$data"/interaction/recorded_trackfiles/*/vehicle_tracks_000.csv 2>/dev/null | head -1)
seed fuzz_scenes_commonroad tests/fixtures/scenes/commonroad/*.xml $(ls "$data"/commonroad_ngsim/*.xml* 2>/dev/null | head -1)
seed fuzz_scenes_argoverse1 tests/fixtures/scenes/argoverse1/*.csv $(ls "$data"/argoverse1/forecasting/*.csv 2>/dev/null | head -1)
seed fuzz_scenes_argoverse2 tests/fixtures/scenes/argoverse2/*/*.csv
seed fuzz_scenes_argoverse2_sensor tests/fixtures/scenes/argoverse2_sensor/*/*.csv
seed fuzz_scenes_scene_json tests/fixtures/scenes/json/*.json
seed fuzz_safetensors $(ls models/*.safetensors 2>/dev/null | head -1)
# PredictRequests in proto3 JSON, as the client builds them from scene files.
mkdir -p "$out/seeds/fuzz_predict_request"
i=0
for scene in client/examples/*.json tests/fixtures/scenes/json/*.json; do
  build-fuzz/client/lanercnn-client predict --print-request "$scene" \
    > "$out/seeds/fuzz_predict_request/request_$i.json" 2>/dev/null || rm -f "$out/seeds/fuzz_predict_request/request_$i.json"
  i=$((i + 1))
done

summary="$out/summary.md"
printf '| target | seconds | runs | coverage (edges) | corpus | crashes |\n|---|---:|---:|---:|---:|---:|\n' > "$summary"
status=0
for bin in build-fuzz/fuzz/fuzz_*; do
  target="$(basename "$bin")"
  if [[ ${#filters[@]} -gt 0 ]]; then
    keep=0; for f in "${filters[@]}"; do [[ "$target" == *"$f"* ]] && keep=1; done
    [[ $keep == 1 ]] || continue
  fi
  mkdir -p "$out/corpus/$target" "$out/artifacts/$target" "$out/seeds/$target"
  log="$out/$target.log"
  set +e
  "$bin" -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=4096 -timeout=20 \
    -jobs="$jobs" -workers="$jobs" -print_final_stats=1 \
    -artifact_prefix="$out/artifacts/$target/" "$out/corpus/$target" "$out/seeds/$target" > "$log" 2>&1
  rc=$?
  set -e
  runs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | awk '{s+=$2} END {print s+0}')"
  cov="$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{print $2}')"
  crashes="$(ls "$out/artifacts/$target" | wc -l)"
  corpus="$(ls "$out/corpus/$target" | wc -l)"
  printf '| %s | %s | %s | %s | %s | %s |\n' "$target" "$seconds" "$runs" "${cov:-?}" "$corpus" "$crashes" >> "$summary"
  if [[ $rc != 0 || $crashes != 0 ]]; then
    echo "fuzz: $target found something (exit $rc): see $log and $out/artifacts/$target/" >&2
    status=1
  fi
done
cat "$summary"
exit $status
