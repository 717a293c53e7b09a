"""Forecaster.Predict through the Python client, against a real server."""

from __future__ import annotations

import math
from typing import Any

import grpc
import numpy as np
import pytest

from lanercnn_client import Actor, Client, ForecastMethod, LanercnnError, Scene, State, pb


def _actor_ids(scene: dict[str, Any]) -> list[str]:
    return [a["id"] for a in scene["actors"]]


def test_demo_scene_shapes_probabilities_and_methods(client: Client, demo_scene: dict[str, Any]) -> None:
    prediction = client.predict(demo_scene)
    model = prediction.raw.model
    horizon_steps = int(round(model.horizon_seconds * model.output_rate_hz))
    k_default = client.server_status().limits.default_num_modes

    # Every actor is accounted for exactly once, in request order.
    answered = list(prediction.forecasts) + [s.actor_id for s in prediction.skipped]
    assert sorted(answered) == sorted(_actor_ids(demo_scene))
    assert list(prediction.forecasts) == [i for i in _actor_ids(demo_scene) if i in prediction.forecasts]
    assert prediction.map_id == demo_scene["map_id"]
    assert prediction.map_version >= 1
    assert prediction.model_version == model.version and prediction.model_label == ""

    for actor_id, forecast in prediction.forecasts.items():
        k = forecast.num_modes
        assert forecast.modes.shape == (k, horizon_steps, 2), actor_id
        assert forecast.probabilities.shape == (k,)
        assert forecast.headings.shape == (k, horizon_steps)
        np.testing.assert_allclose(forecast.times, np.arange(1, horizon_steps + 1) / model.output_rate_hz)
        assert np.all(np.isfinite(forecast.modes))
        assert forecast.probabilities.sum() == pytest.approx(1.0, abs=1e-6)
        assert np.all(np.diff(forecast.probabilities) <= 1e-12), "modes sorted by probability"
        if forecast.method in (ForecastMethod.LANERCNN, ForecastMethod.KINEMATIC_MULTIMODAL):
            assert k == k_default
        else:
            assert k == 1

    # The demo's vehicles and bus go through the network; the pedestrian is kinematic.
    for vehicle in ("car-east", "car-north", "bus-south"):
        assert prediction.forecasts[vehicle].method == ForecastMethod.LANERCNN
    ped = prediction.forecasts["ped-1"]
    assert ped.actor_type == "pedestrian"
    assert ped.method == ForecastMethod.KINEMATIC_MULTIMODAL
    assert ped.num_modes == k_default
    # Its likeliest mode is constant velocity: it walks north at its last velocity (vy = 1.2 m/s).
    last = demo_scene["actors"][_actor_ids(demo_scene).index("ped-1")]["states"][-1]
    end = ped.modes[0, -1]
    assert end[0] == pytest.approx(last["x"], abs=0.05)
    assert end[1] == pytest.approx(last["y"] + last["vy"] * ped.times[-1], abs=0.05)


def test_num_modes_and_targets(client: Client, demo_scene: dict[str, Any]) -> None:
    prediction = client.predict(demo_scene, num_modes=2, targets=["car-east", "ped-1"])
    assert set(prediction.forecasts) == {"car-east", "ped-1"}
    assert prediction.forecasts["car-east"].num_modes == 2
    assert prediction.forecasts["ped-1"].num_modes == 2
    skipped = {s.actor_id: s.reason for s in prediction.skipped}
    assert skipped == {i: "NOT_REQUESTED" for i in _actor_ids(demo_scene) if i not in ("car-east", "ped-1")}


def test_scene_dataclasses_and_request_passthrough(client: Client) -> None:
    # A car driving east along the demo map's eastbound lane (y = -1.45), 10 Hz for 2 s.
    states = [State(t=1000.0 + 0.1 * i, x=-55.0 + 0.8 * i, y=-1.45, heading=0.0) for i in range(20)]
    scene = Scene(map_id="demo_intersection", actors=[Actor("car", "vehicle", states)],
                  request_id="py-dataclass-1")
    prediction = client.predict(scene)
    assert prediction.request_id == "py-dataclass-1"
    assert prediction.reference_time_us == round(states[-1].t * 1e6)
    assert prediction.forecasts["car"].method == ForecastMethod.LANERCNN

    request = scene.to_request()
    request.request_id = "py-request-2"
    assert isinstance(request, pb.PredictRequest)
    assert client.predict(request).request_id == "py-request-2"


def test_forecast_types_narrow_the_policy_but_cannot_widen_it(client: Client) -> None:
    walk = [State(t=0.1 * i, x=-13.0 + 0.05 * i, y=-8.0 + 0.12 * i) for i in range(20)]
    drive = [State(t=0.1 * i, x=-55.0 + 0.8 * i, y=-1.45, heading=0.0) for i in range(20)]
    actors = [Actor("ped", "pedestrian", walk), Actor("car", "vehicle", drive)]
    only_people = Scene(map_id="demo_intersection", actors=actors, forecast_types=["pedestrian"])
    prediction = client.predict(only_people)
    assert list(prediction.forecasts) == ["ped"]
    assert [s.actor_id for s in prediction.skipped] == ["car"]
    assert prediction.skipped[0].reason == "ACTOR_TYPE_NOT_FORECAST"

    wider = Scene(map_id="demo_intersection", actors=actors, forecast_types=["pedestrian", "unknown"])
    with pytest.raises(LanercnnError) as raised:
        client.predict(wider)
    assert raised.value.code == grpc.StatusCode.INVALID_ARGUMENT
    assert [v.field for v in raised.value.field_violations] == ["forecast_actor_types[1]"]


def test_nan_coordinate_raises_with_field_violation(client: Client, demo_scene: dict[str, Any]) -> None:
    actor_index, state_index = 1, 3
    demo_scene["actors"][actor_index]["states"][state_index]["x"] = math.nan
    with pytest.raises(LanercnnError) as raised:
        client.predict(demo_scene)
    error = raised.value
    assert error.code == grpc.StatusCode.INVALID_ARGUMENT
    assert error.reason == "ERROR_REASON_INVALID_FIELD"
    assert error.domain == "lanercnn.v1"
    assert not error.retryable
    fields = [v.field for v in error.field_violations]
    assert f"actors[{actor_index}].states[{state_index}].x" in fields
    actor_id = demo_scene["actors"][actor_index]["id"]
    assert any(actor_id in v.description for v in error.field_violations)
    assert f"actors[{actor_index}].states[{state_index}].x" in str(error)


def test_every_violation_is_reported(client: Client, demo_scene: dict[str, Any]) -> None:
    demo_scene["actors"][0]["states"][0]["y"] = math.inf
    demo_scene["actors"][2]["id"] = demo_scene["actors"][0]["id"]  # duplicate id
    with pytest.raises(LanercnnError) as raised:
        client.predict(demo_scene)
    fields = [v.field for v in raised.value.field_violations]
    assert "actors[0].states[0].y" in fields
    assert any(f.startswith("actors[2]") for f in fields)


def test_unknown_map_is_not_found(client: Client, demo_scene: dict[str, Any]) -> None:
    demo_scene["map_id"] = "no_such_map"
    with pytest.raises(LanercnnError) as raised:
        client.predict(demo_scene)
    error = raised.value
    assert error.code == grpc.StatusCode.NOT_FOUND
    assert error.reason == "ERROR_REASON_MAP_NOT_FOUND"
    assert error.resource is not None and error.resource.resource_name == "no_such_map"


def test_bad_scene_type_is_a_client_error(client: Client) -> None:
    with pytest.raises(TypeError):
        client.predict(42)
    with pytest.raises(ValueError):
        Scene(map_id="m", actors=[Actor("a", "spaceship", [State(0, 0, 0)])]).to_request()
