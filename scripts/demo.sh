#!/usr/bin/env bash
# The demo (the README's first command): installs dependencies, builds the
# map tool, the server and the example client, ingests the shipped demo map
# (data/demo_intersection.osm, made by tools/make_demo_map.py) into
# out/demo.db, starts lanercnn-server on it with the shipped model, asks it
# for a forecast of client/examples/demo_intersection_scene.json, prints the
# scored trajectories, draws them to out/demo_forecast.svg and stops the
# server with SIGTERM (a graceful drain).
#
# Environment: LANERCNN_DEMO_PORT (default 50151).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja >/dev/null
ninja -C build lanercnn-map lanercnn-server lanercnn-client
map_tool=build/mapdb/lanercnn-map
client=build/client/lanercnn-client
port="${LANERCNN_DEMO_PORT:-50151}"
address="127.0.0.1:${port}"

mkdir -p out
rm -f out/demo.db out/demo.db-wal out/demo.db-shm
echo "== ingest the demo map into out/demo.db"
"$map_tool" ingest --db out/demo.db data/demo_intersection.osm
"$map_tool" info --db out/demo.db demo_intersection

echo "== start lanercnn-server on ${address}"
build/server/lanercnn-server --listen "$address" --store out/demo.db \
  --weights models/lanercnn_interaction.safetensors >out/demo_server.log 2>&1 &
server_pid=$!
stop_server() {
  if kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid"
    wait "$server_pid" || true
  fi
}
trap stop_server EXIT
if ! "$client" --server "$address" health --wait 120; then
  echo "demo: the server did not become SERVING; its log:" >&2
  cat out/demo_server.log >&2
  exit 1
fi

echo "== maps the server holds"
"$client" --server "$address" maps list
echo "== predict client/examples/demo_intersection_scene.json"
"$client" --server "$address" predict client/examples/demo_intersection_scene.json \
  --svg out/demo_forecast.svg

stop_server
trap - EXIT
echo "demo: server log in out/demo_server.log; open out/demo_forecast.svg to see the forecast"
