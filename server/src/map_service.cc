#include "absl/strings/str_format.h"
#include "grpc_status.h"
#include "services.h"

namespace lanercnn::server {
namespace {

using Clock = std::chrono::steady_clock;

// Runs `work` on the map pool and finishes the unary call with its result.
// Whether a call changes the store: writes need the auth token, and run on
// the write pool.
enum class Access { kRead, kWrite };

template <typename Work>
void RunMapCall(ServerCore& core, UnaryCall* call, const char* method, Clock::time_point received,
                Access access, LogFields fields, Work work) {
  WorkerPool& pool = access == Access::kWrite ? core.map_pool() : core.map_read_pool();
  const bool queued = pool.TrySubmit([&core, call, method, received, fields, work] {
    RpcError e = work();
    FinishUnary(core, call, method, received, e, fields);
  });
  if (!queued) {
    FinishUnary(core, call, method, received,
                Unavailable(v1::ERROR_REASON_DRAINING, "the server is shutting down", 0.1), fields);
  }
}

// The shared shape of the unary map calls: parsing, admission, authorisation
// for writes, then `work(request, response)` on the map pool. The request's
// `map_id` is logged when it has one.
template <typename Request, typename Response, typename Work>
grpc::ServerUnaryReactor* StartMapCall(ServerCore& core, grpc::CallbackServerContext* context,
                                       const char* method, const grpc::ByteBuffer* wire_request,
                                       grpc::ByteBuffer* wire_response, Access access, Work work) {
  return StartUnary<Request, Response>(
      core, method, wire_request, wire_response,
      [&core, context, method, access, work](TypedUnaryCall<Request, Response>* call,
                                             Clock::time_point received) {
        LogFields f;
        if constexpr (requires { call->request.map_id(); }) {
          if (!call->request.map_id().empty()) f.Add("map_id", call->request.map_id());
        }
        RpcError e = core.CheckAccepting();
        if (e.ok() && access == Access::kWrite) e = core.auth().Check(context->client_metadata());
        if (!e.ok()) {
          FinishUnary(core, call, method, received, e, f);
          return;
        }
        RunMapCall(core, call, method, received, access, f,
                   [work, call] { return work(call->request, call->response); });
      });
}

// One IngestMap call: the upload is checked message by message; after the
// half-close the import and the commit run on the map pool.
class IngestReactor final : public grpc::ServerReadReactor<grpc::ByteBuffer> {
 public:
  IngestReactor(ServerCore& core, grpc::CallbackServerContext* context,
                grpc::ByteBuffer* wire_response)
      : core_(core), context_(context), wire_response_(wire_response), received_(Clock::now()) {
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
    StartRead(&read_);
  }

  // With raw messages a failed read is only ever the end of the stream (the
  // client's half-close, a cancellation or a broken connection): a message
  // that does not parse is seen here and abandons the upload.
  void OnReadDone(bool ok) override {
    if (ok) {
      if (RpcError e = ParseMessage(read_, message_, messages_read_); !e.ok()) {
        e.message += "; the upload is abandoned and the store is unchanged";
        Done(e);
        return;
      }
      ++messages_read_;
      read_.Clear();
      if (RpcError e = upload_->Add(message_); !e.ok()) {
        Done(e);
        return;
      }
      message_.Clear();
      StartRead(&read_);
      return;
    }
    if (context_->IsCancelled()) {
      Done(core_.CancelledError());
      return;
    }
    grpc::CallbackServerContext* context = context_;
    const auto deadline = SteadyDeadline(context->deadline());
    const bool queued = core_.map_pool().TrySubmit([this, context, deadline] {
      v1::IngestMapResponse response;
      RpcError e = upload_->Commit(
          [this, context, deadline]() -> RpcError {
            if (Clock::now() >= deadline) return DeadlineExceeded("commit", "the commit");
            if (context->IsCancelled()) return core_.CancelledError();
            return RpcError{};
          },
          response);
      if (e.ok()) response_ = std::move(response);
      Done(e);
    });
    if (!queued) Done(Unavailable(v1::ERROR_REASON_DRAINING, "the server is shutting down", 0.1));
  }

  void OnDone() override {
    core_.busy_calls.fetch_sub(1);
    delete this;
  }

 private:
  void Done(const RpcError& result) {
    RpcError e = result;
    if (e.ok() && !SerializeMessage(response_, *wire_response_)) {
      e = Internal("the response could not be serialised");
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - received_).count();
    core_.stats().Method("IngestMap").Record(static_cast<int>(e.code), seconds);
    LogFields f;
    f.Add("method", "IngestMap")
        .Add("code", StatusCodeName(static_cast<int>(e.code)))
        .Add("total_us", static_cast<int64_t>(seconds * 1e6));
    if (e.ok()) {
      f.Add("map_id", response_.map_id())
          .Add("version", static_cast<int64_t>(response_.version()))
          .Add("lanes", static_cast<int64_t>(response_.lane_count()))
          .Add("bytes", static_cast<int64_t>(response_.uploaded_bytes()));
    } else {
      f.Add("error", e.message);
    }
    LogEvent(e.ok() ? LogLevel::kInfo : LogLevel::kWarn, "rpc", f);
    Finish(ToGrpcStatus(e));
  }

  ServerCore& core_;
  grpc::CallbackServerContext* context_;
  grpc::ByteBuffer* wire_response_;
  Clock::time_point received_;
  std::unique_ptr<MapOps::Upload> upload_;
  grpc::ByteBuffer read_;
  v1::IngestMapRequest message_;
  int64_t messages_read_ = 0;
  v1::IngestMapResponse response_;
};

}  // namespace

grpc::ServerReadReactor<grpc::ByteBuffer>* MapServiceImpl::IngestMap(
    grpc::CallbackServerContext* context, grpc::ByteBuffer* response) {
  return new IngestReactor(core_, context, response);
}

grpc::ServerUnaryReactor* MapServiceImpl::ListMaps(grpc::CallbackServerContext* context,
                                                   const grpc::ByteBuffer* request,
                                                   grpc::ByteBuffer* response) {
  return StartMapCall<v1::ListMapsRequest, v1::ListMapsResponse>(
      core_, context, "ListMaps", request, response, Access::kRead,
      [this](const auto& in, auto& out) { return core_.maps().List(in, out); });
}

grpc::ServerUnaryReactor* MapServiceImpl::GetMap(grpc::CallbackServerContext* context,
                                                 const grpc::ByteBuffer* request,
                                                 grpc::ByteBuffer* response) {
  return StartMapCall<v1::GetMapRequest, v1::MapInfo>(
      core_, context, "GetMap", request, response, Access::kRead,
      [this](const auto& in, auto& out) { return core_.maps().Get(in, out); });
}

grpc::ServerUnaryReactor* MapServiceImpl::DeleteMap(grpc::CallbackServerContext* context,
                                                    const grpc::ByteBuffer* request,
                                                    grpc::ByteBuffer* response) {
  return StartMapCall<v1::DeleteMapRequest, v1::DeleteMapResponse>(
      core_, context, "DeleteMap", request, response, Access::kWrite,
      [this](const auto& in, auto& out) { return core_.maps().Delete(in, out); });
}

grpc::ServerUnaryReactor* MapServiceImpl::QueryLanes(grpc::CallbackServerContext* context,
                                                     const grpc::ByteBuffer* request,
                                                     grpc::ByteBuffer* response) {
  return StartMapCall<v1::QueryLanesRequest, v1::QueryLanesResponse>(
      core_, context, "QueryLanes", request, response, Access::kRead,
      [this](const auto& in, auto& out) { return core_.maps().Query(in, out); });
}

grpc::ServerUnaryReactor* MapServiceImpl::ListMapVersions(grpc::CallbackServerContext* context,
                                                          const grpc::ByteBuffer* request,
                                                          grpc::ByteBuffer* response) {
  return StartMapCall<v1::ListMapVersionsRequest, v1::ListMapVersionsResponse>(
      core_, context, "ListMapVersions", request, response, Access::kRead,
      [this](const auto& in, auto& out) { return core_.maps().ListVersions(in, out); });
}

}  // namespace lanercnn::server
