"""The client: one gRPC channel to a lanercnn-server and typed helpers per service."""

from __future__ import annotations

import builtins
import hashlib
import os
import time
from os import PathLike
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Optional, Sequence, TypeVar, Union

import grpc

from lanercnn_client import _health
from lanercnn_client._proto import (
    admin_pb2_grpc,
    forecaster_pb2_grpc,
    map_service_pb2_grpc,
    pb,
)
from lanercnn_client.errors import LanercnnError
from lanercnn_client.results import (BatchResult, IngestResult, Lane, MapInfo, Prediction,
                                     StreamResult)
from lanercnn_client.scene import SceneLike, to_request

T = TypeVar("T")

#: The API asks clients to accept responses of at least 16 MiB (forecaster.proto).
DEFAULT_MAX_RECEIVE_BYTES = 64 * 1024 * 1024
#: IngestMap chunk size; the API recommends 64 KiB to 1 MiB.
DEFAULT_CHUNK_BYTES = 256 * 1024
#: Deadline of an IngestMap call when none is given: a large map imports for minutes.
DEFAULT_INGEST_TIMEOUT = 600.0


def map_id_from_path(path: Union[str, PathLike[str]]) -> str:
    """The map id ``lanercnn-map ingest`` gives a file: its name without directories,
    ``.gz``, one further extension and CommonRoad's ``.cr`` (mapdb::FileStem)."""
    name = Path(path).name
    if name.endswith(".gz"):
        name = name[: -len(".gz")]
    stem, dot, _ = name.rpartition(".")
    if dot and stem:
        name = stem
    if name.endswith(".cr"):
        name = name[: -len(".cr")]
    return name


def map_format_value(fmt: Union[None, str, int]) -> int:
    """MapFormat value of None (detect), a name ("lanelet2_osm", "MAP_FORMAT_...") or a number."""
    if fmt is None:
        return int(pb.MAP_FORMAT_UNSPECIFIED)
    if isinstance(fmt, int):
        return fmt
    name = fmt.strip().upper()
    if not name.startswith("MAP_FORMAT_"):
        name = "MAP_FORMAT_" + name
    try:
        return int(pb.MapFormat.Value(name))
    except ValueError:
        known = [n[len("MAP_FORMAT_"):].lower() for n in pb.MapFormat.keys()][1:]
        raise ValueError(f"unknown map format {fmt!r}; use one of {known}") from None


class Client:
    """A connection to one lanercnn-server (or a load balancer in front of several).

    Args:
        target: any gRPC target, e.g. ``"127.0.0.1:50051"`` or ``"dns:///svc:50051"``.
        token: bearer token for writes (IngestMap, DeleteMap, ReloadModel) when
            the server has one; reads never send it.
        timeout: deadline of each unary call, seconds (gRPC has none by default).
        credentials: ``grpc.ssl_channel_credentials(...)`` for TLS; None: plaintext.
        options: extra gRPC channel options.

    Use it as a context manager, or call :meth:`close`.
    """

    def __init__(self, target: str, token: Optional[str] = None, timeout: float = 10.0, *,
                 credentials: Optional[grpc.ChannelCredentials] = None,
                 options: Sequence[tuple[str, Any]] = ()) -> None:
        opts = [("grpc.max_receive_message_length", DEFAULT_MAX_RECEIVE_BYTES), *options]
        self.target = target
        self.timeout = timeout
        self._token = token
        self._channel = (grpc.secure_channel(target, credentials, opts) if credentials is not None
                         else grpc.insecure_channel(target, opts))
        self._forecaster = forecaster_pb2_grpc.ForecasterStub(self._channel)
        self._admin = admin_pb2_grpc.AdminStub(self._channel)
        self._map_service = map_service_pb2_grpc.MapServiceStub(self._channel)
        self._health_check = self._channel.unary_unary(
            _health.CHECK_METHOD,
            request_serializer=_health.HealthCheckRequest.SerializeToString,
            response_deserializer=_health.HealthCheckResponse.FromString)
        #: MapService calls: ingest, list, get, delete, query_lanes.
        self.maps = Maps(self)

    # ---- lifecycle ----------------------------------------------------
    def close(self) -> None:
        """Closes the channel; calls in flight are cancelled."""
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- plumbing -----------------------------------------------------
    def _write_metadata(self) -> Optional[list[tuple[str, str]]]:
        return [("authorization", f"Bearer {self._token}")] if self._token else None

    def _unary(self, method: Callable[..., T], request: Any, timeout: Optional[float],
               write: bool = False) -> T:
        try:
            return method(request, timeout=self.timeout if timeout is None else timeout,
                          metadata=self._write_metadata() if write else None)
        except grpc.RpcError as e:
            raise LanercnnError.from_rpc_error(e) from None

    # ---- Forecaster ---------------------------------------------------
    def predict(self, scene: SceneLike, *, num_modes: Optional[int] = None,
                targets: Optional[Sequence[str]] = None, map_version: Optional[int] = None,
                timeout: Optional[float] = None) -> Prediction:
        """Forecasts one scene (Forecaster.Predict).

        ``scene`` is a :class:`~lanercnn_client.scene.Scene`, a scene-JSON dict
        or a ``PredictRequest``; ``num_modes`` and ``targets`` override the
        scene's; ``map_version`` pins a held version of the scene's map (see
        :meth:`Maps.versions`). Raises :class:`LanercnnError` on any non-OK status.
        """
        request = self._prepare(scene, num_modes, targets, map_version)
        return Prediction.from_proto(self._unary(self._forecaster.Predict, request, timeout))

    def predict_stream(self, ticks: Iterable[SceneLike], *, num_modes: Optional[int] = None,
                       timeout: Optional[float] = None) -> Iterator[StreamResult]:
        """Forecasts a sequence of scenes on one PredictStream.

        Yields one :class:`StreamResult` per tick, in order; a tick that failed
        (bad input, its timeout_ms passed...) has ``error`` set and the stream
        goes on. ``ticks`` is consumed lazily by gRPC (the server reads at most
        ServerLimits.max_pending_stream_ticks ahead), so a generator that
        sleeps between ticks paces the stream. ``timeout`` is the deadline of
        the whole stream (default none). A broken stream raises
        :class:`LanercnnError`; leaving the loop early cancels the stream.
        """
        def requests() -> Iterator[Any]:
            for tick in ticks:
                yield self._prepare(tick, num_modes, None)

        try:
            call = self._forecaster.PredictStream(requests(), timeout=timeout)
        except grpc.RpcError as e:  # pragma: no cover - start-up failures arrive when iterating
            raise LanercnnError.from_rpc_error(e) from None
        try:
            for response in call:
                yield StreamResult.from_proto(response)
        except grpc.RpcError as e:
            raise LanercnnError.from_rpc_error(e) from None
        finally:
            call.cancel()  # no-op once the stream ended with OK

    def predict_batch(self, scenes: Iterable[SceneLike], *, num_modes: Optional[int] = None,
                      timeout: Optional[float] = None) -> list[BatchResult]:
        """Forecasts many scenes in one Forecaster.PredictBatch call.

        Returns one :class:`BatchResult` per scene, in order; a scene that
        failed (bad input, unknown map, model version not served...) has
        ``error`` set and the others are answered. The server runs the items
        on its free workers at once. ``timeout`` covers the whole batch.
        Raises :class:`LanercnnError` when the call itself fails (over
        ServerLimits.max_batch_items / max_batch_actors, queue full, draining).
        """
        request = pb.PredictBatchRequest()
        request.requests.extend(self._prepare(s, num_modes, None) for s in scenes)
        response = self._unary(self._forecaster.PredictBatch, request, timeout)
        return [BatchResult.from_proto(i, item) for i, item in enumerate(response.items)]

    @staticmethod
    def _prepare(scene: SceneLike, num_modes: Optional[int],
                 targets: Optional[Sequence[str]], map_version: Optional[int] = None) -> Any:
        request = to_request(scene)
        if num_modes is not None or targets is not None or map_version is not None:
            request = type(request).FromString(request.SerializeToString())  # do not edit the caller's
            if num_modes is not None:
                request.num_modes = num_modes
            if map_version is not None:
                request.map_version = map_version
            if targets is not None:
                del request.target_actor_ids[:]
                request.target_actor_ids.extend(targets)
        return request

    # ---- health and admin ---------------------------------------------
    def health(self, service: str = "", timeout: Optional[float] = None) -> str:
        """grpc.health.v1 Check: "SERVING", "NOT_SERVING", "UNKNOWN" or "SERVICE_UNKNOWN".

        ``service`` "" is the whole server; "lanercnn.v1.Forecaster" the forecaster.
        """
        response = self._unary(self._health_check, _health.HealthCheckRequest(service=service), timeout)
        return _health.SERVING_STATUS.get(response.status, str(response.status))

    def wait_until_serving(self, timeout: float = 120.0, service: str = "",
                           poll_interval: float = 0.25) -> None:
        """Polls health until SERVING; raises TimeoutError after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        last = "no answer"
        while True:
            try:
                last = self.health(service, timeout=max(0.1, min(2.0, deadline - time.monotonic())))
                if last == "SERVING":
                    return
            except LanercnnError as e:
                last = e.code.name
            if time.monotonic() >= deadline:
                raise TimeoutError(f"{self.target} not SERVING after {timeout:.0f} s (last: {last})")
            time.sleep(poll_interval)

    def server_status(self, include_maps: bool = False, timeout: Optional[float] = None) -> Any:
        """Admin.GetServerStatus: the ``lanercnn.v1.ServerStatus`` message."""
        return self._unary(self._admin.GetServerStatus,
                           pb.GetServerStatusRequest(include_maps=include_maps), timeout)


class Maps:
    """MapService: ``client.maps.ingest(...)``, ``.list()``, ``.versions()``, ``.get()``,
    ``.delete()``, ``.query_lanes()``.

    The server holds the newest few versions of each map id side by side (its
    ``keep_map_versions``, ``server_status().keep_map_versions``); reads take
    an optional ``version`` / ``map_version`` and default to the latest. A
    version that is no longer held raises :class:`LanercnnError` with
    ``reason == "ERROR_REASON_MAP_VERSION_UNAVAILABLE"`` and
    ``metadata["held_versions"]`` (e.g. ``"7,6,5"``).
    """

    def __init__(self, client: Client) -> None:
        self._client = client

    def ingest(self, path: Union[str, PathLike[str]], map_id: Optional[str] = None,
               format: Union[None, str, int] = None, *, origin: Optional[tuple[float, float]] = None,
               expected_version: Optional[int] = None, chunk_size: int = DEFAULT_CHUNK_BYTES,
               timeout: Optional[float] = None) -> IngestResult:
        """Uploads a map file (IngestMap) and returns the new version's summary.

        The file is sent as it is on disk (a ``.gz`` stays compressed; the
        server inflates it) in ``chunk_size`` chunks, after a header with its
        size and SHA-256 so that a truncated upload is detected. ``map_id``
        defaults to the file name without extensions; ``format`` (e.g.
        ``"lanelet2_osm"``) to detection; ``origin`` is (lat, lon) for Lanelet2.
        Needs the client's token when the server has one.
        """
        file = Path(path)
        digest = hashlib.sha256()
        size = 0
        with file.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
                size += len(block)
        header = pb.IngestMapHeader(map_id=map_id or map_id_from_path(file), file_name=file.name,
                                    format=map_format_value(format), total_size=size,
                                    sha256=digest.hexdigest())
        if origin is not None:
            header.options.origin_lat, header.options.origin_lon = origin
        if expected_version is not None:
            header.expected_version = expected_version

        def messages() -> Iterator[Any]:
            yield pb.IngestMapRequest(header=header)
            with file.open("rb") as f:
                for chunk in iter(lambda: f.read(chunk_size), b""):
                    yield pb.IngestMapRequest(chunk=chunk)

        response = self._client._unary(self._client._map_service.IngestMap, messages(),
                                       DEFAULT_INGEST_TIMEOUT if timeout is None else timeout,
                                       write=True)
        return IngestResult.from_proto(response)

    def _pages(self, method: Callable[..., Any], request: Any, items: str,
               timeout: Optional[float]) -> builtins.list[MapInfo]:
        """Every MapInfo of a paged list call, following page tokens."""
        out: builtins.list[MapInfo] = []
        while True:
            page = self._client._unary(method, request, timeout)
            out.extend(MapInfo.from_proto(m) for m in getattr(page, items))
            if not page.next_page_token:
                return out
            request.page_token = page.next_page_token

    def list(self, timeout: Optional[float] = None) -> builtins.list[MapInfo]:
        """Every stored map (ListMaps, following page tokens), ordered by map id: the
        latest version of each."""
        return self._pages(self._client._map_service.ListMaps, pb.ListMapsRequest(), "maps",
                           timeout)

    def versions(self, map_id: str, timeout: Optional[float] = None) -> builtins.list[MapInfo]:
        """Every held version of ``map_id``, newest first (ListMapVersions, following
        page tokens). Raises NOT_FOUND when the id has none."""
        return self._pages(self._client._map_service.ListMapVersions,
                           pb.ListMapVersionsRequest(map_id=map_id), "versions", timeout)

    def get(self, map_id: str, version: Optional[int] = None,
            timeout: Optional[float] = None) -> MapInfo:
        """One map version's metadata (GetMap); ``version`` None: the latest."""
        request = pb.GetMapRequest(map_id=map_id)
        if version is not None:
            request.version = version
        return MapInfo.from_proto(self._client._unary(self._client._map_service.GetMap, request,
                                                      timeout))

    def delete(self, map_id: str, expected_version: Optional[int] = None,
               version: Optional[int] = None, timeout: Optional[float] = None) -> int:
        """Deletes a map (DeleteMap): every held version, or only ``version``; returns
        the newest version deleted. Needs the token."""
        request = pb.DeleteMapRequest(map_id=map_id)
        if expected_version is not None:
            request.expected_version = expected_version
        if version is not None:
            request.version = version
        response = self._client._unary(self._client._map_service.DeleteMap, request, timeout, write=True)
        return int(response.deleted_version)

    def query_lanes(self, map_id: str, *, bbox: Optional[tuple[float, float, float, float]] = None,
                    center: Optional[tuple[float, float]] = None, radius: Optional[float] = None,
                    include_boundaries: bool = False, map_version: Optional[int] = None,
                    timeout: Optional[float] = None) -> builtins.list[Lane]:
        """Lanes in ``bbox`` = (min_x, min_y, max_x, max_y) or in the disc
        (``center``, ``radius``), following page tokens (QueryLanes)."""
        if (bbox is None) == (center is None):
            raise ValueError("give either bbox or center and radius")
        request = pb.QueryLanesRequest(map_id=map_id, include_boundaries=include_boundaries)
        if bbox is not None:
            request.bbox.min_x, request.bbox.min_y, request.bbox.max_x, request.bbox.max_y = bbox
        else:
            if radius is None:
                raise ValueError("a circle query needs a radius")
            assert center is not None
            request.circle.center.x, request.circle.center.y = center
            request.circle.radius = radius
        if map_version is not None:
            request.map_version = map_version
        lanes: builtins.list[Lane] = []
        while True:
            page = self._client._unary(self._client._map_service.QueryLanes, request, timeout)
            lanes.extend(Lane.from_proto(lane) for lane in page.lanes)
            if not page.next_page_token:
                return lanes
            request.page_token = page.next_page_token


def default_target() -> str:
    """``$LANERCNN_SERVER`` or 127.0.0.1:50051, as lanercnn-client uses."""
    return os.environ.get("LANERCNN_SERVER", "127.0.0.1:50051")


__all__ = ["Client", "Maps", "map_id_from_path", "map_format_value", "default_target"]
