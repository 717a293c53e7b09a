"""The ``google.rpc`` messages (Status and the error details) this package uses.

They are taken from googleapis-common-protos (``google.rpc.status_pb2``,
``google.rpc.error_details_pb2``) whenever it is installed, so that a process
that also loads grpcio-status / googleapis-common-protos has exactly one
``google/rpc/status.proto`` in the protobuf descriptor pool.

Debian 12 packages neither googleapis-common-protos nor grpcio-status, so when
the import fails this module falls back to modules generated at build time
from the project's own ``proto/google/rpc/*.proto``: same file names, package,
message names and field numbers as upstream (checked by
tests/test_rpc_compat.py), restricted to what the server sends. The fallback
is only loaded when upstream cannot be imported, so the two are never both in
one descriptor pool.
"""

from __future__ import annotations

try:
    from google.rpc import error_details_pb2, status_pb2

    SOURCE = "googleapis-common-protos"
except ImportError:  # pragma: no cover - depends on the installation
    from lanercnn_client._gen.google.rpc import error_details_pb2, status_pb2  # type: ignore[no-redef]

    SOURCE = "bundled"

__all__ = ["status_pb2", "error_details_pb2", "SOURCE"]
