#!/usr/bin/env bash
# Ingests every real map in the shared data folder into one store.
# Usage: scripts/ingest-shared-maps.sh [DB] (default out/shared.db)
#   $LANERCNN_DATA: the data folder (default ../shared/data)
#   $LANERCNN_MAP_TOOL: the lanercnn-map binary (default build/mapdb/lanercnn-map)
# Map ids are the file names without extensions. Each file is its own
# transaction; the script fails if any file fails.
set -euo pipefail
cd "$(dirname "$0")/.."
db="${1:-out/shared.db}"
data="${LANERCNN_DATA:-../shared/data}"
tool="${LANERCNN_MAP_TOOL:-build/mapdb/lanercnn-map}"
mkdir -p "$(dirname "$db")"
shopt -s nullglob
files=(
  "$data"/interaction/maps/*.osm
  "$data"/lanelet2_example/*.osm
  "$data"/commonroad_*/*.xml.gz "$data"/commonroad_*/*.xml
  "$data"/argoverse2/forecasting/*/log_map_archive_*.json
  "$data"/argoverse2/sensor_logs/*/map/log_map_archive_*.json
  "$data"/argoverse1/map_centerlines/*_lane_centerlines.csv
  "$data"/opendrive/*.xodr
)
if [[ ${#files[@]} -eq 0 ]]; then
  echo "no map files under $data (set LANERCNN_DATA)" >&2
  exit 1
fi
echo "ingesting ${#files[@]} map files into $db"
start=$(date +%s)
"$tool" ingest --db "$db" "${files[@]}" > "${db%.db}.ingest.log"
echo "done in $(( $(date +%s) - start )) s; per-map summaries in ${db%.db}.ingest.log"
"$tool" list --db "$db" | tail -1
