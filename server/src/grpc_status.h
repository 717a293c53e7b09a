// The RPC edge of the error model: an RpcError as the grpc::Status a unary
// call or a stream ends with — its canonical code, its (bounded) message, and
// google.rpc.Status with every detail in the `grpc-status-details-bin`
// trailer. The only place server code turns its errors into gRPC types.
#ifndef LANERCNN_SERVER_SRC_GRPC_STATUS_H_
#define LANERCNN_SERVER_SRC_GRPC_STATUS_H_

#include "grpcpp/support/status.h"
#include "errors.h"

namespace lanercnn::server {

grpc::Status ToGrpcStatus(const RpcError& error);

// The same canonical code as gRPC's enum (the two share their numbering).
grpc::StatusCode ToGrpcCode(absl::StatusCode code);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_GRPC_STATUS_H_
