"""The exception every failed call raises, with the server's rich error details.

The server sends a serialized ``google.rpc.Status`` in the
``grpc-status-details-bin`` trailer of a failed call (and inline, per tick, in
``PredictStreamResponse.status``); its details carry an ``ErrorInfo`` (the
``lanercnn.v1.ErrorReason`` name), a ``BadRequest`` for INVALID_ARGUMENT, a
``QuotaFailure`` over a limit, a ``ResourceInfo`` for NOT_FOUND and a
``RetryInfo`` when a retry is worth it (see proto/lanercnn/v1/errors.proto).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import grpc

from lanercnn_client._rpc import error_details_pb2, status_pb2

STATUS_DETAILS_KEY = "grpc-status-details-bin"
_TYPE_URL_PREFIX = "type.googleapis.com/"

_CODE_BY_VALUE: dict[int, grpc.StatusCode] = {c.value[0]: c for c in grpc.StatusCode}


def status_code(value: int) -> grpc.StatusCode:
    """The grpc.StatusCode of a numeric code (UNKNOWN for values gRPC lacks)."""
    return _CODE_BY_VALUE.get(value, grpc.StatusCode.UNKNOWN)


@dataclass(frozen=True)
class FieldViolation:
    """One malformed field: its path from the request root and what is wrong."""

    field: str
    description: str


@dataclass(frozen=True)
class QuotaViolation:
    """One exceeded limit: the ServerLimits field name and a description."""

    subject: str
    description: str


@dataclass(frozen=True)
class ResourceInfo:
    """The resource a NOT_FOUND is about."""

    resource_type: str
    resource_name: str
    description: str


class LanercnnError(Exception):
    """A call (or one PredictStream tick) that ended with a non-OK status.

    Attributes:
        code: the canonical gRPC status code.
        message: the server's developer-facing message.
        reason: ``ErrorInfo.reason`` (a ``lanercnn.v1.ErrorReason`` name such
            as ``"ERROR_REASON_INVALID_FIELD"``), or None when the status came
            without details (transport errors, CANCELLED...).
        domain: ``ErrorInfo.domain`` ("lanercnn.v1"), or None.
        metadata: ``ErrorInfo.metadata`` (e.g. ``{"map_id": ...}``).
        field_violations: the ``BadRequest`` violations, in request order.
        quota_violations: the ``QuotaFailure`` violations.
        resource: the ``ResourceInfo``, or None.
        retry_delay: ``RetryInfo.retry_delay`` in seconds, or None when the
            server did not suggest a retry.
        status: the decoded ``google.rpc.Status``, or None.
    """

    def __init__(self, code: grpc.StatusCode, message: str, status: Optional[Any] = None) -> None:
        self.code = code
        self.message = message
        self.status = status
        self.reason: Optional[str] = None
        self.domain: Optional[str] = None
        self.metadata: dict[str, str] = {}
        self.field_violations: list[FieldViolation] = []
        self.quota_violations: list[QuotaViolation] = []
        self.resource: Optional[ResourceInfo] = None
        self.retry_delay: Optional[float] = None
        if status is not None:
            self._decode_details(status)
        super().__init__(self._summary())

    # ---- construction -------------------------------------------------
    @classmethod
    def from_rpc_error(cls, error: grpc.RpcError) -> "LanercnnError":
        """Builds the exception from a failed call, decoding its details trailer."""
        code: grpc.StatusCode = error.code() if hasattr(error, "code") else grpc.StatusCode.UNKNOWN
        message: str = error.details() if hasattr(error, "details") else str(error)
        status = None
        trailers = error.trailing_metadata() if hasattr(error, "trailing_metadata") else None
        for key, value in trailers or ():
            if key == STATUS_DETAILS_KEY and isinstance(value, bytes):
                parsed = status_pb2.Status()
                try:
                    parsed.ParseFromString(value)
                except Exception:  # a corrupt trailer must not hide the real error
                    break
                status = parsed
                break
        return cls(code, message or "", status)

    @classmethod
    def from_status(cls, status: Any) -> "LanercnnError":
        """Builds the exception from a ``google.rpc.Status`` (a failed stream tick)."""
        return cls(status_code(status.code), status.message, status)

    # ---- helpers ------------------------------------------------------
    @property
    def retryable(self) -> bool:
        """True when errors.proto says a retry may succeed (RetryInfo or UNAVAILABLE)."""
        return self.retry_delay is not None or self.code == grpc.StatusCode.UNAVAILABLE

    def _decode_details(self, status: Any) -> None:
        for detail in status.details:
            type_name = detail.type_url[len(_TYPE_URL_PREFIX):] if detail.type_url.startswith(
                _TYPE_URL_PREFIX) else detail.type_url.rsplit("/", 1)[-1]
            if type_name == "google.rpc.ErrorInfo":
                info = error_details_pb2.ErrorInfo.FromString(detail.value)
                self.reason, self.domain = info.reason, info.domain
                self.metadata = dict(info.metadata)
            elif type_name == "google.rpc.BadRequest":
                bad = error_details_pb2.BadRequest.FromString(detail.value)
                self.field_violations = [FieldViolation(v.field, v.description) for v in bad.field_violations]
            elif type_name == "google.rpc.QuotaFailure":
                quota = error_details_pb2.QuotaFailure.FromString(detail.value)
                self.quota_violations = [QuotaViolation(v.subject, v.description) for v in quota.violations]
            elif type_name == "google.rpc.ResourceInfo":
                res = error_details_pb2.ResourceInfo.FromString(detail.value)
                self.resource = ResourceInfo(res.resource_type, res.resource_name, res.description)
            elif type_name == "google.rpc.RetryInfo":
                retry = error_details_pb2.RetryInfo.FromString(detail.value)
                self.retry_delay = retry.retry_delay.seconds + retry.retry_delay.nanos / 1e9
            # Unknown detail types are ignored, as google.rpc.Status asks.

    def _summary(self) -> str:
        text = f"{self.code.name}: {self.message}"
        if self.reason:
            text += f" [{self.reason}]"
        for v in self.field_violations:
            text += f"\n  {v.field or '(more)'}: {v.description}"
        for q in self.quota_violations:
            text += f"\n  limit {q.subject}: {q.description}"
        return text

    def __reduce__(self) -> tuple[Any, ...]:  # picklable (multiprocessing tools)
        return (_rebuild, (self.code.value[0], self.message,
                           self.status.SerializeToString() if self.status is not None else None))


def _rebuild(code: int, message: str, status_bytes: Optional[bytes]) -> LanercnnError:
    status = status_pb2.Status.FromString(status_bytes) if status_bytes is not None else None
    return LanercnnError(status_code(code), message, status)


__all__ = ["LanercnnError", "FieldViolation", "QuotaViolation", "ResourceInfo", "status_code",
           "STATUS_DETAILS_KEY"]
