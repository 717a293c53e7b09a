"""Forecaster.PredictBatch: one answer per scene, in order, failed scenes inline."""

from __future__ import annotations

import copy
import math
from typing import Any

import grpc
import pytest

from lanercnn_client import BatchResult, Client, ForecastMethod, LanercnnError


def test_batch_answers_every_scene_in_order_with_bad_scenes_inline(
        client: Client, demo_scene: dict[str, Any]) -> None:
    scenes = []
    for i in range(4):
        scene = copy.deepcopy(demo_scene)
        scene["request_id"] = f"item-{i}"
        scenes.append(scene)
    scenes[1]["actors"][0]["states"][5]["x"] = math.nan  # bad input
    scenes[2]["map_id"] = "no_such_map"  # unknown map

    results = client.predict_batch(scenes)

    assert all(isinstance(r, BatchResult) for r in results)
    assert [r.index for r in results] == [0, 1, 2, 3]
    assert [r.request_id for r in results] == [f"item-{i}" for i in range(4)]
    assert [r.ok for r in results] == [True, False, False, True]

    bad = results[1].error
    assert bad is not None and bad.code == grpc.StatusCode.INVALID_ARGUMENT
    assert bad.reason == "ERROR_REASON_INVALID_FIELD"
    assert "actors[0].states[5].x" in [v.field for v in bad.field_violations]
    with pytest.raises(LanercnnError):
        results[1].result()
    missing = results[2].error
    assert missing is not None and missing.code == grpc.StatusCode.NOT_FOUND

    for i in (0, 3):
        prediction = results[i].result()
        assert prediction.request_id == f"item-{i}"
        assert prediction.forecasts["ped-1"].method == ForecastMethod.KINEMATIC_MULTIMODAL


def test_batch_num_modes_and_empty_batch(client: Client, demo_scene: dict[str, Any]) -> None:
    assert client.predict_batch([]) == []
    results = client.predict_batch([demo_scene, demo_scene], num_modes=2)
    assert len(results) == 2
    for r in results:
        forecast = r.result().forecasts["car-east"]
        assert len(forecast.modes) == 2


def test_batch_over_the_item_limit_fails_the_call(client: Client,
                                                  demo_scene: dict[str, Any]) -> None:
    limit = client.server_status().limits.max_batch_items
    empty = {"map_id": demo_scene["map_id"], "actors": []}
    with pytest.raises(LanercnnError) as info:
        client.predict_batch([empty] * (limit + 1))
    assert info.value.code == grpc.StatusCode.RESOURCE_EXHAUSTED
    assert info.value.reason == "ERROR_REASON_LIMIT_EXCEEDED"
