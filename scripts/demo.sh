#!/usr/bin/env bash
# The demo: installs dependencies, builds the map tool, ingests the shipped
# demo map (data/demo_intersection.osm, made by tools/make_demo_map.py) into
# out/demo.db, prints its summary, queries the lanes at the intersection
# centre, validates the store and exports the lanes as GeoJSON.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -G Ninja >/dev/null
ninja -C build lanercnn-map
map_tool=build/mapdb/lanercnn-map
mkdir -p out
rm -f out/demo.db out/demo.db-wal out/demo.db-shm
"$map_tool" ingest --db out/demo.db data/demo_intersection.osm
"$map_tool" info --db out/demo.db demo_intersection
"$map_tool" query --db out/demo.db demo_intersection --point 0,0 --radius 2
"$map_tool" validate --db out/demo.db
"$map_tool" export --db out/demo.db demo_intersection -o out/demo_intersection.geojson
echo "demo: open out/demo_intersection.geojson in geojson.io or QGIS to see the lanes"
