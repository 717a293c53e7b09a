// End to end, as a client the project did not write sees the server: every
// call is sent as raw bytes through gRPC's generic machinery, so messages that
// do not parse (random bytes, truncated messages, strings that are not UTF-8)
// reach the server exactly as another client could send them.
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "e2e/e2e_support.h"
#include "map_ops.h"
#include "gmock/gmock.h"
#include "google/rpc/error_details.pb.h"
#include "google/rpc/status.pb.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/impl/codegen/client_unary_call.h"
#include "grpcpp/impl/codegen/rpc_method.h"
#include "grpcpp/impl/codegen/sync_stream.h"
#include "grpcpp/security/credentials.h"
#include "grpcpp/support/byte_buffer.h"

namespace lanercnn::testing {
namespace {

using grpc::internal::RpcMethod;

grpc::ByteBuffer ToBytes(const std::string& s) {
  grpc::Slice slice(s);
  return grpc::ByteBuffer(&slice, 1);
}

std::string FromBytes(const grpc::ByteBuffer& b) {
  std::vector<grpc::Slice> slices;
  EXPECT_TRUE(b.Dump(&slices).ok());
  std::string out;
  for (const grpc::Slice& s : slices) out.append(reinterpret_cast<const char*>(s.begin()), s.size());
  return out;
}

// The google.rpc.ErrorInfo of a failed call ("" reason when there is none).
google::rpc::ErrorInfo ErrorInfoOf(const grpc::Status& status) {
  google::rpc::Status details;
  google::rpc::ErrorInfo info;
  if (!details.ParseFromString(status.error_details())) return info;
  for (const auto& any : details.details()) {
    if (any.Is<google::rpc::ErrorInfo>()) any.UnpackTo(&info);
  }
  return info;
}

// A client of raw bytes: each string is sent as one gRPC message, unparsed.
class RawClient {
 public:
  explicit RawClient(const std::string& target)
      : channel_(grpc::CreateChannel(target, grpc::InsecureChannelCredentials())) {}

  grpc::Status Unary(const char* method, const std::string& request, std::string* reply = nullptr) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    const RpcMethod rpc(method, RpcMethod::NORMAL_RPC, channel_);
    grpc::ByteBuffer response;
    const grpc::ByteBuffer bytes = ToBytes(request);
    grpc::Status s = grpc::internal::BlockingUnaryCall<grpc::ByteBuffer, grpc::ByteBuffer>(
        channel_.get(), rpc, &context, bytes, &response);
    if (s.ok() && reply != nullptr) *reply = FromBytes(response);
    return s;
  }

  grpc::Status ClientStream(const char* method, const std::vector<std::string>& messages,
                            std::string* reply = nullptr) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    const RpcMethod rpc(method, RpcMethod::CLIENT_STREAMING, channel_);
    grpc::ByteBuffer response;
    std::unique_ptr<grpc::ClientWriter<grpc::ByteBuffer>> writer(
        grpc::internal::ClientWriterFactory<grpc::ByteBuffer>::Create(channel_.get(), rpc, &context,
                                                                     &response));
    for (const std::string& m : messages) {
      if (!writer->Write(ToBytes(m))) break;  // The server finished early.
    }
    writer->WritesDone();
    grpc::Status s = writer->Finish();
    if (s.ok() && reply != nullptr) *reply = FromBytes(response);
    return s;
  }

  grpc::Status BidiStream(const char* method, const std::vector<std::string>& messages,
                          std::vector<std::string>& replies) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    const RpcMethod rpc(method, RpcMethod::BIDI_STREAMING, channel_);
    std::unique_ptr<grpc::ClientReaderWriter<grpc::ByteBuffer, grpc::ByteBuffer>> stream(
        grpc::internal::ClientReaderWriterFactory<grpc::ByteBuffer, grpc::ByteBuffer>::Create(
            channel_.get(), rpc, &context));
    for (const std::string& m : messages) {
      if (!stream->Write(ToBytes(m))) break;
    }
    stream->WritesDone();
    grpc::ByteBuffer answer;
    while (stream->Read(&answer)) replies.push_back(FromBytes(answer));
    return stream->Finish();
  }

 private:
  std::shared_ptr<grpc::Channel> channel_;
};

constexpr char kIngestMap[] = "/lanercnn.v1.MapService/IngestMap";
constexpr char kPredictStream[] = "/lanercnn.v1.Forecaster/PredictStream";

std::string Serialized(const google::protobuf::Message& m) {
  std::string s;
  EXPECT_TRUE(m.SerializeToString(&s));
  return s;
}

std::string HeaderMessage(const std::string& map_id, const std::string& file_name) {
  v1::IngestMapRequest r;
  *r.mutable_header() = UploadHeader(map_id, file_name);  // Neither total_size nor sha256.
  return Serialized(r);
}

std::string ChunkMessage(const std::string& bytes) {
  v1::IngestMapRequest r;
  r.set_chunk(bytes);
  return Serialized(r);
}

// Bytes that are no protobuf message: field 0 is not a valid tag.
const std::string kNotProtobuf("\xff\xff\xff\xff", 4);

TEST(OutsideClientE2E, AnUploadWithAMessageThatDoesNotParseLeavesTheStoreAsItWas) {
  const auto dir = MakeTempDir("outside_ingest");
  auto ts = StartTestServer(TestConfig(dir), dir);
  ASSERT_NE(ts, nullptr);
  const std::string file_name = "tiny_PIT_lane_centerlines.csv";
  const std::string csv = ReadTextFile(FixturePath("argoverse/" + file_name));
  auto first = ts->client->IngestMap(UploadHeader("pit", file_name), csv);
  ASSERT_TRUE(first.ok()) << first.error.ToString();
  const int64_t lanes = first.value.lane_count();

  // The file's first lanes, cut at a line so that they import on their own.
  const size_t cut = csv.find("\n1002,");
  ASSERT_NE(cut, std::string::npos);
  const std::string head = csv.substr(0, cut + 1);
  const std::string rest = csv.substr(cut + 1);
  RawClient raw(ts->server->address());
  const grpc::Status s = raw.ClientStream(
      kIngestMap, {HeaderMessage("pit", file_name), ChunkMessage(head), kNotProtobuf,
                   ChunkMessage(rest)});
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_THAT(s.error_message(), ::testing::HasSubstr("message 2 of the stream"));
  EXPECT_THAT(s.error_message(), ::testing::HasSubstr("store is unchanged"));
  const google::rpc::ErrorInfo info = ErrorInfoOf(s);
  EXPECT_EQ(info.reason(), "ERROR_REASON_MALFORMED_MESSAGE");
  EXPECT_EQ(info.metadata().at("message_type"), "lanercnn.v1.IngestMapRequest");
  EXPECT_EQ(info.metadata().at("message_index"), "2");

  auto after = ts->client->GetMap("pit");
  ASSERT_TRUE(after.ok()) << after.error.ToString();
  EXPECT_EQ(after.value.version(), first.value.version());
  EXPECT_EQ(after.value.stats().lane_count(), lanes);

  // The same messages without the bad one commit: the cut itself is harmless.
  const grpc::Status good = raw.ClientStream(
      kIngestMap, {HeaderMessage("pit", file_name), ChunkMessage(head), ChunkMessage(rest)});
  EXPECT_TRUE(good.ok()) << good.error_message();
  auto committed = ts->client->GetMap("pit");
  ASSERT_TRUE(committed.ok());
  EXPECT_EQ(committed.value.version(), first.value.version() + 1);
  EXPECT_EQ(committed.value.stats().lane_count(), lanes);
}

TEST(OutsideClientE2E, AStreamTickThatDoesNotParseIsAnsweredAndTheStreamGoesOn) {
  const auto dir = MakeTempDir("outside_stream");
  auto ts = StartTestServer(TestConfig(dir), dir);
  ASSERT_NE(ts, nullptr);
  IngestDemoMap(*ts->client);
  const std::string tick = Serialized(DemoRequest());
  RawClient raw(ts->server->address());
  std::vector<std::string> replies;
  const grpc::Status s =
      raw.BidiStream(kPredictStream, {tick, kNotProtobuf, tick.substr(0, tick.size() / 2), tick},
                     replies);
  EXPECT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(replies.size(), 4u);
  for (size_t i = 0; i < replies.size(); ++i) {
    v1::PredictStreamResponse r;
    ASSERT_TRUE(r.ParseFromString(replies[i]));
    EXPECT_EQ(r.sequence(), static_cast<int64_t>(i));
    const bool good = i == 0 || i == 3;
    EXPECT_EQ(r.status().code(), good ? 0 : grpc::StatusCode::INVALID_ARGUMENT) << i;
    EXPECT_EQ(r.has_response(), good) << i;
    if (!good) {
      EXPECT_THAT(r.status().message(), ::testing::HasSubstr("lanercnn.v1.PredictRequest"));
      EXPECT_FALSE(r.request_id().empty());
    }
  }
}

TEST(OutsideClientE2E, UnparseableUnaryRequestsAreInvalidArgumentCountedAndLogged) {
  const auto dir = MakeTempDir("outside_unary");
  auto ts = StartTestServer(TestConfig(dir), dir);
  ASSERT_NE(ts, nullptr);
  RawClient raw(ts->server->address());
  // A PredictRequest cut in the middle of its first string, and one whose
  // map_id is not UTF-8.
  v1::PredictRequest predict = DemoRequest();
  const std::string whole = Serialized(predict);
  predict.set_map_id(std::string("demo\xc3\x28", 6));
  std::string not_utf8;
  ASSERT_TRUE(predict.SerializePartialToString(&not_utf8));
  struct Case {
    const char* method;
    std::string bytes;
  };
  const std::vector<Case> cases = {
      {"/lanercnn.v1.Forecaster/Predict", kNotProtobuf},
      {"/lanercnn.v1.Forecaster/Predict", whole.substr(0, 3)},
      {"/lanercnn.v1.Forecaster/Predict", not_utf8},
      {"/lanercnn.v1.MapService/ListMaps", kNotProtobuf},
      {"/lanercnn.v1.MapService/GetMap", kNotProtobuf},
      {"/lanercnn.v1.MapService/DeleteMap", kNotProtobuf},
      {"/lanercnn.v1.MapService/QueryLanes", kNotProtobuf},
      {"/lanercnn.v1.Admin/ReloadModel", kNotProtobuf},
      {"/lanercnn.v1.Admin/GetServerStatus", kNotProtobuf},
  };
  ::testing::internal::CaptureStderr();
  for (const Case& c : cases) {
    const grpc::Status s = raw.Unary(c.method, c.bytes);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.method;
    EXPECT_THAT(s.error_message(), ::testing::HasSubstr("is not a valid lanercnn.v1.")) << c.method;
    EXPECT_EQ(ErrorInfoOf(s).reason(), "ERROR_REASON_MALFORMED_MESSAGE") << c.method;
  }
  const std::string log = ::testing::internal::GetCapturedStderr();
  EXPECT_THAT(log, ::testing::HasSubstr("method=Predict code=INVALID_ARGUMENT"));
  EXPECT_THAT(log, ::testing::HasSubstr("is not a valid lanercnn.v1.QueryLanesRequest"));
  // Counted under their methods like every other error.
  auto status = ts->client->GetServerStatus();
  ASSERT_TRUE(status.ok()) << status.error.ToString();
  int64_t predict_invalid = 0;
  for (const v1::MethodStats& m : status.value.method_stats()) {
    if (m.method() != "Predict") continue;
    for (const v1::StatusCodeCount& c : m.by_code()) {
      if (c.code() == "INVALID_ARGUMENT") predict_invalid = c.count();
    }
  }
  EXPECT_EQ(predict_invalid, 3);
  // A well-formed request still gets its answer through the same raw path.
  std::string reply;
  v1::GetServerStatusRequest get;
  ASSERT_TRUE(raw.Unary("/lanercnn.v1.Admin/GetServerStatus", Serialized(get), &reply).ok());
  v1::ServerStatus parsed;
  ASSERT_TRUE(parsed.ParseFromString(reply));
  EXPECT_EQ(parsed.state(), v1::SERVING_STATE_SERVING);
}

bool HasField(const client::RpcError& e, const std::string& field, const std::string& text = "") {
  for (const auto& v : e.field_violations()) {
    if (v.field() == field && v.description().find(text) != std::string::npos) return true;
  }
  return false;
}

TEST(OutsideClientE2E, ErrorsWithManyOrHugeEchoesReachTheClientWhole) {
  const auto dir = MakeTempDir("outside_details");
  auto ts = StartTestServer(TestConfig(dir), dir);
  ASSERT_NE(ts, nullptr);
  IngestDemoMap(*ts->client);
  // Every state after a reference time of 0: dozens of violations.
  v1::PredictRequest early = DemoRequest();
  early.set_reference_time_us(0);
  auto r = ts->client->Predict(early);
  EXPECT_EQ(r.error.code, grpc::StatusCode::INVALID_ARGUMENT) << r.error.ToString();
  EXPECT_EQ(r.error.reason(), "ERROR_REASON_INVALID_FIELD");
  EXPECT_FALSE(r.error.field_violations().empty());
  // One 200 KB target id.
  v1::PredictRequest big = DemoRequest();
  big.add_target_actor_ids(std::string(200 << 10, 't'));
  auto b = ts->client->Predict(big);
  EXPECT_EQ(b.error.code, grpc::StatusCode::INVALID_ARGUMENT) << b.error.ToString();
  EXPECT_TRUE(HasField(b.error, "target_actor_ids[0]", "bytes: must be 1 to 64"));
  // The server still serves.
  EXPECT_TRUE(ts->client->Predict(DemoRequest()).ok());
}

TEST(OutsideClientE2E, SpeedsAndRegionsNoRoadUserHasAreRefusedNamingTheField) {
  const auto dir = MakeTempDir("outside_speed");
  auto ts = StartTestServer(TestConfig(dir), dir);
  ASSERT_NE(ts, nullptr);
  IngestDemoMap(*ts->client);
  v1::PredictRequest fast = DemoRequest();
  v1::ActorState* last = fast.mutable_actors(0)->mutable_states(
      fast.actors(0).states_size() - 1);
  last->set_vx(1e308);
  last->set_vy(1e308);
  auto r = ts->client->Predict(fast);  // On a fresh server, before any other request.
  EXPECT_EQ(r.error.code, grpc::StatusCode::INVALID_ARGUMENT) << r.error.ToString();
  EXPECT_TRUE(HasField(r.error, absl::StrFormat("actors[0].states[%d].vx",
                                               fast.actors(0).states_size() - 1),
                       "1e+308"))
      << r.error.ToString();
  // No velocities, but positions 50 m apart every 0.1 s (500 m/s), all
  // within max_distance_from_map of the map.
  v1::PredictRequest jumpy = DemoRequest();
  v1::Actor* a = jumpy.mutable_actors(0);
  const int n = a->states_size();
  const double x_last = a->states(n - 1).x();
  for (int k = 0; k < n; ++k) {
    v1::ActorState* s = a->mutable_states(k);
    s->clear_vx();
    s->clear_vy();
    s->clear_heading();
    s->set_x(x_last - 50.0 * (n - 1 - k));
  }
  auto j = ts->client->Predict(jumpy);
  EXPECT_EQ(j.error.code, grpc::StatusCode::INVALID_ARGUMENT) << j.error.ToString();
  EXPECT_TRUE(HasField(j.error, "actors[0].states", "imply a map region")) << j.error.ToString();
  EXPECT_TRUE(ts->client->Predict(DemoRequest()).ok());
}

TEST(OutsideClientE2E, ALaneLargerThanAPageIsThinnedToFit) {
  // A lanelet of 10^6 points made one QueryLanes page of 20-51 MB.
  v1::Lane lane;
  for (int i = 0; i < 1000000; ++i) {
    v1::Point2* p = lane.add_centerline();
    p->set_x(0.01 * i);
    p->set_y(1.0);
  }
  lane.set_length(10000.0);
  server::ThinToFit(lane, server::kMaxQueryPageBytes);
  EXPECT_TRUE(lane.simplified());
  EXPECT_LE(lane.ByteSizeLong(), server::kMaxQueryPageBytes);
  EXPECT_GT(lane.centerline_size(), 1000);
  EXPECT_DOUBLE_EQ(lane.centerline(0).x(), 0.0);
  EXPECT_DOUBLE_EQ(lane.centerline(lane.centerline_size() - 1).x(), 0.01 * 999999);
  EXPECT_DOUBLE_EQ(lane.length(), 10000.0);
  // A lane that fits is left whole.
  v1::Lane small;
  small.add_centerline()->set_x(1);
  small.add_centerline()->set_x(2);
  server::ThinToFit(small, server::kMaxQueryPageBytes);
  EXPECT_FALSE(small.simplified());
  EXPECT_EQ(small.centerline_size(), 2);
}

}  // namespace
}  // namespace lanercnn::testing
