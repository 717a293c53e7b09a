"""The generated LaneRCNN API modules (``lanercnn.v1``), in one place.

``pb`` is the namespace of messages and enums: ``pb.PredictRequest``,
``pb.ACTOR_TYPE_VEHICLE``, ... ``*_grpc`` hold the service stubs.
"""

from __future__ import annotations

import types

try:
    from lanercnn_client._gen.lanercnn.v1 import (
        admin_pb2,
        admin_pb2_grpc,
        common_pb2,
        errors_pb2,
        forecaster_pb2,
        forecaster_pb2_grpc,
        map_service_pb2,
        map_service_pb2_grpc,
    )
except ImportError as e:  # pragma: no cover - a checkout that was never built
    raise ImportError(
        "lanercnn_client: the generated protobuf modules are missing; install the package "
        "(pip install ./client/python) or run client/python/tools/gen_protos.py"
    ) from e

from lanercnn_client._rpc import error_details_pb2, status_pb2


def _namespace() -> types.SimpleNamespace:
    names: dict[str, object] = {}
    for module in (common_pb2, errors_pb2, forecaster_pb2, map_service_pb2, admin_pb2):
        for name in dir(module):
            if not name.startswith("_") and name != "DESCRIPTOR":
                names[name] = getattr(module, name)
    return types.SimpleNamespace(**names)


#: Every message class and enum value of package lanercnn.v1.
pb = _namespace()

__all__ = [
    "pb",
    "admin_pb2",
    "admin_pb2_grpc",
    "common_pb2",
    "errors_pb2",
    "forecaster_pb2",
    "forecaster_pb2_grpc",
    "map_service_pb2",
    "map_service_pb2_grpc",
    "status_pb2",
    "error_details_pb2",
]
