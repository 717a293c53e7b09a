"""Messages of the standard ``grpc.health.v1.Health`` service.

Built in a private descriptor pool (not the default one), so they can never
clash with grpcio-health-checking's ``grpc_health.v1.health_pb2`` when a
process loads both. Only the two messages of ``Health.Check`` are defined:
``HealthCheckRequest {string service = 1;}`` and
``HealthCheckResponse {ServingStatus status = 1;}``.
"""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

CHECK_METHOD = "/grpc.health.v1.Health/Check"

#: HealthCheckResponse.ServingStatus values.
SERVING_STATUS: dict[int, str] = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}


def _build() -> tuple[Any, Any]:
    f = descriptor_pb2.FileDescriptorProto(name="lanercnn_client/private/health.proto",
                                           package="grpc.health.v1", syntax="proto3")
    request = f.message_type.add(name="HealthCheckRequest")
    request.field.add(name="service", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_STRING,
                      label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
    response = f.message_type.add(name="HealthCheckResponse")
    status_enum = response.enum_type.add(name="ServingStatus")
    for number, name in SERVING_STATUS.items():
        status_enum.value.add(name=name, number=number)
    response.field.add(name="status", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_ENUM,
                       type_name=".grpc.health.v1.HealthCheckResponse.ServingStatus",
                       label=descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(f)
    get_class = getattr(message_factory, "GetMessageClass", None)  # protobuf >= 4.22
    classes = []
    for name in ("grpc.health.v1.HealthCheckRequest", "grpc.health.v1.HealthCheckResponse"):
        desc = pool.FindMessageTypeByName(name)
        classes.append(get_class(desc) if get_class else message_factory.MessageFactory(pool).GetPrototype(desc))
    return classes[0], classes[1]


HealthCheckRequest, HealthCheckResponse = _build()

__all__ = ["HealthCheckRequest", "HealthCheckResponse", "CHECK_METHOD", "SERVING_STATUS"]
