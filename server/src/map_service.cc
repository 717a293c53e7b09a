#include "absl/strings/str_format.h"
#include "lanercnn/server/services.h"

namespace lanercnn::server {
namespace {

using Clock = std::chrono::steady_clock;

// Runs `work` on the map pool and finishes the unary call with its result.
template <typename Work>
void RunMapCall(ServerCore& core, grpc::ServerUnaryReactor* reactor, const char* method,
                Clock::time_point received, LogFields fields, Work work) {
  const bool queued = core.map_pool().TrySubmit([&core, reactor, method, received, fields, work] {
    RpcError e = work();
    FinishUnary(core, reactor, method, received, e, fields);
  });
  if (!queued) {
    FinishUnary(core, reactor, method, received,
                Unavailable(v1::ERROR_REASON_DRAINING, "the server is shutting down", 0.1), fields);
  }
}

// Whether a call changes the store: writes need the auth token.
enum class Access { kRead, kWrite };

// The shared shape of the unary map calls: admission, authorisation for
// writes, then `work` on the map pool. `map_id` is logged when non-empty.
template <typename Work>
grpc::ServerUnaryReactor* StartMapCall(ServerCore& core, grpc::CallbackServerContext* context,
                                       const char* method, const std::string& map_id, Access access,
                                       Work work) {
  const auto received = Clock::now();
  core.busy_calls.fetch_add(1);
  auto* reactor = context->DefaultReactor();
  LogFields f;
  if (!map_id.empty()) f.Add("map_id", map_id);
  RpcError e = core.CheckAccepting();
  if (e.ok() && access == Access::kWrite) e = core.auth().Check(context->client_metadata());
  if (!e.ok()) {
    FinishUnary(core, reactor, method, received, e, f);
    return reactor;
  }
  RunMapCall(core, reactor, method, received, f, std::move(work));
  return reactor;
}

// One IngestMap call: the upload is checked message by message; after the
// half-close the import and the commit run on the map pool.
class IngestReactor final : public grpc::ServerReadReactor<v1::IngestMapRequest> {
 public:
  IngestReactor(ServerCore& core, grpc::CallbackServerContext* context,
                v1::IngestMapResponse* response)
      : core_(core), context_(context), response_(response), received_(Clock::now()) {
    core_.busy_calls.fetch_add(1);
    if (RpcError e = core_.CheckAccepting(); !e.ok()) {
      Done(e);
      return;
    }
    // Authorisation before any upload byte is read.
    if (RpcError e = core_.auth().Check(context->client_metadata()); !e.ok()) {
      Done(e);
      return;
    }
    upload_ = std::make_unique<MapOps::Upload>(core_.maps());
    StartRead(&message_);
  }

  void OnReadDone(bool ok) override {
    if (ok) {
      if (RpcError e = upload_->Add(message_); !e.ok()) {
        Done(e);
        return;
      }
      message_.Clear();
      StartRead(&message_);
      return;
    }
    if (context_->IsCancelled()) {
      Done(Cancelled());
      return;
    }
    grpc::CallbackServerContext* context = context_;
    const auto deadline = SteadyDeadline(context->deadline());
    const bool queued = core_.map_pool().TrySubmit([this, context, deadline] {
      v1::IngestMapResponse response;
      RpcError e = upload_->Commit(
          [context, deadline]() -> RpcError {
            if (Clock::now() >= deadline) return DeadlineExceeded("the commit");
            if (context->IsCancelled()) return Cancelled();
            return RpcError{};
          },
          response);
      if (e.ok()) *response_ = std::move(response);
      Done(e);
    });
    if (!queued) Done(Unavailable(v1::ERROR_REASON_DRAINING, "the server is shutting down", 0.1));
  }

  void OnDone() override {
    core_.busy_calls.fetch_sub(1);
    delete this;
  }

 private:
  void Done(const RpcError& e) {
    const double seconds = std::chrono::duration<double>(Clock::now() - received_).count();
    core_.stats().Method("IngestMap").Record(static_cast<int>(e.code), seconds);
    LogFields f;
    f.Add("method", "IngestMap")
        .Add("code", StatusCodeName(static_cast<int>(e.code)))
        .Add("total_us", static_cast<int64_t>(seconds * 1e6));
    if (e.ok()) {
      f.Add("map_id", response_->map_id())
          .Add("version", static_cast<int64_t>(response_->version()))
          .Add("lanes", static_cast<int64_t>(response_->lane_count()))
          .Add("bytes", static_cast<int64_t>(response_->uploaded_bytes()));
    } else {
      f.Add("error", e.message);
    }
    LogEvent(e.ok() ? LogLevel::kInfo : LogLevel::kWarn, "rpc", f);
    Finish(e.ToGrpcStatus());
  }

  ServerCore& core_;
  grpc::CallbackServerContext* context_;
  v1::IngestMapResponse* response_;
  Clock::time_point received_;
  std::unique_ptr<MapOps::Upload> upload_;
  v1::IngestMapRequest message_;
};

}  // namespace

grpc::ServerReadReactor<v1::IngestMapRequest>* MapServiceImpl::IngestMap(
    grpc::CallbackServerContext* context, v1::IngestMapResponse* response) {
  return new IngestReactor(core_, context, response);
}

grpc::ServerUnaryReactor* MapServiceImpl::ListMaps(grpc::CallbackServerContext* context,
                                                   const v1::ListMapsRequest* request,
                                                   v1::ListMapsResponse* response) {
  return StartMapCall(core_, context, "ListMaps", "", Access::kRead,
                      [this, request, response] { return core_.maps().List(*request, *response); });
}

grpc::ServerUnaryReactor* MapServiceImpl::GetMap(grpc::CallbackServerContext* context,
                                                 const v1::GetMapRequest* request,
                                                 v1::MapInfo* response) {
  return StartMapCall(core_, context, "GetMap", request->map_id(), Access::kRead,
                      [this, request, response] { return core_.maps().Get(*request, *response); });
}

grpc::ServerUnaryReactor* MapServiceImpl::DeleteMap(grpc::CallbackServerContext* context,
                                                    const v1::DeleteMapRequest* request,
                                                    v1::DeleteMapResponse* response) {
  return StartMapCall(
      core_, context, "DeleteMap", request->map_id(), Access::kWrite,
      [this, request, response] { return core_.maps().Delete(*request, *response); });
}

grpc::ServerUnaryReactor* MapServiceImpl::QueryLanes(grpc::CallbackServerContext* context,
                                                     const v1::QueryLanesRequest* request,
                                                     v1::QueryLanesResponse* response) {
  return StartMapCall(
      core_, context, "QueryLanes", request->map_id(), Access::kRead,
      [this, request, response] { return core_.maps().Query(*request, *response); });
}

}  // namespace lanercnn::server
