#include <algorithm>
#include <atomic>
#include <chrono>
#include <deque>
#include <memory>
#include <vector>

#include "absl/strings/str_format.h"
#include "grpc_status.h"
#include "services.h"
#include "validation.h"

namespace lanercnn::server {
namespace {

using Clock = std::chrono::steady_clock;

LogFields PredictFields(const std::string& request_id, const v1::PredictRequest& request,
                        const v1::PredictResponse* response, const PredictTrace& trace) {
  LogFields f;
  f.Add("request_id", request_id)
      .Add("map_id", request.map_id())
      .Add("actors", request.actors_size())
      .Add("stage", trace.stage);
  if (response != nullptr) {
    const v1::StageTimings& t = response->timings();
    f.Add("forecasts", trace.forecasts)
        .Add("skipped", trace.skipped)
        .Add("context_actors", trace.context_actors)
        .Add("roi_nodes", trace.roi_nodes)
        .Add("map_version", static_cast<int64_t>(response->map_version()))
        .Add("model_version", static_cast<int64_t>(response->model().version()))
        .Add("model_label", response->model_label())
        .Add("region_cache", trace.region_cache_hit ? "hit" : "miss")
        .Add("validation_us", static_cast<int64_t>(t.validation_us()))
        .Add("queue_us", static_cast<int64_t>(t.queue_us()))
        .Add("region_us", static_cast<int64_t>(t.region_load_us()))
        .Add("laneroi_us", static_cast<int64_t>(t.lane_roi_us()))
        .Add("features_us", static_cast<int64_t>(t.features_us()))
        .Add("network_us", static_cast<int64_t>(t.network_us()))
        .Add("decode_us", static_cast<int64_t>(t.decode_us()));
  }
  return f;
}

int64_t MicrosSince(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - t).count();
}

}  // namespace

grpc::ServerUnaryReactor* ForecasterService::Predict(grpc::CallbackServerContext* context,
                                                     const grpc::ByteBuffer* request,
                                                     grpc::ByteBuffer* response) {
  return StartUnary<v1::PredictRequest, v1::PredictResponse>(
      core_, "Predict", request, response,
      [this, context](PredictCall* call, Clock::time_point received) {
        ServePredict(context, call, received);
      });
}

void ForecasterService::ServePredict(grpc::CallbackServerContext* context, PredictCall* call,
                                     Clock::time_point received) {
  const v1::PredictRequest* request = &call->request;
  v1::PredictResponse* response = &call->response;
  const std::string request_id =
      request->request_id().empty() ? GenerateRequestId() : request->request_id();
  LogFields base;
  base.Add("request_id", request_id);
  if (RpcError e = core_.CheckAccepting(); !e.ok()) {
    FinishUnary(core_, call, "Predict", received, e, base);
    return;
  }
  RpcError invalid = core_.predictor().Validate(*request);
  const int64_t validation_us = MicrosSince(received);
  if (!invalid.ok()) {
    FinishUnary(core_, call, "Predict", received, invalid,
                PredictFields(request_id, *request, nullptr, PredictTrace{"validation"}));
    return;
  }
  PredictContext ctx;
  ctx.received = received;
  ctx.enqueued = Clock::now();
  ctx.deadline = Predictor::Deadline(*request, received, SteadyDeadline(context->deadline()));
  ctx.cancelled = [context] { return context->IsCancelled(); };
  ctx.cancelled_error = [this] { return core_.CancelledError(); };
  ctx.validation_us = validation_us;
  ctx.request_id = request_id;
  core_.in_flight.fetch_add(1);
  const bool queued = core_.predict_pool().TrySubmit([this, call, request, response, ctx] {
    PredictTrace trace;
    RpcError e = core_.predictor().Run(*request, ctx, *response, trace);
    if (e.ok()) {
      const v1::StageTimings& t = response->timings();
      core_.stats().RecordStages(t.queue_us(), t.region_load_us(), t.lane_roi_us(), t.features_us(),
                                 t.network_us(), t.decode_us());
    }
    core_.in_flight.fetch_sub(1);
    FinishUnary(core_, call, "Predict", ctx.received, e,
                PredictFields(ctx.request_id, *request, e.ok() ? response : nullptr, trace));
  }, ctx.deadline);
  if (!queued) {
    core_.in_flight.fetch_sub(1);
    FinishUnary(core_, call, "Predict", received, QueueFull(core_.predict_pool().queued()),
                base);
  }
}

namespace {

// One PredictBatch call in flight. Items run one per pool job: a job runs
// the next unclaimed item and then queues another job for the rest, so a
// batch uses every free worker but takes turns with other callers instead
// of holding workers until it is done. At most `workers` jobs of a batch
// exist at once, so a batch never fills the queue by itself. The last item
// to finish finishes the call.
struct BatchRun {
  ServerCore* core = nullptr;
  grpc::CallbackServerContext* context = nullptr;
  TypedUnaryCall<v1::PredictBatchRequest, v1::PredictBatchResponse>* call = nullptr;
  Clock::time_point received;
  std::vector<int> pending;       // Indices of the valid items, in order.
  std::vector<PredictContext> contexts;  // Per item (valid ones only used).
  std::atomic<size_t> next{0};    // Next index into `pending` to claim.
  std::atomic<size_t> remaining{0};  // Valid items not finished yet.
  std::atomic<int> ok_items{0};
  int invalid_items = 0;
};

void FinishBatch(BatchRun& run) {
  LogFields f;
  f.Add("items", run.call->request.requests_size())
      .Add("ok_items", run.ok_items.load())
      .Add("invalid_items", run.invalid_items);
  FinishUnary(*run.core, run.call, "PredictBatch", run.received, RpcError{}, f);
}

void SetItemError(v1::PredictBatchItem& item, const RpcError& e) {
  *item.mutable_status() = e.ToRpcStatus();
  item.clear_response();
}

// Runs one claimed item, then hands the rest of the batch to a new job (or
// runs it here when the queue is full: the batch was admitted, so its items
// are answered rather than refused half-way).
void RunBatchItems(std::shared_ptr<BatchRun> run) {
  while (true) {
    const size_t k = run->next.fetch_add(1);
    if (k >= run->pending.size()) return;
    const int i = run->pending[k];
    const v1::PredictRequest& request = run->call->request.requests(i);
    v1::PredictBatchItem& item = *run->call->response.mutable_items(i);
    const PredictContext& ctx = run->contexts[static_cast<size_t>(i)];
    PredictTrace trace;
    v1::PredictResponse response;
    const RpcError e = run->core->predictor().Run(request, ctx, response, trace);
    if (e.ok()) {
      const v1::StageTimings& t = response.timings();
      run->core->stats().RecordStages(t.queue_us(), t.region_load_us(), t.lane_roi_us(),
                                      t.features_us(), t.network_us(), t.decode_us());
      *item.mutable_response() = std::move(response);
      item.mutable_status()->set_code(0);
      run->ok_items.fetch_add(1);
    } else {
      SetItemError(item, e);
    }
    run->core->in_flight.fetch_sub(1);
    const double seconds = std::chrono::duration<double>(Clock::now() - ctx.received).count();
    run->core->stats().Method("PredictBatchItem").Record(static_cast<int>(e.code), seconds);
    LogEvent(e.ok() ? LogLevel::kInfo : LogLevel::kWarn, "batch_item",
             PredictFields(ctx.request_id, request, e.ok() ? &item.response() : nullptr, trace)
                 .Add("index", i)
                 .Add("code", StatusCodeName(static_cast<int>(e.code))));
    if (run->remaining.fetch_sub(1) == 1) {
      FinishBatch(*run);
      return;
    }
    if (run->next.load() >= run->pending.size()) return;
    // Take turns: the rest goes to the back of the queue.
    if (run->core->predict_pool().TrySubmit([run] { RunBatchItems(run); },
                                            run->contexts[static_cast<size_t>(i)].deadline)) {
      return;
    }
  }
}

}  // namespace

grpc::ServerUnaryReactor* ForecasterService::PredictBatch(grpc::CallbackServerContext* context,
                                                          const grpc::ByteBuffer* request,
                                                          grpc::ByteBuffer* response) {
  return StartUnary<v1::PredictBatchRequest, v1::PredictBatchResponse>(
      core_, "PredictBatch", request, response,
      [this, context](BatchCall* call, Clock::time_point received) {
        ServePredictBatch(context, call, received);
      });
}

void ForecasterService::ServePredictBatch(grpc::CallbackServerContext* context, BatchCall* call,
                                          Clock::time_point received) {
  const v1::PredictBatchRequest& batch = call->request;
  LogFields base;
  base.Add("items", batch.requests_size());
  if (RpcError e = core_.CheckAccepting(); !e.ok()) {
    FinishUnary(core_, call, "PredictBatch", received, e, base);
    return;
  }
  if (RpcError e = ValidateBatchLimits(batch, core_.config().limits); !e.ok()) {
    FinishUnary(core_, call, "PredictBatch", received, e, base);
    return;
  }
  auto run = std::make_shared<BatchRun>();
  run->core = &core_;
  run->context = context;
  run->call = call;
  run->received = received;
  run->contexts.resize(static_cast<size_t>(batch.requests_size()));
  const SteadyTime rpc_deadline = SteadyDeadline(context->deadline());
  // Every item exists before any worker writes one: workers then fill
  // distinct, already allocated elements.
  for (int i = 0; i < batch.requests_size(); ++i) call->response.add_items();
  for (int i = 0; i < batch.requests_size(); ++i) {
    const v1::PredictRequest& request = batch.requests(i);
    v1::PredictBatchItem& item = *call->response.mutable_items(i);
    const std::string request_id =
        request.request_id().empty() ? GenerateRequestId() : request.request_id();
    item.set_request_id(request_id);
    const Clock::time_point started = Clock::now();
    RpcError invalid = core_.predictor().Validate(request);
    if (!invalid.ok()) {
      SetItemError(item, invalid);
      ++run->invalid_items;
      core_.stats().Method("PredictBatchItem").Record(static_cast<int>(invalid.code), 0.0);
      LogEvent(LogLevel::kWarn, "batch_item",
               PredictFields(request_id, request, nullptr, PredictTrace{"validation"})
                   .Add("index", i)
                   .Add("code", StatusCodeName(static_cast<int>(invalid.code)))
                   .Add("error", invalid.message));
      continue;
    }
    PredictContext& ctx = run->contexts[static_cast<size_t>(i)];
    ctx.received = received;
    ctx.enqueued = Clock::now();
    ctx.deadline = Predictor::Deadline(request, received, rpc_deadline);
    ctx.cancelled = [context] { return context->IsCancelled(); };
    ctx.cancelled_error = [this] { return core_.CancelledError(); };
    ctx.validation_us = std::chrono::duration_cast<std::chrono::microseconds>(
                            Clock::now() - started).count();
    ctx.request_id = request_id;
    run->pending.push_back(i);
  }
  if (run->pending.empty()) {
    FinishBatch(*run);
    return;
  }
  run->remaining.store(run->pending.size());
  core_.in_flight.fetch_add(static_cast<int>(run->pending.size()));
  const size_t jobs =
      std::min(run->pending.size(), static_cast<size_t>(std::max(1, core_.predict_pool().threads())));
  size_t queued = 0;
  for (size_t j = 0; j < jobs; ++j) {
    if (!core_.predict_pool().TrySubmit([run] { RunBatchItems(run); }, rpc_deadline)) break;
    ++queued;
  }
  if (queued == 0) {
    // Nothing of the batch runs: refuse it whole, as a Predict would be.
    core_.in_flight.fetch_sub(static_cast<int>(run->pending.size()));
    FinishUnary(core_, call, "PredictBatch", received, QueueFull(core_.predict_pool().queued()),
                base);
  }
}

// One PredictStream call: reads ahead at most max_pending_stream_ticks
// unanswered requests, runs each on the predict pool, and writes the answers
// strictly in request order. The reactor deletes itself once gRPC is done
// with it and no worker job still refers to it.
class PredictStreamReactor final : public grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer> {
 public:
  PredictStreamReactor(ServerCore& core, ForecasterService& service,
                       grpc::CallbackServerContext* context)
      : core_(core), service_(service), context_(context), received_(Clock::now()) {
    core_.busy_calls.fetch_add(1);
    if (RpcError e = core_.CheckAccepting(); !e.ok()) {
      FinishEarly(e);
      return;
    }
    if (core_.open_streams.fetch_add(1) >= core_.config().limits.max_predict_streams) {
      core_.open_streams.fetch_sub(1);
      RpcError full;
      full.code = absl::StatusCode::kResourceExhausted;
      full.reason = v1::ERROR_REASON_TOO_MANY_STREAMS;
      full.message = absl::StrFormat("all %d PredictStream slots are in use",
                                     core_.config().limits.max_predict_streams);
      full.retry_delay_seconds = 1.0;
      FinishEarly(full);
      return;
    }
    counted_stream_ = true;
    service_.Register(this);
    registered_ = true;
    std::lock_guard<std::mutex> lock(mu_);
    StartReadLocked();
  }

  void OnReadDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mu_);
    reading_ = false;
    if (!ok || finished_) {
      reads_done_ = true;
      MaybeFinishLocked();
      return;
    }
    auto tick = std::make_unique<Tick>();
    tick->seq = next_seq_++;
    tick->received = Clock::now();
    // A tick that does not parse is answered with its error, and the stream
    // goes on: the next tick may be fine.
    const RpcError malformed = ParseMessage(read_, tick->request, tick->seq);
    read_.Clear();
    Tick* t = tick.get();
    pending_.push_back(std::move(tick));
    if (malformed.ok()) {
      StartTickLocked(*t);
    } else {
      RefuseTickLocked(*t, malformed);
    }
    MaybeWriteLocked();
    StartReadLocked();
  }

  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mu_);
    writing_ = false;
    if (!ok) broken_ = true;
    if (!pending_.empty()) pending_.pop_front();
    MaybeWriteLocked();
    StartReadLocked();
    MaybeFinishLocked();
  }

  void OnDone() override {
    if (registered_) service_.Unregister(this);
    if (counted_stream_) core_.open_streams.fetch_sub(1);
    const double seconds = std::chrono::duration<double>(Clock::now() - received_).count();
    core_.stats().Method("PredictStream").Record(static_cast<int>(final_code_), seconds);
    LogEvent(LogLevel::kInfo, "rpc",
             LogFields()
                 .Add("method", "PredictStream")
                 .Add("code", StatusCodeName(static_cast<int>(final_code_)))
                 .Add("ticks", static_cast<int64_t>(next_seq_))
                 .Add("total_us", static_cast<int64_t>(seconds * 1e6)));
    core_.busy_calls.fetch_sub(1);
    bool destroy;
    {
      std::lock_guard<std::mutex> lock(mu_);
      done_ = true;
      destroy = jobs_ == 0;
    }
    if (destroy) delete this;
  }

  // The server drains: answer what was read, then end with UNAVAILABLE.
  void Drain() {
    std::lock_guard<std::mutex> lock(mu_);
    draining_ = true;
    MaybeFinishLocked();
  }

 private:
  struct Tick {
    int64_t seq = 0;
    Clock::time_point received;
    v1::PredictRequest request;
    v1::PredictStreamResponse response;
    grpc::ByteBuffer wire_response;  // What is written; alive until OnWriteDone.
    bool done = false;
  };

  void FinishEarly(const RpcError& e) {
    final_code_ = e.code;
    finished_ = true;
    Finish(ToGrpcStatus(e));
  }

  void StartReadLocked() {
    if (reading_ || reads_done_ || finished_ || broken_ || draining_) return;
    if (static_cast<int>(pending_.size()) >= core_.config().limits.max_pending_stream_ticks) return;
    reading_ = true;
    StartRead(&read_);
  }

  void CompleteTickLocked(Tick& t, const RpcError& e) {
    if (!e.ok()) {
      *t.response.mutable_status() = e.ToRpcStatus();
      t.response.clear_response();
    } else {
      t.response.mutable_status()->set_code(0);
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - t.received).count();
    core_.stats().Method("PredictStreamTick").Record(static_cast<int>(e.code), seconds);
    t.done = true;
  }

  void StartTickLocked(Tick& t) {
    const std::string request_id =
        t.request.request_id().empty() ? GenerateRequestId() : t.request.request_id();
    t.response.set_sequence(t.seq);
    t.response.set_request_id(request_id);
    if (RpcError e = core_.CheckAccepting(); !e.ok()) {
      CompleteTickLocked(t, e);
      return;
    }
    RpcError invalid = core_.predictor().Validate(t.request);
    if (!invalid.ok()) {
      CompleteTickLocked(t, invalid);
      LogRefusedTick(t, invalid);
      return;
    }
    PredictContext ctx;
    ctx.received = t.received;
    ctx.enqueued = Clock::now();
    ctx.deadline = Predictor::Deadline(t.request, t.received, SteadyDeadline(context_->deadline()));
    grpc::CallbackServerContext* context = context_;
    ctx.cancelled = [context] { return context->IsCancelled(); };
    ctx.cancelled_error = [this] { return core_.CancelledError(); };
    ctx.validation_us = MicrosSince(t.received);
    ctx.request_id = request_id;
    ++jobs_;
    core_.in_flight.fetch_add(1);
    Tick* tick = &t;
    const bool queued = core_.predict_pool().TrySubmit([this, tick, ctx] {
      PredictTrace trace;
      v1::PredictResponse response;
      RpcError e = core_.predictor().Run(tick->request, ctx, response, trace);
      core_.in_flight.fetch_sub(1);
      LogEvent(e.ok() ? LogLevel::kInfo : LogLevel::kWarn, "stream_tick",
               PredictFields(ctx.request_id, tick->request, e.ok() ? &response : nullptr, trace)
                   .Add("sequence", static_cast<int64_t>(tick->seq))
                   .Add("code", StatusCodeName(static_cast<int>(e.code))));
      bool destroy;
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (e.ok()) *tick->response.mutable_response() = std::move(response);
        CompleteTickLocked(*tick, e);
        --jobs_;
        MaybeWriteLocked();
        MaybeFinishLocked();
        destroy = done_ && jobs_ == 0;
      }
      if (destroy) delete this;
    }, ctx.deadline);
    if (!queued) {
      --jobs_;
      core_.in_flight.fetch_sub(1);
      CompleteTickLocked(t, QueueFull(core_.predict_pool().queued()));
    }
  }

  // A tick refused before it reached the predictor (it did not parse).
  void RefuseTickLocked(Tick& t, const RpcError& e) {
    t.response.set_sequence(t.seq);
    t.response.set_request_id(GenerateRequestId());
    CompleteTickLocked(t, e);
    LogRefusedTick(t, e);
  }

  void LogRefusedTick(const Tick& t, const RpcError& e) {
    LogEvent(LogLevel::kWarn, "stream_tick",
             LogFields()
                 .Add("request_id", t.response.request_id())
                 .Add("sequence", static_cast<int64_t>(t.seq))
                 .Add("code", StatusCodeName(static_cast<int>(e.code)))
                 .Add("error", e.message));
  }

  void MaybeWriteLocked() {
    if (writing_ || finished_ || broken_ || pending_.empty() || !pending_.front()->done) return;
    Tick& t = *pending_.front();
    if (!SerializeMessage(t.response, t.wire_response)) {
      t.response.clear_response();
      *t.response.mutable_status() = Internal("the tick's answer could not be serialised").ToRpcStatus();
      SerializeMessage(t.response, t.wire_response);
    }
    writing_ = true;
    StartWrite(&t.wire_response);
  }

  void MaybeFinishLocked() {
    if (finished_ || writing_) return;
    if (broken_) {
      // A write failed (the client went away): nothing more can be sent.
      if (jobs_ > 0) return;  // Let running ticks finish before ending.
      final_code_ = absl::StatusCode::kCancelled;
      finished_ = true;
      Finish(grpc::Status(grpc::StatusCode::CANCELLED, "the stream broke"));
      return;
    }
    if (!pending_.empty()) return;
    if (reads_done_) {
      finished_ = true;
      if (context_->IsCancelled()) {
        // gRPC cancels a call whose deadline passed, too: say which it was.
        const bool expired = std::chrono::system_clock::now() >= context_->deadline();
        final_code_ = expired ? absl::StatusCode::kDeadlineExceeded : absl::StatusCode::kCancelled;
        Finish(grpc::Status(ToGrpcCode(final_code_), expired ? "the deadline passed during the stream"
                                                 : core_.CancelledError().message));
      } else {
        final_code_ = absl::StatusCode::kOk;
        Finish(grpc::Status::OK);
      }
    } else if (draining_) {
      finished_ = true;
      const RpcError e = Unavailable(v1::ERROR_REASON_DRAINING,
                                     "the server is draining for shutdown; reconnect to another "
                                     "replica",
                                     0.1);
      final_code_ = e.code;
      Finish(ToGrpcStatus(e));
    }
  }

  ServerCore& core_;
  ForecasterService& service_;
  grpc::CallbackServerContext* context_;
  Clock::time_point received_;
  bool counted_stream_ = false;
  bool registered_ = false;

  std::mutex mu_;
  grpc::ByteBuffer read_;
  std::deque<std::unique_ptr<Tick>> pending_;
  int64_t next_seq_ = 0;
  int jobs_ = 0;
  bool reading_ = false;
  bool reads_done_ = false;
  bool writing_ = false;
  bool finished_ = false;
  bool broken_ = false;
  bool draining_ = false;
  bool done_ = false;
  absl::StatusCode final_code_ = absl::StatusCode::kOk;
};

grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* ForecasterService::PredictStream(grpc::CallbackServerContext* context) {
  return new PredictStreamReactor(core_, *this, context);
}

void ForecasterService::Register(PredictStreamReactor* stream) {
  std::lock_guard<std::mutex> lock(streams_mutex_);
  streams_.insert(stream);
}

void ForecasterService::Unregister(PredictStreamReactor* stream) {
  std::lock_guard<std::mutex> lock(streams_mutex_);
  streams_.erase(stream);
}

void ForecasterService::Drain() {
  std::lock_guard<std::mutex> lock(streams_mutex_);
  for (PredictStreamReactor* s : streams_) s->Drain();
}

}  // namespace lanercnn::server
