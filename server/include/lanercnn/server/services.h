// The gRPC services (callback API): Forecaster, MapService and Admin.
//
// Reactor threads only validate and hand work to a pool: Predict and each
// PredictStream tick go to the predict pool (bounded queue: RESOURCE_EXHAUSTED
// when full), map work and model reloads to the map pool. Every call is
// counted in ServerCore::busy_calls until it finishes, so a drain can wait
// for it, and recorded in Stats with its final code and latency.
#ifndef LANERCNN_SERVER_SERVICES_H_
#define LANERCNN_SERVER_SERVICES_H_

#include <mutex>
#include <set>

#include "lanercnn/server/logging.h"
#include "lanercnn/server/server_core.h"
#include "lanercnn/v1/admin.grpc.pb.h"
#include "lanercnn/v1/forecaster.grpc.pb.h"
#include "lanercnn/v1/map_service.grpc.pb.h"

namespace lanercnn::server {

class PredictStreamReactor;

class ForecasterService final : public v1::Forecaster::CallbackService {
 public:
  explicit ForecasterService(ServerCore& core) : core_(core) {}

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* context,
                                    const v1::PredictRequest* request,
                                    v1::PredictResponse* response) override;
  grpc::ServerBidiReactor<v1::PredictRequest, v1::PredictStreamResponse>* PredictStream(
      grpc::CallbackServerContext* context) override;

  // Tells every open stream to finish after answering what it has read.
  void Drain();

  // Stream registry (the reactors call these).
  void Register(PredictStreamReactor* stream);
  void Unregister(PredictStreamReactor* stream);

 private:
  ServerCore& core_;
  std::mutex streams_mutex_;
  std::set<PredictStreamReactor*> streams_;
};

class MapServiceImpl final : public v1::MapService::CallbackService {
 public:
  explicit MapServiceImpl(ServerCore& core) : core_(core) {}

  grpc::ServerReadReactor<v1::IngestMapRequest>* IngestMap(
      grpc::CallbackServerContext* context, v1::IngestMapResponse* response) override;
  grpc::ServerUnaryReactor* ListMaps(grpc::CallbackServerContext* context,
                                     const v1::ListMapsRequest* request,
                                     v1::ListMapsResponse* response) override;
  grpc::ServerUnaryReactor* GetMap(grpc::CallbackServerContext* context,
                                   const v1::GetMapRequest* request,
                                   v1::MapInfo* response) override;
  grpc::ServerUnaryReactor* DeleteMap(grpc::CallbackServerContext* context,
                                      const v1::DeleteMapRequest* request,
                                      v1::DeleteMapResponse* response) override;
  grpc::ServerUnaryReactor* QueryLanes(grpc::CallbackServerContext* context,
                                       const v1::QueryLanesRequest* request,
                                       v1::QueryLanesResponse* response) override;

 private:
  ServerCore& core_;
};

class AdminService final : public v1::Admin::CallbackService {
 public:
  explicit AdminService(ServerCore& core) : core_(core) {}

  grpc::ServerUnaryReactor* ReloadModel(grpc::CallbackServerContext* context,
                                        const v1::ReloadModelRequest* request,
                                        v1::ReloadModelResponse* response) override;
  grpc::ServerUnaryReactor* GetServerStatus(grpc::CallbackServerContext* context,
                                            const v1::GetServerStatusRequest* request,
                                            v1::ServerStatus* response) override;

  // Fills a ServerStatus (also used by the SIGHUP path's log line).
  static void FillStatus(ServerCore& core, bool include_maps, v1::ServerStatus& status);

 private:
  ServerCore& core_;
};

// The steady-clock time of a gRPC deadline (max() when there is none).
std::chrono::steady_clock::time_point SteadyDeadline(
    std::chrono::system_clock::time_point deadline);

// Finishes a unary call: records stats, logs, releases the busy count.
void FinishUnary(ServerCore& core, grpc::ServerUnaryReactor* reactor, const char* method,
                 std::chrono::steady_clock::time_point received, const RpcError& error,
                 LogFields fields = {});

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SERVICES_H_
