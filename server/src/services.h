// The gRPC services (callback API): Forecaster, MapService and Admin.
//
// Every method is registered raw: gRPC hands over each message's bytes and
// the server parses them itself. gRPC's own parsing cannot tell a message
// that does not parse from the end of a stream (both are a failed read), and
// answers an unparseable unary request with a bare UNIMPLEMENTED; here such a
// message is INVALID_ARGUMENT with ERROR_REASON_MALFORMED_MESSAGE, counted and
// logged like any other error, and an upload that carries one is abandoned.
//
// Reactor threads only validate and hand work to a pool: Predict, each
// PredictStream tick and each PredictBatch item go to the predict pool
// (bounded queue: RESOURCE_EXHAUSTED when full), map work and model reloads to the map pool. Every call is
// counted in ServerCore::busy_calls until it finishes, so a drain can wait
// for it, and recorded in Stats with its final code and latency.
#ifndef LANERCNN_SERVER_SRC_SERVICES_H_
#define LANERCNN_SERVER_SRC_SERVICES_H_

#include <mutex>
#include <set>
#include <string>

#include "grpcpp/support/byte_buffer.h"

#include "logging.h"
#include "server_core.h"
#include "lanercnn/v1/admin.grpc.pb.h"
#include "lanercnn/v1/forecaster.grpc.pb.h"
#include "lanercnn/v1/map_service.grpc.pb.h"

namespace lanercnn::server {

class PredictStreamReactor;

// The bytes of `bytes` as one string; false when they cannot be read.
bool ByteBufferToString(const grpc::ByteBuffer& bytes, std::string& out);

// The error for a message of `type` whose `bytes` bytes do not parse.
RpcError MalformedMessage(const std::string& type, size_t bytes, int64_t message_index);

// Parses `bytes` as a `Message`; an unparseable message is INVALID_ARGUMENT
// with ERROR_REASON_MALFORMED_MESSAGE naming the type and the size.
// `message_index` (>= 0) names the message's place in a stream.
template <typename Message>
RpcError ParseMessage(const grpc::ByteBuffer& bytes, Message& message, int64_t message_index = -1) {
  std::string data;
  if (!ByteBufferToString(bytes, data) || !message.ParseFromString(data)) {
    return MalformedMessage(Message::descriptor()->full_name(), bytes.Length(), message_index);
  }
  return RpcError{};
}

// The bytes gRPC sends for `message`; false when it cannot be serialised.
template <typename Message>
bool SerializeMessage(const Message& message, grpc::ByteBuffer& out) {
  std::string data;
  if (!message.SerializeToString(&data)) return false;
  grpc::Slice slice(std::move(data));
  out = grpc::ByteBuffer(&slice, 1);
  return true;
}

// The steady-clock time of a gRPC deadline (max() when there is none).
std::chrono::steady_clock::time_point SteadyDeadline(
    std::chrono::system_clock::time_point deadline);

class UnaryCall;

// Finishes a unary call: serialises its response, records stats, logs,
// releases the busy count.
void FinishUnary(ServerCore& core, UnaryCall* call, const char* method,
                 std::chrono::steady_clock::time_point received, const RpcError& error,
                 LogFields fields = {});

// One unary call: owns its parsed request and its response until gRPC is
// done with the call. Finish it through FinishUnary, which serialises the
// response into the bytes gRPC sends.
class UnaryCall : public grpc::ServerUnaryReactor {
 public:
  void OnDone() override { delete this; }

  // Serialises the response when `error` is OK. Returns `error`, or an
  // INTERNAL error when the response cannot be serialised.
  RpcError PrepareResponse(const RpcError& error);

 protected:
  explicit UnaryCall(grpc::ByteBuffer* wire_response) : wire_response_(wire_response) {}

 private:
  virtual bool SerializeResponse(grpc::ByteBuffer& out) const = 0;

  grpc::ByteBuffer* wire_response_;
};

template <typename Request, typename Response>
class TypedUnaryCall final : public UnaryCall {
 public:
  explicit TypedUnaryCall(grpc::ByteBuffer* wire_response) : UnaryCall(wire_response) {}

  Request request;
  Response response;

 private:
  bool SerializeResponse(grpc::ByteBuffer& out) const override {
    return SerializeMessage(response, out);
  }
};

class ForecasterService final
    : public v1::Forecaster::WithRawCallbackMethod_Predict<
          v1::Forecaster::WithRawCallbackMethod_PredictStream<
              v1::Forecaster::WithRawCallbackMethod_PredictBatch<v1::Forecaster::Service>>> {
 public:
  explicit ForecasterService(ServerCore& core) : core_(core) {}

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* context,
                                    const grpc::ByteBuffer* request,
                                    grpc::ByteBuffer* response) override;
  grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* PredictStream(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* PredictBatch(grpc::CallbackServerContext* context,
                                         const grpc::ByteBuffer* request,
                                         grpc::ByteBuffer* response) override;

  // Tells every open stream to finish after answering what it has read.
  void Drain();

  // Stream registry (the reactors call these).
  void Register(PredictStreamReactor* stream);
  void Unregister(PredictStreamReactor* stream);

 private:
  using PredictCall = TypedUnaryCall<v1::PredictRequest, v1::PredictResponse>;
  void ServePredict(grpc::CallbackServerContext* context, PredictCall* call,
                    std::chrono::steady_clock::time_point received);
  using BatchCall = TypedUnaryCall<v1::PredictBatchRequest, v1::PredictBatchResponse>;
  void ServePredictBatch(grpc::CallbackServerContext* context, BatchCall* call,
                         std::chrono::steady_clock::time_point received);

  ServerCore& core_;
  std::mutex streams_mutex_;
  std::set<PredictStreamReactor*> streams_;
};

class MapServiceImpl final
    : public v1::MapService::WithRawCallbackMethod_IngestMap<
          v1::MapService::WithRawCallbackMethod_ListMaps<
              v1::MapService::WithRawCallbackMethod_GetMap<
                  v1::MapService::WithRawCallbackMethod_DeleteMap<
                      v1::MapService::WithRawCallbackMethod_QueryLanes<
                          v1::MapService::WithRawCallbackMethod_ListMapVersions<
                              v1::MapService::Service>>>>>> {
 public:
  explicit MapServiceImpl(ServerCore& core) : core_(core) {}

  grpc::ServerReadReactor<grpc::ByteBuffer>* IngestMap(grpc::CallbackServerContext* context,
                                                       grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* ListMaps(grpc::CallbackServerContext* context,
                                     const grpc::ByteBuffer* request,
                                     grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetMap(grpc::CallbackServerContext* context,
                                   const grpc::ByteBuffer* request,
                                   grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* DeleteMap(grpc::CallbackServerContext* context,
                                      const grpc::ByteBuffer* request,
                                      grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* QueryLanes(grpc::CallbackServerContext* context,
                                       const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* ListMapVersions(grpc::CallbackServerContext* context,
                                            const grpc::ByteBuffer* request,
                                            grpc::ByteBuffer* response) override;

 private:
  ServerCore& core_;
};

class AdminService final
    : public v1::Admin::WithRawCallbackMethod_ReloadModel<
          v1::Admin::WithRawCallbackMethod_GetServerStatus<v1::Admin::Service>> {
 public:
  explicit AdminService(ServerCore& core) : core_(core) {}

  grpc::ServerUnaryReactor* ReloadModel(grpc::CallbackServerContext* context,
                                        const grpc::ByteBuffer* request,
                                        grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetServerStatus(grpc::CallbackServerContext* context,
                                            const grpc::ByteBuffer* request,
                                            grpc::ByteBuffer* response) override;

  // Fills a ServerStatus (also used by the SIGHUP path's log line).
  static void FillStatus(ServerCore& core, bool include_maps, v1::ServerStatus& status);

 private:
  using ReloadCall = TypedUnaryCall<v1::ReloadModelRequest, v1::ReloadModelResponse>;
  void ServeReload(grpc::CallbackServerContext* context, ReloadCall* call,
                   std::chrono::steady_clock::time_point received);

  ServerCore& core_;
};

// Starts a unary call on `wire_request`: parses it into a new call and hands
// that to `serve`, or finishes the call with the parse error. `serve` owns the
// busy count taken here and finishes the call through FinishUnary.
template <typename Request, typename Response, typename Serve>
grpc::ServerUnaryReactor* StartUnary(ServerCore& core, const char* method,
                                     const grpc::ByteBuffer* wire_request,
                                     grpc::ByteBuffer* wire_response, Serve serve) {
  const auto received = std::chrono::steady_clock::now();
  core.busy_calls.fetch_add(1);
  auto* call = new TypedUnaryCall<Request, Response>(wire_response);
  if (RpcError e = ParseMessage(*wire_request, call->request); !e.ok()) {
    FinishUnary(core, call, method, received, e);
    return call;
  }
  serve(call, received);
  return call;
}

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_SERVICES_H_
