#!/usr/bin/env bash
# Soak test: one lanercnn-server on loopback under
# `lanercnn-client bench` at concurrency 16 for a long run (default 600 s),
# sampling the server's resident memory every 10 s. Passes when every call
# answered OK (no error codes at all: the bench sets no deadlines of its own
# beyond its 30 s call timeout) and RSS grew less than 5 % between the end of
# warm-up (the first 60 s) and the end. Prints the bench report, the RSS
# series and the verdict; writes out/soak/ (bench JSON, RSS CSV, server log).
#
# Usage: scripts/soak.sh [--seconds S] [--concurrency C] [--port P]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=600
concurrency=16
port=50181
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --concurrency) concurrency="$2"; shift 2 ;;
    --port) port="$2"; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
warmup=60
if (( seconds < 2 * warmup )); then warmup=$((seconds / 4)); fi
data="${LANERCNN_DATA:-../shared/data}"
ninja -C build lanercnn-map lanercnn-server lanercnn-client >/dev/null
out=out/soak
mkdir -p "$out"
store="$out/soak.db"
rm -f "$store" "$store-wal" "$store-shm"
build/mapdb/lanercnn-map ingest --db "$store" data/demo_intersection.osm >/dev/null 2>&1
scenes=(client/examples/demo_intersection_scene.json)
ma_map="$data/interaction/maps/DR_USA_Intersection_MA.osm"
ma_tracks="$data/interaction/recorded_trackfiles/DR_USA_Intersection_MA/vehicle_tracks_003.csv.gz"
if [[ -f "$ma_map" && -f "$ma_tracks" ]]; then
  build/mapdb/lanercnn-map ingest --db "$store" "$ma_map" >/dev/null 2>&1
  scenes+=("$ma_tracks")
fi

build/server/lanercnn-server --listen "127.0.0.1:$port" --store "$store" --read-only \
  --weights models/lanercnn_interaction.safetensors --log-level warn >"$out/server.log" 2>&1 &
server_pid=$!
trap 'kill -TERM $server_pid 2>/dev/null || true; wait $server_pid 2>/dev/null || true' EXIT
build/client/lanercnn-client --server "127.0.0.1:$port" health --wait 120 >/dev/null

rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$server_pid/status"; }
echo "seconds,rss_kb" >"$out/rss.csv"
(
  start=$SECONDS
  while kill -0 "$server_pid" 2>/dev/null; do
    echo "$((SECONDS - start)),$(rss_kb)" >>"$out/rss.csv"
    sleep 10
  done
) &
sampler=$!
build/client/lanercnn-client --server "127.0.0.1:$port" --timeout 30 bench "${scenes[@]}" \
  --concurrency "$concurrency" --duration "$seconds" --warmup 0 --json >"$out/bench.json"
kill "$sampler" 2>/dev/null || true
echo "$seconds,$(rss_kb)" >>"$out/rss.csv"

python3 - "$out/bench.json" "$out/rss.csv" "$warmup" <<'EOF'
import csv, json, sys
bench = json.load(open(sys.argv[1]))
rows = [(int(r["seconds"]), int(r["rss_kb"])) for r in csv.DictReader(open(sys.argv[2]))]
warmup = int(sys.argv[3])
after_warmup = next(kb for s, kb in rows if s >= warmup)
end = rows[-1][1]
growth = 100.0 * (end - after_warmup) / after_warmup
lat = bench["latency_ms"]
errors = {k: v for k, v in bench["codes"].items() if k != "OK"}
print(f"requests {bench['requests']}  QPS {bench['qps']:.1f}  p50 {lat['p50']:.1f} ms  "
      f"p99 {lat['p99']:.1f} ms  max {lat['max']:.1f} ms  errors {errors or 'none'}")
print(f"RSS: {rows[0][1] / 1024:.1f} MiB at start, {after_warmup / 1024:.1f} MiB after "
      f"{warmup} s warm-up, {end / 1024:.1f} MiB at the end ({growth:+.2f} %), "
      f"peak {max(kb for _, kb in rows) / 1024:.1f} MiB")
ok = not errors and growth < 5.0
print("soak: PASS" if ok else "soak: FAIL")
sys.exit(0 if ok else 1)
EOF
