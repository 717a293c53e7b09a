"""Forecaster.PredictStream: one answer per tick, in order, failed ticks inline."""

from __future__ import annotations

import copy
import itertools
import math
from typing import Any, Iterator

import grpc
import pytest

from lanercnn_client import Client, ForecastMethod, LanercnnError


def _shifted(scene: dict[str, Any], dt: float, request_id: str) -> dict[str, Any]:
    """The scene with every timestamp moved by dt seconds (a later tick of the same clock)."""
    tick = copy.deepcopy(scene)
    for actor in tick["actors"]:
        for state in actor["states"]:
            state["t"] += dt
    tick["request_id"] = request_id
    return tick


def _ticks(scene: dict[str, Any], n: int) -> list[dict[str, Any]]:
    return [_shifted(scene, 0.1 * i, f"tick-{i}") for i in range(n)]


def test_stream_answers_every_tick_in_order_with_bad_ticks_inline(
        client: Client, demo_scene: dict[str, Any]) -> None:
    from lanercnn_client import Scene

    ticks = [Scene.from_dict(t) for t in _ticks(demo_scene, 6)]
    for i, scene in enumerate(ticks):
        scene.request_id = f"tick-{i}"
    ticks[2].actors[0].states[5].x = math.nan  # a bad tick in the middle
    ticks[4].map_id = "no_such_map"  # and one on an unknown map

    results = list(client.predict_stream(ticks))

    assert [r.sequence for r in results] == list(range(len(ticks)))
    assert [r.request_id for r in results] == [f"tick-{i}" for i in range(len(ticks))]
    assert [r.ok for r in results] == [True, True, False, True, False, True]

    bad = results[2].error
    assert bad is not None and bad.code == grpc.StatusCode.INVALID_ARGUMENT
    assert bad.reason == "ERROR_REASON_INVALID_FIELD"
    assert "actors[0].states[5].x" in [v.field for v in bad.field_violations]
    with pytest.raises(LanercnnError):
        results[2].result()

    missing = results[4].error
    assert missing is not None and missing.code == grpc.StatusCode.NOT_FOUND
    assert missing.reason == "ERROR_REASON_MAP_NOT_FOUND"

    for i in (0, 1, 3, 5):
        prediction = results[i].result()
        assert prediction.request_id == f"tick-{i}"
        assert prediction.forecasts["ped-1"].method == ForecastMethod.KINEMATIC_MULTIMODAL
        assert prediction.forecasts["car-east"].method == ForecastMethod.LANERCNN
        assert prediction.reference_time_us == round((demo_scene["actors"][0]["states"][-1]["t"] + 0.1 * i) * 1e6)


def test_stream_accepts_dicts_and_generators(client: Client, demo_scene: dict[str, Any]) -> None:
    def generate() -> Iterator[dict[str, Any]]:
        yield from _ticks(demo_scene, 3)

    results = list(client.predict_stream(generate(), num_modes=3))
    assert all(r.ok for r in results)
    assert all(r.result().forecasts["car-east"].num_modes == 3 for r in results)


def test_leaving_the_stream_early_cancels_it(client: Client, demo_scene: dict[str, Any]) -> None:
    endless = (_shifted(demo_scene, 0.1 * i, f"endless-{i}") for i in itertools.count())
    for result in client.predict_stream(endless):
        assert result.ok
        if result.sequence == 1:
            break
    # The channel is still usable.
    assert client.health() == "SERVING"
