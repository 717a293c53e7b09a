"""What the client returns: forecasts as numpy arrays, maps and lanes as dataclasses.

Every result keeps the protobuf message it was made from in ``raw``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from lanercnn_client._proto import pb
from lanercnn_client.errors import LanercnnError
from lanercnn_client.scene import actor_type_name


class ForecastMethod(enum.IntEnum):
    """What produced an ActorForecast (``lanercnn.v1.ForecastMethod``)."""

    UNSPECIFIED = pb.FORECAST_METHOD_UNSPECIFIED
    #: The LaneRCNN network: K modes.
    LANERCNN = pb.FORECAST_METHOD_LANERCNN
    #: Constant velocity: one mode.
    CONSTANT_VELOCITY = pb.FORECAST_METHOD_CONSTANT_VELOCITY
    #: Constant turn rate and velocity (motorcyclists by default): one mode.
    CTRV = pb.FORECAST_METHOD_CTRV
    #: Constant velocity and fitted variations of its heading and speed
    #: (pedestrians, cyclists by default): K modes, the likeliest constant velocity.
    KINEMATIC_MULTIMODAL = pb.FORECAST_METHOD_KINEMATIC_MULTIMODAL


def _enum_suffix(enum_type: Any, value: int, prefix: str) -> str:
    """``FORECAST_SKIP_REASON_OFF_MAP`` -> ``OFF_MAP``; the number for unknown values."""
    try:
        name: str = enum_type.Name(value)
    except ValueError:
        return str(value)
    return name[len(prefix):] if name.startswith(prefix) else name


@dataclass(frozen=True)
class ActorForecast:
    """The forecast of one actor.

    Attributes:
        actor_id, actor_type: from the request (type as the scene-JSON name).
        method: the forecaster; CONSTANT_VELOCITY and CTRV give exactly one mode.
        modes: (K, T, 2) float64 array of x, y in metres (map frame).
        probabilities: (K,) probabilities, decreasing, summing to 1.
        times: (T,) seconds after the reference time (0.1 ... 3.0).
        headings: (K, T) heading of motion, radians.
    """

    actor_id: str
    actor_type: str
    method: ForecastMethod
    modes: np.ndarray
    probabilities: np.ndarray
    times: np.ndarray
    headings: np.ndarray

    @property
    def num_modes(self) -> int:
        return int(self.modes.shape[0])

    @classmethod
    def from_proto(cls, f: Any) -> "ActorForecast":
        k = len(f.modes)
        t = len(f.modes[0].waypoints) if k else 0
        xy = np.empty((k, t, 2), dtype=np.float64)
        heading = np.empty((k, t), dtype=np.float64)
        times = np.array([w.t for w in f.modes[0].waypoints], dtype=np.float64) if k else np.empty(0)
        for i, mode in enumerate(f.modes):
            if len(mode.waypoints) != t:
                raise ValueError(f"actor {f.actor_id!r}: modes have different lengths")
            xy[i] = [(w.x, w.y) for w in mode.waypoints]
            heading[i] = [w.heading for w in mode.waypoints]
        try:
            method = ForecastMethod(f.method)
        except ValueError:
            method = ForecastMethod.UNSPECIFIED
        return cls(actor_id=f.actor_id, actor_type=actor_type_name(f.actor_type), method=method,
                   modes=xy, probabilities=np.array([m.probability for m in f.modes], dtype=np.float64),
                   times=times, headings=heading)


@dataclass(frozen=True)
class SkippedActor:
    """An actor without a forecast: ``reason`` is the ForecastSkipReason name without
    its prefix (``"ACTOR_TYPE_NOT_FORECAST"``, ``"OFF_MAP"``...)."""

    actor_id: str
    reason: str
    message: str


@dataclass(frozen=True)
class Prediction:
    """The forecast of one scene (a ``PredictResponse``).

    ``forecasts`` maps actor id -> ActorForecast in request order; every actor of
    the request is in ``forecasts`` or in ``skipped``.
    """

    request_id: str
    map_id: str
    map_version: int
    reference_time_us: int
    model_name: str
    model_version: int
    #: The label the model was picked by (the request's, or the server's rule
    #: for this map); "" when a version was pinned or the default answered.
    model_label: str
    forecasts: dict[str, ActorForecast]
    skipped: list[SkippedActor]
    timings_us: dict[str, int]
    raw: Any = field(repr=False)

    @classmethod
    def from_proto(cls, r: Any) -> "Prediction":
        timings = {fd.name: int(getattr(r.timings, fd.name)) for fd in r.timings.DESCRIPTOR.fields}
        return cls(
            request_id=r.request_id, map_id=r.map_id, map_version=r.map_version,
            reference_time_us=r.reference_time_us, model_name=r.model.name,
            model_version=r.model.version, model_label=r.model_label,
            forecasts={f.actor_id: ActorForecast.from_proto(f) for f in r.forecasts},
            skipped=[SkippedActor(s.actor_id, _enum_suffix(pb.ForecastSkipReason, s.reason,
                                                           "FORECAST_SKIP_REASON_"), s.message)
                     for s in r.skipped_actors],
            timings_us=timings, raw=r)


class _Outcome:
    """An answer that carries either ``prediction`` or ``error`` (a stream tick, a batch item)."""

    prediction: Optional[Prediction]
    error: Optional[LanercnnError]

    @property
    def ok(self) -> bool:
        return self.error is None

    def result(self) -> Prediction:
        """The prediction, or raises the answer's error."""
        if self.error is not None:
            raise self.error
        assert self.prediction is not None
        return self.prediction


@dataclass(frozen=True)
class StreamResult(_Outcome):
    """The answer to one PredictStream tick: either ``prediction`` or ``error`` is set."""

    sequence: int
    request_id: str
    prediction: Optional[Prediction]
    error: Optional[LanercnnError]

    @classmethod
    def from_proto(cls, r: Any) -> "StreamResult":
        if r.HasField("status") and r.status.code != 0:
            return cls(r.sequence, r.request_id, None, LanercnnError.from_status(r.status))
        return cls(r.sequence, r.request_id, Prediction.from_proto(r.response), None)


@dataclass(frozen=True)
class BatchResult(_Outcome):
    """The answer to one request of a PredictBatch: either ``prediction`` or ``error`` is set.

    ``index`` is the request's place in the batch.
    """

    index: int
    request_id: str
    prediction: Optional[Prediction]
    error: Optional[LanercnnError]

    @classmethod
    def from_proto(cls, index: int, item: Any) -> "BatchResult":
        if item.HasField("status") and item.status.code != 0:
            return cls(index, item.request_id, None, LanercnnError.from_status(item.status))
        return cls(index, item.request_id, Prediction.from_proto(item.response), None)


@dataclass(frozen=True)
class MapInfo:
    """One stored map version. ``bounds`` is (min_x, min_y, max_x, max_y), metres."""

    map_id: str
    version: int
    lane_count: int
    segment_count: int
    bounds: tuple[float, float, float, float]
    source_format: str
    source_file_name: str
    source_sha256: str
    source_size_bytes: int
    raw: Any = field(repr=False)

    @classmethod
    def from_proto(cls, m: Any) -> "MapInfo":
        b = m.bounds
        return cls(m.map_id, m.version, m.stats.lane_count, m.stats.segment_count,
                   (b.min_x, b.min_y, b.max_x, b.max_y),
                   _enum_suffix(pb.MapFormat, m.source_format, "MAP_FORMAT_"), m.source_file_name,
                   m.source_sha256, m.source_size_bytes, m)


@dataclass(frozen=True)
class IngestResult:
    """The summary of a committed IngestMap."""

    map_id: str
    version: int
    previous_version: int
    format: str
    lane_count: int
    segment_count: int
    relation_count: int
    warning_count: int
    warnings: list[str]
    uploaded_bytes: int
    sha256: str
    map: MapInfo
    raw: Any = field(repr=False)
    #: Older versions of this map id the ingest pruned (beyond the server's
    #: keep_map_versions), newest first.
    pruned_versions: list[int] = field(default_factory=list)

    @classmethod
    def from_proto(cls, r: Any) -> "IngestResult":
        return cls(r.map_id, r.version, r.previous_version,
                   _enum_suffix(pb.MapFormat, r.format, "MAP_FORMAT_"), r.lane_count, r.segment_count,
                   r.relation_count, r.warning_count, list(r.warnings), r.uploaded_bytes, r.sha256,
                   MapInfo.from_proto(r.map), r, [int(v) for v in r.pruned_versions])


@dataclass(frozen=True)
class Lane:
    """One lane: polylines as (N, 2) arrays in metres (boundaries empty unless asked for)."""

    lane_id: int
    source_id: str
    centerline: np.ndarray
    left_boundary: np.ndarray
    right_boundary: np.ndarray
    length: float
    is_intersection: bool
    successors: list[int]
    raw: Any = field(repr=False)

    @classmethod
    def from_proto(cls, lane: Any) -> "Lane":
        def poly(points: Any) -> np.ndarray:
            return np.array([(p.x, p.y) for p in points], dtype=np.float64).reshape(-1, 2)

        return cls(lane.lane_id, lane.source_id, poly(lane.centerline), poly(lane.left_boundary),
                   poly(lane.right_boundary), lane.length, lane.attributes.is_intersection,
                   [s.lane_id for s in lane.successors], lane)


__all__ = ["ForecastMethod", "ActorForecast", "SkippedActor", "Prediction", "StreamResult",
           "MapInfo", "IngestResult", "Lane"]
