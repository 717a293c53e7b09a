#include "absl/strings/str_format.h"
#include "google/protobuf/util/time_util.h"
#include "services.h"

namespace lanercnn::server {
namespace {
using Clock = std::chrono::steady_clock;
}  // namespace

void AdminService::FillStatus(ServerCore& core, bool include_maps, v1::ServerStatus& s) {
  s.set_state(core.state());
  s.set_server_version(ServerVersion());
  if (const ModelPtr m = core.models().Current()) *s.mutable_model() = m->info;
  if (const ModelSetPtr set = core.models().Served()) {
    for (const auto& [version, model] : set->versions) {
      v1::ServedModel* served = s.add_served_models();
      *served->mutable_model() = model->info;
      for (const std::string& label : set->LabelsOf(version)) served->add_labels(label);
      served->set_is_default(version == set->default_version);
    }
  }
  s.set_last_reload_result(core.models().last_reload_result());
  *s.mutable_start_time() = core.start_time();
  *s.mutable_uptime() = google::protobuf::util::TimeUtil::NanosecondsToDuration(
      std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - core.start_steady())
          .count());
  if (core.loaded()) {
    std::vector<v1::MapInfo> maps;
    int64_t count = 0;
    if (core.maps().All(include_maps ? 1000 : 0, maps, count).ok()) {
      s.set_map_count(count);
      for (v1::MapInfo& m : maps) *s.add_maps() = std::move(m);
    }
  }
  s.set_map_refresh_interval_seconds(core.config().map_refresh_interval_seconds);
  s.set_keep_map_versions(core.config().keep_map_versions);
  *s.mutable_limits() = ToProto(core.config().limits);
  *s.mutable_forecast_policy() = ToProto(core.config().forecast_policy);
  for (const MapModelRule& rule : core.config().map_models) *s.add_map_models() = ToProto(rule);
  s.set_auth_required_for_writes(core.auth().token_required());
  s.set_read_only(core.auth().read_only());
  s.set_requests_in_flight(core.in_flight.load());
  s.set_open_streams(core.open_streams.load());
  if (core.loaded()) s.set_queue_depth(core.predict_pool().queued());
  for (const auto& [name, m] : core.stats().Methods()) {
    const int64_t calls = m->total();
    if (calls == 0) continue;
    v1::MethodStats* out = s.add_method_stats();
    out->set_method(name);
    out->set_calls(calls);
    for (int code = 0; code <= 16; ++code) {
      if (m->calls(code) == 0) continue;
      v1::StatusCodeCount* c = out->add_by_code();
      c->set_code(StatusCodeName(code));
      c->set_count(m->calls(code));
    }
    out->set_latency_p50_seconds(m->Quantile(0.5));
    out->set_latency_p90_seconds(m->Quantile(0.9));
    out->set_latency_p99_seconds(m->Quantile(0.99));
    out->set_latency_mean_seconds(m->sum_seconds() / static_cast<double>(calls));
    for (double b : kLatencyBuckets) out->add_latency_bucket_upper_bounds(b);
    for (int64_t n : m->Buckets()) out->add_latency_bucket_counts(n);
  }
}

grpc::ServerUnaryReactor* AdminService::ReloadModel(grpc::CallbackServerContext* context,
                                                    const grpc::ByteBuffer* request,
                                                    grpc::ByteBuffer* response) {
  return StartUnary<v1::ReloadModelRequest, v1::ReloadModelResponse>(
      core_, "ReloadModel", request, response,
      [this, context](ReloadCall* call, Clock::time_point received) {
        ServeReload(context, call, received);
      });
}

void AdminService::ServeReload(grpc::CallbackServerContext* context, ReloadCall* call,
                               Clock::time_point received) {
  const v1::ReloadModelRequest* request = &call->request;
  v1::ReloadModelResponse* response = &call->response;
  if (core_.state() == v1::SERVING_STATE_DRAINING) {
    FinishUnary(core_, call, "ReloadModel", received,
                Unavailable(v1::ERROR_REASON_DRAINING, "the server is draining", 0.1));
    return;
  }
  // The token applies as for map writes; read_only is about the map store, so
  // a read-only replica may still reload its model.
  const WriteAuthorizer token_only(core_.config().auth_token, false);
  if (RpcError e = token_only.Check(context->client_metadata()); !e.ok()) {
    FinishUnary(core_, call, "ReloadModel", received, e);
    return;
  }
  if (!core_.loaded()) {
    FinishUnary(core_, call, "ReloadModel", received, core_.CheckAccepting());
    return;
  }
  std::optional<int64_t> version;
  if (request->has_version()) version = request->version();
  const bool queued = core_.map_pool().TrySubmit([this, call, response, received, version] {
    ModelRegistry::ReloadOutcome out = core_.models().Reload(version);
    if (out.error.ok()) *response = out.response;
    LogFields f;
    if (out.error.ok()) {
      f.Add("model_version", static_cast<int64_t>(out.response.model().version()))
          .Add("weights_sha256", out.response.model().weights_sha256());
    }
    FinishUnary(core_, call, "ReloadModel", received, out.error, f);
  });
  if (!queued) {
    FinishUnary(core_, call, "ReloadModel", received,
                Unavailable(v1::ERROR_REASON_DRAINING, "the server is shutting down", 0.1));
  }
}

grpc::ServerUnaryReactor* AdminService::GetServerStatus(grpc::CallbackServerContext*,
                                                        const grpc::ByteBuffer* request,
                                                        grpc::ByteBuffer* response) {
  using StatusCall = TypedUnaryCall<v1::GetServerStatusRequest, v1::ServerStatus>;
  return StartUnary<v1::GetServerStatusRequest, v1::ServerStatus>(
      core_, "GetServerStatus", request, response,
      [this](StatusCall* call, Clock::time_point received) {
        FillStatus(core_, call->request.include_maps(), call->response);
        FinishUnary(core_, call, "GetServerStatus", received, RpcError{});
      });
}

}  // namespace lanercnn::server
