"""MapService (ingest, list, get, query lanes, delete), health and server status."""

from __future__ import annotations

import hashlib
from pathlib import Path

import grpc
import pytest

from lanercnn_client import Client, LanercnnError, map_id_from_path

from conftest import DEMO_MAP


def test_ingest_list_query_delete(client: Client, writer: Client, tmp_path: Path) -> None:
    first = writer.maps.ingest(DEMO_MAP, map_id="py_ingest_test")
    assert first.map_id == "py_ingest_test"
    assert first.version == 1 and first.previous_version == 0
    assert first.format == "LANELET2_OSM"
    assert first.uploaded_bytes == DEMO_MAP.stat().st_size
    assert first.sha256 == hashlib.sha256(DEMO_MAP.read_bytes()).hexdigest()
    assert first.lane_count > 0 and first.map.lane_count == first.lane_count

    # A small chunk size makes the upload many messages; the result must be the same map.
    second = writer.maps.ingest(DEMO_MAP, map_id="py_ingest_test", chunk_size=1000,
                                expected_version=first.version)
    assert second.version == first.version + 1 and second.previous_version == first.version

    listed = {m.map_id: m for m in client.maps.list()}
    assert {"demo_intersection", "py_ingest_test"} <= set(listed)
    assert listed["py_ingest_test"].version == second.version
    assert listed["py_ingest_test"].source_sha256 == first.sha256
    assert client.maps.get("py_ingest_test").lane_count == first.lane_count

    min_x, min_y, max_x, max_y = listed["py_ingest_test"].bounds
    lanes = client.maps.query_lanes("py_ingest_test", bbox=(min_x, min_y, max_x, max_y),
                                    include_boundaries=True)
    assert len(lanes) == first.lane_count
    assert all(lane.centerline.ndim == 2 and lane.centerline.shape[1] == 2 for lane in lanes)
    assert all(len(lane.centerline) >= 2 and lane.left_boundary.shape[1] == 2 for lane in lanes)
    near = client.maps.query_lanes("py_ingest_test", center=(0.0, 0.0), radius=5.0)
    assert 0 < len(near) <= len(lanes)
    distances = [lane.raw.distance for lane in near]
    assert distances == sorted(distances)

    assert writer.maps.delete("py_ingest_test") == second.version
    with pytest.raises(LanercnnError) as raised:
        client.maps.get("py_ingest_test")
    assert raised.value.code == grpc.StatusCode.NOT_FOUND


def test_writes_need_the_token(client: Client) -> None:
    with pytest.raises(LanercnnError) as raised:
        client.maps.ingest(DEMO_MAP, map_id="py_no_token")
    assert raised.value.code == grpc.StatusCode.UNAUTHENTICATED
    assert raised.value.reason == "ERROR_REASON_AUTH_REQUIRED"
    assert "py_no_token" not in {m.map_id for m in client.maps.list()}


def test_upload_that_does_not_parse(writer: Client, tmp_path: Path) -> None:
    bad = tmp_path / "broken.osm"
    bad.write_text("<osm><node id='1' lat='0' lon='0'/>", encoding="utf-8")
    with pytest.raises(LanercnnError) as raised:
        writer.maps.ingest(bad, format="lanelet2_osm")
    assert raised.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert raised.value.reason == "ERROR_REASON_MAP_PARSE_ERROR"
    assert raised.value.field_violations


def test_map_id_from_path() -> None:
    assert map_id_from_path("/a/DR_USA_Intersection_MA.osm") == "DR_USA_Intersection_MA"
    assert map_id_from_path("maps/Zip_Lane.xml.gz") == "Zip_Lane"
    assert map_id_from_path("x.cr.xml.gz") == "x"


def test_health_and_status(client: Client, server: object) -> None:
    assert client.health() == "SERVING"
    assert client.health("lanercnn.v1.Forecaster") == "SERVING"
    status = client.server_status(include_maps=True)
    assert status.auth_required_for_writes
    assert "demo_intersection" in [m.map_id for m in status.maps]
    assert status.limits.default_num_modes >= 1


def test_unreachable_server_raises_unavailable(tmp_path: Path) -> None:
    # A Unix socket path nobody listens on: fails at once, no port guessing.
    with Client(f"unix:{tmp_path / 'nobody.sock'}", timeout=5.0) as c:
        with pytest.raises(LanercnnError) as raised:
            c.health()
    assert raised.value.code == grpc.StatusCode.UNAVAILABLE
    assert raised.value.reason is None and raised.value.retryable


def test_map_versions_are_listed_pinned_and_pruned(client: Client, writer: Client,
                                                   demo_scene: dict) -> None:
    keep = client.server_status().keep_map_versions
    assert keep == 3
    first = writer.maps.ingest(DEMO_MAP, map_id="py_versions")
    origin = client.maps.get("py_versions").raw.frame
    # v2: the same file with its local origin 30 m further north, so every lane lies
    # 30 m south of where it was in v1, and car-east's lane is gone from under it.
    second = writer.maps.ingest(DEMO_MAP, map_id="py_versions",
                                origin=(origin.origin_lat + 30.0 / 111_200, origin.origin_lon))
    assert second.version == first.version + 1 and second.pruned_versions == []
    assert [m.version for m in client.maps.versions("py_versions")] == [second.version,
                                                                        first.version]
    assert client.maps.get("py_versions", version=first.version).version == first.version
    assert client.maps.get("py_versions").bounds[1] < client.maps.get(
        "py_versions", version=first.version).bounds[1]

    demo_scene["map_id"] = "py_versions"
    on_v1 = client.predict(demo_scene, map_version=first.version)
    assert on_v1.map_version == first.version and "car-east" in on_v1.forecasts
    on_v2 = client.predict(demo_scene, map_version=second.version)
    assert on_v2.map_version == second.version and "car-east" not in on_v2.forecasts
    assert {s.actor_id: s.reason for s in on_v2.skipped}["car-east"] == "OFF_MAP"
    assert client.predict(demo_scene).map_version == second.version

    # Ingests up to pruning: the oldest version goes, and a request pinned to it fails.
    third = writer.maps.ingest(DEMO_MAP, map_id="py_versions")
    fourth = writer.maps.ingest(DEMO_MAP, map_id="py_versions")
    assert third.pruned_versions == [] and fourth.pruned_versions == [first.version]
    with pytest.raises(LanercnnError) as raised:
        client.predict(demo_scene, map_version=first.version)
    assert raised.value.code == grpc.StatusCode.FAILED_PRECONDITION
    assert raised.value.reason == "ERROR_REASON_MAP_VERSION_UNAVAILABLE"
    held = [fourth.version, third.version, second.version]
    assert raised.value.metadata["held_versions"] == ",".join(str(v) for v in held)
    assert client.predict(demo_scene, map_version=second.version).map_version == second.version

    assert writer.maps.delete("py_versions", version=second.version) == second.version
    assert [m.version for m in client.maps.versions("py_versions")] == held[:2]
    assert writer.maps.delete("py_versions") == fourth.version
    with pytest.raises(LanercnnError) as raised:
        client.maps.versions("py_versions")
    assert raised.value.code == grpc.StatusCode.NOT_FOUND
