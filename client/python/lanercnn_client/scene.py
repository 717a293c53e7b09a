"""Scenes: what the client sends to Forecaster.Predict.

A scene can be given as
  * a :class:`Scene` (dataclasses below),
  * a dict in the project's scene JSON format (``"format": "lanercnn.scene.v1"``,
    docs/scenes.md; e.g. ``json.load(open("client/examples/demo_intersection_scene.json"))``),
  * or a ready ``lanercnn.v1.PredictRequest``, sent as it is.

Times in scenes are seconds (``t``) on the client's clock; the request carries
integer microseconds (``timestamp_us = round(t * 1e6)``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

from lanercnn_client._proto import pb

#: Scene JSON type strings (docs/scenes.md) -> lanercnn.v1.ActorType values.
ACTOR_TYPES: dict[str, int] = {
    "unknown": pb.ACTOR_TYPE_UNKNOWN,
    "vehicle": pb.ACTOR_TYPE_VEHICLE,
    "pedestrian": pb.ACTOR_TYPE_PEDESTRIAN,
    "cyclist": pb.ACTOR_TYPE_CYCLIST,
    "motorcyclist": pb.ACTOR_TYPE_MOTORCYCLIST,
    "bus": pb.ACTOR_TYPE_BUS,
    "truck": pb.ACTOR_TYPE_TRUCK,
}


def actor_type_value(actor_type: Union[str, int]) -> int:
    """The ActorType enum value of a type name ("vehicle", "ACTOR_TYPE_BUS") or number."""
    if isinstance(actor_type, int):
        return actor_type
    key = actor_type.strip().lower()
    if key in ACTOR_TYPES:
        return ACTOR_TYPES[key]
    try:
        return int(pb.ActorType.Value(actor_type.strip().upper()))
    except ValueError:
        raise ValueError(f"unknown actor type {actor_type!r}; use one of {sorted(ACTOR_TYPES)}") from None


def actor_type_name(value: int) -> str:
    """The scene-JSON name of an ActorType value ("vehicle"); the enum name for others."""
    for name, v in ACTOR_TYPES.items():
        if v == value:
            return name
    return pb.ActorType.Name(value) if value in pb.ActorType.values() else str(value)


def seconds_to_us(t: float) -> int:
    """Seconds to integer microseconds, rounded to the nearest."""
    return int(round(t * 1e6))


@dataclass
class State:
    """One observation: time (s), position (m), optional heading (rad) and velocity (m/s)."""

    t: float
    x: float
    y: float
    heading: Optional[float] = None
    vx: Optional[float] = None
    vy: Optional[float] = None


@dataclass
class Actor:
    """One road actor with its recent track, oldest state first."""

    id: str
    type: Union[str, int]
    states: list[State] = field(default_factory=list)
    length: Optional[float] = None
    width: Optional[float] = None


@dataclass
class Scene:
    """One scene to forecast on the stored map ``map_id``.

    ``reference_time`` (seconds) is the scene's "now"; None means the latest
    state. ``targets`` limits which actors are forecast (empty: all that
    qualify), ``forecast_types`` which actor types (empty: the server's
    policy; it can be narrowed, not widened). ``num_modes`` is K (0: the
    server default, 6).
    """

    map_id: str
    actors: list[Actor] = field(default_factory=list)
    reference_time: Optional[float] = None
    map_version: Optional[int] = None
    targets: Sequence[str] = ()
    num_modes: int = 0
    request_id: str = ""
    timeout_ms: Optional[int] = None
    forecast_types: Sequence[Union[str, int]] = ()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Scene":
        """Reads a scene in the scene JSON format (docs/scenes.md).

        Besides the format's keys (``map_id``, ``actors`` with ``id``, ``type``,
        ``length``, ``width``, ``states`` of ``t``, ``x``, ``y``, ``heading``,
        ``vx``, ``vy``), the optional request keys ``reference_time`` (s),
        ``map_version``, ``target_actor_ids``, ``num_modes``, ``request_id`` and
        ``timeout_ms`` are read. ``focal_actor_ids`` does not restrict the
        forecast (pass ``targets`` for that).
        """
        fmt = data.get("format", "lanercnn.scene.v1")
        if fmt != "lanercnn.scene.v1":
            raise ValueError(f"unsupported scene format {fmt!r} (expected 'lanercnn.scene.v1')")
        actors = []
        for a in data.get("actors", []):
            states = [
                State(t=float(s["t"]), x=float(s["x"]), y=float(s["y"]), heading=_opt(s, "heading"),
                      vx=_opt(s, "vx"), vy=_opt(s, "vy"))
                for s in a.get("states", [])
            ]
            actors.append(Actor(id=str(a["id"]), type=a.get("type", "unknown"), states=states,
                                length=_opt(a, "length"), width=_opt(a, "width")))
        timeout_ms = data.get("timeout_ms")
        return cls(map_id=str(data["map_id"]), actors=actors,
                   reference_time=_opt(data, "reference_time"),
                   map_version=None if data.get("map_version") is None else int(data["map_version"]),
                   targets=tuple(str(t) for t in data.get("target_actor_ids", ())),
                   num_modes=int(data.get("num_modes", 0)), request_id=str(data.get("request_id", "")),
                   timeout_ms=None if timeout_ms is None else int(timeout_ms))

    @classmethod
    def from_json(cls, path: Union[str, PathLike[str]]) -> "Scene":
        """Reads a scene JSON file."""
        return cls.from_dict(json.loads(Path(path).read_text(encoding="utf-8")))

    def to_request(self) -> Any:
        """The ``lanercnn.v1.PredictRequest`` of this scene (no client-side validation:
        the server checks every field and reports each problem in a BadRequest)."""
        request = pb.PredictRequest(map_id=self.map_id, num_modes=self.num_modes,
                                    request_id=self.request_id)
        if self.map_version is not None:
            request.map_version = self.map_version
        if self.reference_time is not None:
            request.reference_time_us = seconds_to_us(self.reference_time)
        if self.timeout_ms is not None:
            request.timeout_ms = self.timeout_ms
        request.target_actor_ids.extend(self.targets)
        request.forecast_actor_types.extend(actor_type_value(t) for t in self.forecast_types)
        for actor in self.actors:
            a = request.actors.add(id=actor.id, type=actor_type_value(actor.type))
            if actor.length is not None:
                a.length = actor.length
            if actor.width is not None:
                a.width = actor.width
            for s in actor.states:
                # NaN is passed through on purpose: the server reports it by field path.
                state = a.states.add(timestamp_us=seconds_to_us(s.t) if math.isfinite(s.t) else 0,
                                     x=s.x, y=s.y)
                if s.heading is not None:
                    state.heading = s.heading
                if s.vx is not None:
                    state.vx = s.vx
                if s.vy is not None:
                    state.vy = s.vy
        return request


#: What Client.predict accepts as a scene.
SceneLike = Union[Scene, Mapping[str, Any], Any]


def to_request(scene: SceneLike) -> Any:
    """Converts a Scene, a scene-JSON dict or a PredictRequest to a PredictRequest."""
    if isinstance(scene, pb.PredictRequest):
        return scene
    if isinstance(scene, Scene):
        return scene.to_request()
    if isinstance(scene, Mapping):
        return Scene.from_dict(scene).to_request()
    raise TypeError(f"cannot make a PredictRequest from {type(scene).__name__}; "
                    "pass a Scene, a scene-JSON dict or a lanercnn.v1.PredictRequest")


def _opt(d: Mapping[str, Any], key: str) -> Optional[float]:
    value = d.get(key)
    return None if value is None else float(value)


__all__ = ["Scene", "Actor", "State", "SceneLike", "to_request", "actor_type_value",
           "actor_type_name", "seconds_to_us", "ACTOR_TYPES"]
