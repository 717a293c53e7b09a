#include "grpc_status.h"

namespace lanercnn::server {

grpc::Status ToGrpcStatus(const RpcError& error) {
  if (error.ok()) return grpc::Status::OK;
  const google::rpc::Status status = error.ToRpcStatus();
  return grpc::Status(ToGrpcCode(error.code), status.message(), status.SerializeAsString());
}

grpc::StatusCode ToGrpcCode(absl::StatusCode code) {
  return static_cast<grpc::StatusCode>(static_cast<int>(code));
}

}  // namespace lanercnn::server
