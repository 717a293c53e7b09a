#!/usr/bin/env bash
# Serving benchmark: lanercnn-server on loopback under `lanercnn-client bench`
# (closed loop), for two scenes — the demo scene (4 forecast actors on the
# demo map) and the first window of the INTERACTION val recording
# DR_USA_Intersection_MA/vehicle_tracks_003 (real tracks on its real map,
# read from $LANERCNN_DATA) — and three server
# shapes: 1 worker x 2 engine threads, 1 worker x 1 thread, 2 workers x 1
# thread. Every row comes from one run of this script; compare rows, not runs.
#
# Columns: QPS, client latency p50/p99, the server's engine time p50 (LaneRoI
# + features + network + decode, reported in each response) and their ratio
# (client p50 / engine p50: validation, queueing, region load, gRPC and
# (de)serialisation on top of the engine), the share of the server's time
# spent loading the region (a cache hit after the first request), and the CPU
# cores the server and the load generator each used (CPU seconds / wall
# seconds, warm-up included): both share this machine's cores.
# A second table gives the server's RSS with the model warm on the two-map
# store and on one holding every shared map (scripts/ingest-shared-maps.sh,
# kept in out/bench/shared.db after the first run).
#
# Usage: bench/serving_bench.sh [--seconds S] [--port P]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=10
port=50171
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --port) port="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
data="${LANERCNN_DATA:-../shared/data}"
ninja -C build lanercnn-map lanercnn-server lanercnn-client >/dev/null
map_tool=build/mapdb/lanercnn-map
client=build/client/lanercnn-client
out=out/bench
mkdir -p "$out"
store="$out/serving.db"
rm -f "$store" "$store-wal" "$store-shm"
"$map_tool" ingest --db "$store" data/demo_intersection.osm >/dev/null 2>&1
scenes=("demo:client/examples/demo_intersection_scene.json")
ma_map="$data/interaction/maps/DR_USA_Intersection_MA.osm"
ma_tracks="$data/interaction/recorded_trackfiles/DR_USA_Intersection_MA/vehicle_tracks_003.csv.gz"
if [[ -f "$ma_map" && -f "$ma_tracks" ]]; then
  "$map_tool" ingest --db "$store" "$ma_map" >/dev/null 2>&1
  scenes+=("interaction_ma:$ma_tracks")
else
  echo "serving_bench: $data/interaction not found; the INTERACTION rows are skipped" >&2
fi

# utime + stime of a process, clock ticks.
cpu_ticks() { awk '{ print $14 + $15 }' "/proc/$1/stat"; }

server_pid=""
stop_server() {
  if [[ -n "$server_pid" ]] && kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid"
    wait "$server_pid" || true
  fi
  server_pid=""
}
trap stop_server EXIT

echo "| scene | forecast actors | workers x engine threads | concurrency | QPS | p50 ms | p99 ms | engine p50 ms | p50 / engine | region load share | server CPU cores | client CPU cores | errors |"
echo "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"
for shape in "1 2" "1 1" "2 1"; do
  read -r workers threads <<<"$shape"
  build/server/lanercnn-server --listen "127.0.0.1:$port" --store "$store" --read-only \
    --weights models/lanercnn_interaction.safetensors --workers "$workers" \
    --engine-threads "$threads" --log-level warn >"$out/serving_server.log" 2>&1 &
  server_pid=$!
  "$client" --server "127.0.0.1:$port" health --wait 120 >/dev/null
  for entry in "${scenes[@]}"; do
    name="${entry%%:*}"
    file="${entry#*:}"
    for concurrency in 1 $((workers * 2)); do
      json="$out/serving_${name}_w${workers}t${threads}_c${concurrency}.json"
      server_cpu0=$(cpu_ticks "$server_pid")
      start_ns=$(date +%s%N)
      TIMEFORMAT="%U %S"
      client_cpu=$( { time "$client" --server "127.0.0.1:$port" --timeout 30 bench "$file" \
        --concurrency "$concurrency" --duration "$seconds" --warmup 2 --json >"$json"; } 2>&1 )
      wall_ns=$(( $(date +%s%N) - start_ns ))
      server_cpu=$(( $(cpu_ticks "$server_pid") - server_cpu0 ))
      python3 - "$json" "$name" "$workers" "$threads" "$concurrency" "$server_cpu" \
        "$(getconf CLK_TCK)" "$wall_ns" $client_cpu <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
name, workers, threads, c = sys.argv[2:6]
wall = int(sys.argv[8]) * 1e-9
server_cores = int(sys.argv[6]) / int(sys.argv[7]) / wall
client_cores = (float(sys.argv[9]) + float(sys.argv[10])) / wall
lat = r["latency_ms"]
eng = r["server_ms"]["engine_p50"]
per_request = r["forecasts"] / max(1, r["codes"].get("OK", 0))
errors = ", ".join(f"{k}={v}" for k, v in r["codes"].items() if k != "OK") or "none"
ratio = lat["p50"] / eng if eng > 0 else float("nan")
stages = r["server_ms"]["stage_means"]
region_share = stages["region_load"] / max(1e-9, sum(stages.values()))
print(f"| {name} | {per_request:.0f} | {workers} x {threads} | {c} | {r['qps']:.1f} | "
      f"{lat['p50']:.2f} | {lat['p99']:.2f} | {eng:.2f} | {ratio:.2f} | "
      f"{100 * region_share:.3f} % | {server_cores:.2f} | {client_cores:.2f} | {errors} |")
EOF
    done
  done
  stop_server
done

# Memory: the server's resident set with the model warm, on the two-map store
# above and on a store holding every shared map (regions load on demand into
# a cache bounded by --region-cache-bytes, so the store's size is on disk).
rss_kib() { awk '/^VmRSS/ { print $2 }' "/proc/$1/status"; }
hwm_kib() { awk '/^VmHWM/ { print $2 }' "/proc/$1/status"; }
shared_store="$out/shared.db"
stores=("two maps (demo + MA):$store")
if [[ -f "$ma_map" ]]; then
  if [[ ! -f $shared_store ]]; then
    LANERCNN_MAP_TOOL="$map_tool" scripts/ingest-shared-maps.sh "$shared_store" >/dev/null 2>&1
  fi
  stores+=("every shared map:$shared_store")
fi
echo
echo "| store | maps | store file MiB | RSS after warm-up MiB | RSS after the MA bench MiB | peak RSS MiB |"
echo "|---|---:|---:|---:|---:|---:|"
for entry in "${stores[@]}"; do
  label="${entry%%:*}"
  db="${entry#*:}"
  build/server/lanercnn-server --listen "127.0.0.1:$port" --store "$db" --read-only \
    --weights models/lanercnn_interaction.safetensors --workers 2 --engine-threads 1 \
    --log-level warn >"$out/serving_server.log" 2>&1 &
  server_pid=$!
  "$client" --server "127.0.0.1:$port" health --wait 120 >/dev/null
  warm=$(rss_kib "$server_pid")
  maps=$("$map_tool" list --db "$db" | tail -1 | awk '{ print $1 }')
  bench_file="${scenes[-1]#*:}"
  "$client" --server "127.0.0.1:$port" --timeout 30 bench "$bench_file" --concurrency 4 \
    --duration "$seconds" --warmup 1 --json >/dev/null
  after=$(rss_kib "$server_pid")
  peak=$(hwm_kib "$server_pid")
  size=$(cat "$db" "$db-wal" 2>/dev/null | wc -c)
  awk -v l="$label" -v m="$maps" -v s="$size" -v w="$warm" -v a="$after" -v p="$peak" \
    'BEGIN { printf "| %s | %s | %.0f | %.1f | %.1f | %.1f |\n", l, m, s / 1048576, w / 1024, a / 1024, p / 1024 }'
  stop_server
done
