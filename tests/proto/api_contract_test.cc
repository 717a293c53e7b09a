// Checks the public API contract in proto/: naming conventions (snake_case
// fields, prefixed enum values with an _UNSPECIFIED zero), service shapes
// (streaming kinds), that every element is documented, wire compatibility of
// our google.rpc definitions, serialization round trips, and that the
// examples in docs/api.md parse against the protos.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "google/protobuf/any.pb.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/descriptor.pb.h"
#include "google/protobuf/dynamic_message.h"
#include "google/protobuf/text_format.h"
#include "google/protobuf/util/json_util.h"
#include "google/protobuf/util/message_differencer.h"
#include "google/rpc/error_details.pb.h"
#include "google/rpc/status.pb.h"
#include "grpcpp/support/error_details.h"
#include "gtest/gtest.h"
#include "lanercnn/v1/admin.grpc.pb.h"
#include "lanercnn/v1/common.pb.h"
#include "lanercnn/v1/errors.pb.h"
#include "lanercnn/v1/forecaster.grpc.pb.h"
#include "lanercnn/v1/map_service.grpc.pb.h"
#include "test_support.h"

namespace {

namespace pb = google::protobuf;
using pb::util::MessageDifferencer;

// ---- Naming helpers ----------------------------------------------------------

bool IsSnakeCase(const std::string& name) {
  static const std::regex kSnake("[a-z][a-z0-9]*(_[a-z0-9]+)*");
  return std::regex_match(name, kSnake);
}

bool IsUpperCamel(const std::string& name) {
  static const std::regex kCamel("[A-Z][A-Za-z0-9]*");
  return std::regex_match(name, kCamel) &&
         name.find_first_of("abcdefghijklmnopqrstuvwxyz") != std::string::npos;
}

// "MapFrameKind" -> "MAP_FRAME_KIND", "HTTPStatus" -> "HTTP_STATUS".
std::string UpperSnake(const std::string& camel) {
  std::string out;
  for (size_t i = 0; i < camel.size(); ++i) {
    const char c = camel[i];
    const bool upper = std::isupper(static_cast<unsigned char>(c)) != 0;
    if (upper && i > 0) {
      const char prev = camel[i - 1];
      const bool prev_lower_or_digit = std::islower(static_cast<unsigned char>(prev)) != 0 ||
                                       std::isdigit(static_cast<unsigned char>(prev)) != 0;
      const bool acronym_end = std::isupper(static_cast<unsigned char>(prev)) != 0 &&
                               i + 1 < camel.size() &&
                               std::islower(static_cast<unsigned char>(camel[i + 1])) != 0;
      if (prev_lower_or_digit || acronym_end) out += '_';
    }
    out += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  }
  return out;
}

TEST(NamingHelpers, SnakeCaseAcceptsOnlyLowerSnake) {
  EXPECT_TRUE(IsSnakeCase("x"));
  EXPECT_TRUE(IsSnakeCase("target_actor_ids"));
  EXPECT_TRUE(IsSnakeCase("av1_neighbor_max_angle_deg"));
  EXPECT_FALSE(IsSnakeCase("targetActorIds"));
  EXPECT_FALSE(IsSnakeCase("Target"));
  EXPECT_FALSE(IsSnakeCase("a__b"));
  EXPECT_FALSE(IsSnakeCase("_a"));
  EXPECT_FALSE(IsSnakeCase("a_"));
  EXPECT_FALSE(IsSnakeCase("1a"));
}

TEST(NamingHelpers, UpperSnakeOfCamelNames) {
  EXPECT_EQ(UpperSnake("ActorType"), "ACTOR_TYPE");
  EXPECT_EQ(UpperSnake("MapFrameKind"), "MAP_FRAME_KIND");
  EXPECT_EQ(UpperSnake("ForecastSkipReason"), "FORECAST_SKIP_REASON");
  EXPECT_EQ(UpperSnake("HTTPStatus"), "HTTP_STATUS");
  EXPECT_EQ(UpperSnake("Lane2Type"), "LANE2_TYPE");
  EXPECT_TRUE(IsUpperCamel("PredictRequest"));
  EXPECT_FALSE(IsUpperCamel("predictRequest"));
  EXPECT_FALSE(IsUpperCamel("PREDICT"));
}

// ---- Walking descriptors -----------------------------------------------------

constexpr char kPackage[] = "lanercnn.v1";

// Every file of package lanercnn.v1 reachable from `roots` through imports.
std::vector<const pb::FileDescriptor*> ApiFiles(std::vector<const pb::FileDescriptor*> roots) {
  std::vector<const pb::FileDescriptor*> out;
  std::set<const pb::FileDescriptor*> seen;
  while (!roots.empty()) {
    const pb::FileDescriptor* f = roots.back();
    roots.pop_back();
    if (f == nullptr || !seen.insert(f).second) continue;
    if (f->package() == kPackage) out.push_back(f);
    for (int i = 0; i < f->dependency_count(); ++i) roots.push_back(f->dependency(i));
  }
  std::sort(out.begin(), out.end(),
            [](const auto* a, const auto* b) { return a->name() < b->name(); });
  return out;
}

std::vector<const pb::FileDescriptor*> GeneratedApiFiles() {
  // Referencing one type per file links every generated file into the test.
  return ApiFiles({lanercnn::v1::PredictRequest::descriptor()->file(),
                   lanercnn::v1::IngestMapRequest::descriptor()->file(),
                   lanercnn::v1::ReloadModelRequest::descriptor()->file(),
                   lanercnn::v1::Point2::descriptor()->file(),
                   lanercnn::v1::ErrorReason_descriptor()->file()});
}

void ForEachMessage(const pb::Descriptor* m, const std::function<void(const pb::Descriptor*)>& fn) {
  fn(m);
  for (int i = 0; i < m->nested_type_count(); ++i) ForEachMessage(m->nested_type(i), fn);
}

void ForEachMessage(const pb::FileDescriptor* f,
                    const std::function<void(const pb::Descriptor*)>& fn) {
  for (int i = 0; i < f->message_type_count(); ++i) ForEachMessage(f->message_type(i), fn);
}

std::vector<const pb::EnumDescriptor*> AllEnums(const pb::FileDescriptor* f) {
  std::vector<const pb::EnumDescriptor*> out;
  for (int i = 0; i < f->enum_type_count(); ++i) out.push_back(f->enum_type(i));
  ForEachMessage(f, [&](const pb::Descriptor* m) {
    for (int i = 0; i < m->enum_type_count(); ++i) out.push_back(m->enum_type(i));
  });
  return out;
}

struct ConventionReport {
  int files = 0;
  int messages = 0;
  int fields = 0;
  int enums = 0;
  int enum_values = 0;
  std::vector<std::string> violations;  // Empty when every rule holds.
};

std::string Join(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) out += "  " + l + "\n";
  return out;
}

// Checks the naming rules on `files` and lists every violation.
ConventionReport CheckConventions(const std::vector<const pb::FileDescriptor*>& files) {
  ConventionReport r;
  auto fail = [&](const std::string& what) { r.violations.push_back(what); };
  for (const pb::FileDescriptor* f : files) {
    ++r.files;
    if (f->package() != kPackage) fail(f->name() + ": package is not " + kPackage);
    if (f->syntax() != pb::FileDescriptor::SYNTAX_PROTO3) fail(f->name() + ": not proto3");
    // Explicitly set (it defaults to true in protobuf >= 3.14, but the API says so).
    if (!f->options().has_cc_enable_arenas() || !f->options().cc_enable_arenas()) {
      fail(f->name() + ": cc_enable_arenas not set");
    }
    ForEachMessage(f, [&](const pb::Descriptor* m) {
      ++r.messages;
      if (!IsUpperCamel(m->name())) fail(m->full_name() + ": message name not UpperCamel");
      for (int i = 0; i < m->field_count(); ++i) {
        ++r.fields;
        if (!IsSnakeCase(m->field(i)->name())) fail(m->field(i)->full_name() + ": not snake_case");
      }
      // Real oneofs only: proto3 `optional` adds synthetic ones named "_<field>".
      for (int i = 0; i < m->real_oneof_decl_count(); ++i) {
        if (!IsSnakeCase(m->oneof_decl(i)->name())) {
          fail(m->oneof_decl(i)->full_name() + ": oneof not snake_case");
        }
      }
    });
    for (const pb::EnumDescriptor* e : AllEnums(f)) {
      ++r.enums;
      if (!IsUpperCamel(e->name())) fail(e->full_name() + ": enum name not UpperCamel");
      const std::string prefix = UpperSnake(e->name());
      const pb::EnumValueDescriptor* zero = e->FindValueByNumber(0);
      if (zero == nullptr) {
        fail(e->full_name() + ": no value 0");
      } else if (zero->name() != prefix + "_UNSPECIFIED") {
        fail(e->full_name() + ": value 0 is " + zero->name() + ", not " + prefix + "_UNSPECIFIED");
      }
      for (int i = 0; i < e->value_count(); ++i) {
        ++r.enum_values;
        const std::string& v = e->value(i)->name();
        if (v.rfind(prefix + "_", 0) != 0 || v.size() <= prefix.size() + 1) {
          fail(e->full_name() + ": value " + v + " lacks the prefix " + prefix + "_");
        }
      }
    }
    for (int s = 0; s < f->service_count(); ++s) {
      const pb::ServiceDescriptor* svc = f->service(s);
      if (!IsUpperCamel(svc->name())) fail(svc->full_name() + ": service name not UpperCamel");
      for (int i = 0; i < svc->method_count(); ++i) {
        if (!IsUpperCamel(svc->method(i)->name())) {
          fail(svc->method(i)->full_name() + ": method name not UpperCamel");
        }
      }
    }
  }
  return r;
}

template <typename D>
std::string LeadingComment(const D* d) {
  pb::SourceLocation loc;
  if (!d->GetSourceLocation(&loc)) return "";
  return loc.leading_comments;
}

struct DocReport {
  int documented = 0;
  std::vector<std::string> undocumented;  // Elements without a leading comment.
  std::vector<std::string> rpcs_without_codes;  // RPC comments not listing status codes.
};

// Every message, field, real oneof, enum, enum value, service and method needs
// a leading comment; every method's comment lists its status codes. Needs
// descriptors built with source info.
DocReport CheckDocumentation(const std::vector<const pb::FileDescriptor*>& files) {
  DocReport r;
  auto doc = [&](const std::string& what, const std::string& comment) {
    if (comment.empty()) {
      r.undocumented.push_back(what);
    } else {
      ++r.documented;
    }
  };
  for (const auto* f : files) {
    ForEachMessage(f, [&](const pb::Descriptor* m) {
      if (m->options().map_entry()) return;  // Synthesised for a map<> field.
      doc(m->full_name(), LeadingComment(m));
      for (int i = 0; i < m->field_count(); ++i) {
        doc(m->field(i)->full_name(), LeadingComment(m->field(i)));
      }
      for (int i = 0; i < m->real_oneof_decl_count(); ++i) {
        doc(m->oneof_decl(i)->full_name(), LeadingComment(m->oneof_decl(i)));
      }
    });
    for (const auto* e : AllEnums(f)) {
      doc(e->full_name(), LeadingComment(e));
      for (int i = 0; i < e->value_count(); ++i) {
        doc(e->value(i)->full_name(), LeadingComment(e->value(i)));
      }
    }
    for (int s = 0; s < f->service_count(); ++s) {
      const auto* svc = f->service(s);
      doc(svc->full_name(), LeadingComment(svc));
      for (int i = 0; i < svc->method_count(); ++i) {
        const std::string c = LeadingComment(svc->method(i));
        doc(svc->method(i)->full_name(), c);
        if (c.find("Status codes") == std::string::npos) {
          r.rpcs_without_codes.push_back(svc->method(i)->full_name());
        }
      }
    }
  }
  return r;
}

// A file that breaks every rule, to show the checkers catch violations.
constexpr char kBadFile[] = R"pb(
  name: "bad/bad.proto"
  package: "lanercnn.v1"
  syntax: "proto3"
  message_type {
    name: "Bad"
    field { name: "camelCase" number: 1 type: TYPE_INT32 label: LABEL_OPTIONAL }
    field { name: "fine_name" number: 2 type: TYPE_INT32 label: LABEL_OPTIONAL }
  }
  enum_type {
    name: "TrafficColor"
    value { name: "RED" number: 0 }
    value { name: "TRAFFIC_COLOR_GREEN" number: 1 }
    value { name: "COLOR_BLUE" number: 2 }
  }
  service {
    name: "BadService"
    method { name: "Go" input_type: ".lanercnn.v1.Bad" output_type: ".lanercnn.v1.Bad" }
  }
)pb";

bool Mentions(const std::vector<std::string>& lines, const std::string& needle) {
  return std::any_of(lines.begin(), lines.end(),
                     [&](const std::string& l) { return l.find(needle) != std::string::npos; });
}

TEST(NamingHelpers, CheckersReportABadFile) {
  pb::FileDescriptorProto proto;
  ASSERT_TRUE(pb::TextFormat::ParseFromString(kBadFile, &proto));
  pb::DescriptorPool pool;
  const pb::FileDescriptor* bad = pool.BuildFile(proto);
  ASSERT_NE(bad, nullptr);

  const ConventionReport conv = CheckConventions({bad});
  EXPECT_TRUE(Mentions(conv.violations, "lanercnn.v1.Bad.camelCase: not snake_case"));
  EXPECT_FALSE(Mentions(conv.violations, "fine_name"));
  EXPECT_TRUE(Mentions(conv.violations, "value 0 is RED, not TRAFFIC_COLOR_UNSPECIFIED"));
  EXPECT_TRUE(Mentions(conv.violations, "value COLOR_BLUE lacks the prefix TRAFFIC_COLOR_"));
  EXPECT_FALSE(Mentions(conv.violations, "TRAFFIC_COLOR_GREEN"));
  EXPECT_TRUE(Mentions(conv.violations, "cc_enable_arenas not set"));
  EXPECT_EQ(conv.violations.size(), 5u) << Join(conv.violations);  // RED lacks the prefix too.

  // Built without source info: nothing is documented.
  const DocReport docs = CheckDocumentation({bad});
  EXPECT_EQ(docs.documented, 0);
  EXPECT_TRUE(Mentions(docs.undocumented, "lanercnn.v1.Bad.camelCase"));
  EXPECT_TRUE(Mentions(docs.undocumented, "lanercnn.v1.TRAFFIC_COLOR_GREEN"));
  EXPECT_TRUE(Mentions(docs.undocumented, "lanercnn.v1.BadService.Go"));
  EXPECT_EQ(docs.rpcs_without_codes, std::vector<std::string>{"lanercnn.v1.BadService.Go"});
}

// ---- The descriptor set with comments (built by proto/CMakeLists.txt) -------

class Protoset {
 public:
  Protoset() {
    std::ifstream in(LANERCNN_API_PROTOSET, std::ios::binary);
    if (!in) {
      error_ = std::string("cannot open ") + LANERCNN_API_PROTOSET;
      return;
    }
    if (!set_.ParseFromIstream(&in)) {
      error_ = "cannot parse the descriptor set";
      return;
    }
    // protoc writes files in dependency order.
    for (const pb::FileDescriptorProto& fp : set_.file()) {
      const pb::FileDescriptor* f = pool_.BuildFile(fp);
      if (f == nullptr) {
        error_ = "cannot build " + fp.name();
        return;
      }
      files_.push_back(f);
    }
  }
  const std::string& error() const { return error_; }
  const std::vector<const pb::FileDescriptor*>& files() const { return files_; }
  const pb::DescriptorPool& pool() const { return pool_; }
  std::vector<const pb::FileDescriptor*> Package(const std::string& package) const {
    std::vector<const pb::FileDescriptor*> out;
    for (const auto* f : files_) {
      if (f->package() == package) out.push_back(f);
    }
    return out;
  }

 private:
  pb::FileDescriptorSet set_;
  pb::DescriptorPool pool_;
  std::vector<const pb::FileDescriptor*> files_;
  std::string error_;
};

const Protoset& TheProtoset() {
  static const Protoset* set = new Protoset();
  return *set;
}

// ---- Convention tests ----------------------------------------------------------

TEST(ApiConventions, GeneratedFilesFollowNamingRules) {
  const auto files = GeneratedApiFiles();
  std::set<std::string> names;
  for (const auto* f : files) names.insert(f->name());
  for (const char* expected : {"lanercnn/v1/admin.proto", "lanercnn/v1/common.proto",
                               "lanercnn/v1/errors.proto", "lanercnn/v1/forecaster.proto",
                               "lanercnn/v1/map_service.proto"}) {
    EXPECT_TRUE(names.count(expected)) << expected << " not in the generated pool";
  }
  const ConventionReport n = CheckConventions(files);
  EXPECT_TRUE(n.violations.empty()) << Join(n.violations);
  // The walk really visited the API (guards against a vacuous pass).
  EXPECT_GE(n.messages, 30);
  EXPECT_GE(n.fields, 150);
  EXPECT_GE(n.enums, 9);
  EXPECT_GE(n.enum_values, 60);
}

TEST(ApiConventions, EveryProtoOnDiskIsInTheDescriptorSetAndFollowsTheRules) {
  const Protoset& set = TheProtoset();
  ASSERT_EQ(set.error(), "");
  std::set<std::string> on_disk;
  const auto dir = lanercnn::testing::SourcePath("proto/lanercnn/v1");
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() == ".proto") {
      on_disk.insert("lanercnn/v1/" + entry.path().filename().string());
    }
  }
  std::set<std::string> in_set;
  for (const auto* f : set.Package(kPackage)) in_set.insert(f->name());
  EXPECT_EQ(on_disk, in_set);
  EXPECT_GE(on_disk.size(), 5u);
  const ConventionReport n = CheckConventions(set.Package(kPackage));
  EXPECT_TRUE(n.violations.empty()) << Join(n.violations);
  EXPECT_EQ(n.files, static_cast<int>(on_disk.size()));
  EXPECT_GE(n.fields, 150);
}

TEST(ApiConventions, GeneratedAndSourceDescriptorsAgree) {
  // The library the server links is built from the same protos as the set.
  const Protoset& set = TheProtoset();
  ASSERT_EQ(set.error(), "");
  for (const auto* gen : GeneratedApiFiles()) {
    const pb::FileDescriptor* src = set.pool().FindFileByName(gen->name());
    ASSERT_NE(src, nullptr) << gen->name();
    pb::FileDescriptorProto a;
    pb::FileDescriptorProto b;
    gen->CopyTo(&a);
    src->CopyTo(&b);
    // protoc's descriptor set records json_name explicitly; fill it in on both.
    gen->CopyJsonNameTo(&a);
    src->CopyJsonNameTo(&b);
    MessageDifferencer diff;
    std::string report;
    diff.ReportDifferencesToString(&report);
    EXPECT_TRUE(diff.Compare(a, b)) << gen->name() << ":\n" << report;
  }
}

TEST(ApiConventions, EveryElementIsDocumented) {
  const Protoset& set = TheProtoset();
  ASSERT_EQ(set.error(), "");
  std::vector<const pb::FileDescriptor*> files = set.Package(kPackage);
  for (const auto* f : set.Package("google.rpc")) files.push_back(f);
  ASSERT_GE(files.size(), 7u);
  const DocReport r = CheckDocumentation(files);
  EXPECT_TRUE(r.undocumented.empty()) << "without a leading comment:\n" << Join(r.undocumented);
  EXPECT_TRUE(r.rpcs_without_codes.empty())
      << "RPC comments that do not list \"Status codes\":\n" << Join(r.rpcs_without_codes);
  EXPECT_GE(r.documented, 300);
}

TEST(ApiConventions, ErrorReasonNamesAreValidErrorInfoReasons) {
  // google.rpc.ErrorInfo.reason: UPPER_SNAKE_CASE, at most 63 characters.
  static const std::regex kReason("[A-Z][A-Z0-9_]+[A-Z0-9]");
  const pb::EnumDescriptor* e = lanercnn::v1::ErrorReason_descriptor();
  ASSERT_GE(e->value_count(), 10);
  for (int i = 0; i < e->value_count(); ++i) {
    const std::string& name = e->value(i)->name();
    EXPECT_TRUE(std::regex_match(name, kReason)) << name;
    EXPECT_LE(name.size(), 63u) << name;
  }
  EXPECT_EQ(lanercnn::v1::ErrorReason_Name(lanercnn::v1::ERROR_REASON_MAP_NOT_FOUND),
            "ERROR_REASON_MAP_NOT_FOUND");
}

// ---- Services ---------------------------------------------------------------------

enum class Kind { kUnary, kClientStreaming, kServerStreaming, kBidi };

struct MethodSpec {
  const char* service;
  const char* method;
  Kind kind;
  const char* input;
  const char* output;
};

TEST(ApiServices, MethodsExistWithTheirStreamingKinds) {
  const MethodSpec specs[] = {
      {"Forecaster", "Predict", Kind::kUnary, "PredictRequest", "PredictResponse"},
      {"Forecaster", "PredictStream", Kind::kBidi, "PredictRequest", "PredictStreamResponse"},
      {"Forecaster", "PredictBatch", Kind::kUnary, "PredictBatchRequest", "PredictBatchResponse"},
      {"MapService", "IngestMap", Kind::kClientStreaming, "IngestMapRequest",
       "IngestMapResponse"},
      {"MapService", "ListMaps", Kind::kUnary, "ListMapsRequest", "ListMapsResponse"},
      {"MapService", "GetMap", Kind::kUnary, "GetMapRequest", "MapInfo"},
      {"MapService", "DeleteMap", Kind::kUnary, "DeleteMapRequest", "DeleteMapResponse"},
      {"MapService", "QueryLanes", Kind::kUnary, "QueryLanesRequest", "QueryLanesResponse"},
      {"MapService", "ListMapVersions", Kind::kUnary, "ListMapVersionsRequest",
       "ListMapVersionsResponse"},
      {"Admin", "ReloadModel", Kind::kUnary, "ReloadModelRequest", "ReloadModelResponse"},
      {"Admin", "GetServerStatus", Kind::kUnary, "GetServerStatusRequest", "ServerStatus"},
  };
  const pb::DescriptorPool* pool = lanercnn::v1::PredictRequest::descriptor()->file()->pool();
  ASSERT_EQ(pool, pb::DescriptorPool::generated_pool());
  std::map<std::string, int> methods_per_service;
  for (const MethodSpec& s : specs) {
    SCOPED_TRACE(std::string(s.service) + "." + s.method);
    const std::string svc_name = std::string(kPackage) + "." + s.service;
    const pb::ServiceDescriptor* svc = pool->FindServiceByName(svc_name);
    ASSERT_NE(svc, nullptr);
    const pb::MethodDescriptor* m = svc->FindMethodByName(s.method);
    ASSERT_NE(m, nullptr);
    const bool cs = s.kind == Kind::kClientStreaming || s.kind == Kind::kBidi;
    const bool ss = s.kind == Kind::kServerStreaming || s.kind == Kind::kBidi;
    EXPECT_EQ(m->client_streaming(), cs);
    EXPECT_EQ(m->server_streaming(), ss);
    EXPECT_EQ(m->input_type()->full_name(), std::string(kPackage) + "." + s.input);
    EXPECT_EQ(m->output_type()->full_name(), std::string(kPackage) + "." + s.output);
    methods_per_service[svc_name] = svc->method_count();
  }
  // No method exists that this table does not pin down.
  EXPECT_EQ(methods_per_service["lanercnn.v1.Forecaster"], 3);
  EXPECT_EQ(methods_per_service["lanercnn.v1.MapService"], 6);
  EXPECT_EQ(methods_per_service["lanercnn.v1.Admin"], 2);
}

// Map versions: every read that takes a version tells "unset" (the latest)
// from any value, and the version lists are where clients look for them.
TEST(ApiServices, MapVersionFieldsHavePresenceAndTheirNumbers) {
  const pb::DescriptorPool* pool = pb::DescriptorPool::generated_pool();
  const struct {
    const char* message;
    const char* field;
    int number;
  } pinned[] = {{"PredictRequest", "map_version", 2},
                {"GetMapRequest", "version", 2},
                {"DeleteMapRequest", "version", 3},
                {"QueryLanesRequest", "map_version", 2}};
  for (const auto& p : pinned) {
    SCOPED_TRACE(std::string(p.message) + "." + p.field);
    const pb::Descriptor* d = pool->FindMessageTypeByName(std::string(kPackage) + "." + p.message);
    ASSERT_NE(d, nullptr);
    const pb::FieldDescriptor* f = d->FindFieldByName(p.field);
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->number(), p.number);
    EXPECT_EQ(f->type(), pb::FieldDescriptor::TYPE_INT64);
    EXPECT_TRUE(f->has_presence());
  }
  const pb::Descriptor* versions =
      pool->FindMessageTypeByName(std::string(kPackage) + ".ListMapVersionsResponse");
  ASSERT_NE(versions, nullptr);
  EXPECT_TRUE(versions->FindFieldByName("versions")->is_repeated());
  EXPECT_EQ(versions->FindFieldByName("versions")->message_type()->name(), "MapInfo");
  const pb::FieldDescriptor* pruned =
      lanercnn::v1::IngestMapResponse::descriptor()->FindFieldByName("pruned_versions");
  ASSERT_NE(pruned, nullptr);
  EXPECT_TRUE(pruned->is_repeated());
  EXPECT_EQ(pruned->number(), 15);
  EXPECT_NE(lanercnn::v1::ServerStatus::descriptor()->FindFieldByName("keep_map_versions"),
            nullptr);
}

TEST(ApiServices, GeneratedGrpcStubsHaveTheStreamingSignatures) {
  using lanercnn::v1::Forecaster;
  using lanercnn::v1::MapService;
  static_assert(std::is_same_v<
                decltype(std::declval<Forecaster::Stub&>().PredictStream(
                    std::declval<grpc::ClientContext*>())),
                std::unique_ptr<grpc::ClientReaderWriter<lanercnn::v1::PredictRequest,
                                                         lanercnn::v1::PredictStreamResponse>>>);
  static_assert(std::is_same_v<
                decltype(std::declval<MapService::Stub&>().IngestMap(
                    std::declval<grpc::ClientContext*>(),
                    std::declval<lanercnn::v1::IngestMapResponse*>())),
                std::unique_ptr<grpc::ClientWriter<lanercnn::v1::IngestMapRequest>>>);
  static_assert(std::is_same_v<decltype(std::declval<Forecaster::Stub&>().Predict(
                                   std::declval<grpc::ClientContext*>(),
                                   std::declval<const lanercnn::v1::PredictRequest&>(),
                                   std::declval<lanercnn::v1::PredictResponse*>())),
                               grpc::Status>);
  EXPECT_STREQ(Forecaster::service_full_name(), "lanercnn.v1.Forecaster");
  EXPECT_STREQ(MapService::service_full_name(), "lanercnn.v1.MapService");
  EXPECT_STREQ(lanercnn::v1::Admin::service_full_name(), "lanercnn.v1.Admin");
}

// ---- Round trips -----------------------------------------------------------------

lanercnn::v1::PredictRequest SampleRequest() {
  lanercnn::v1::PredictRequest req;
  req.set_map_id("DR_USA_Intersection_EP0");
  req.set_map_version(3);
  req.set_request_id("fleet-7/tick-120");
  req.set_num_modes(6);
  req.set_timeout_ms(100);
  req.add_target_actor_ids("veh-1");
  auto* a = req.add_actors();
  a->set_id("veh-1");
  a->set_type(lanercnn::v1::ACTOR_TYPE_VEHICLE);
  a->set_length(4.6);
  for (int i = 0; i < 20; ++i) {
    auto* s = a->add_states();
    s->set_timestamp_us(1'700'000'000'000'000 + 100'000 * i);
    s->set_x(1012.5 + 1.2 * i);
    s->set_y(-33.25);
    if (i == 0) s->set_heading(0.0);  // Explicitly zero: presence must survive.
    if (i == 19) {
      s->set_vx(12.0);
      s->set_vy(0.0);
    }
  }
  auto* p = req.add_actors();
  p->set_id("ped-2");
  p->set_type(lanercnn::v1::ACTOR_TYPE_PEDESTRIAN);
  auto* ps = p->add_states();
  ps->set_timestamp_us(1'700'000'000'001'900'000);
  ps->set_x(990.0);
  ps->set_y(-20.0);
  return req;
}

TEST(ApiRoundTrip, PredictRequestKeepsValuesAndExplicitPresence) {
  const lanercnn::v1::PredictRequest req = SampleRequest();
  std::string wire;
  ASSERT_TRUE(req.SerializeToString(&wire));
  lanercnn::v1::PredictRequest back;
  ASSERT_TRUE(back.ParseFromString(wire));
  EXPECT_TRUE(MessageDifferencer::Equals(req, back)) << back.DebugString();

  ASSERT_EQ(back.actors_size(), 2);
  const auto& veh = back.actors(0);
  ASSERT_EQ(veh.states_size(), 20);
  EXPECT_TRUE(veh.states(0).has_heading());
  EXPECT_EQ(veh.states(0).heading(), 0.0);
  EXPECT_FALSE(veh.states(1).has_heading());
  EXPECT_TRUE(veh.states(19).has_vy());
  EXPECT_EQ(veh.states(19).vy(), 0.0);
  EXPECT_FALSE(veh.states(18).has_vx());
  EXPECT_TRUE(veh.has_length());
  EXPECT_FALSE(veh.has_width());
  EXPECT_TRUE(back.has_map_version());
  EXPECT_FALSE(back.has_reference_time_us());
  EXPECT_EQ(back.actors(1).type(), lanercnn::v1::ACTOR_TYPE_PEDESTRIAN);

  // A set-to-zero optional is on the wire; an unset one is not.
  lanercnn::v1::ActorState with_zero;
  with_zero.set_heading(0.0);
  EXPECT_GT(with_zero.ByteSizeLong(), lanercnn::v1::ActorState().ByteSizeLong());
}

TEST(ApiRoundTrip, PredictRequestSurvivesJson) {
  const lanercnn::v1::PredictRequest req = SampleRequest();
  std::string json;
  ASSERT_TRUE(pb::util::MessageToJsonString(req, &json).ok());
  EXPECT_NE(json.find("\"targetActorIds\""), std::string::npos) << json;
  lanercnn::v1::PredictRequest back;
  ASSERT_TRUE(pb::util::JsonStringToMessage(json, &back).ok());
  EXPECT_TRUE(MessageDifferencer::Equals(req, back));
  EXPECT_TRUE(back.actors(0).states(0).has_heading());
}

lanercnn::v1::PredictResponse SampleResponse() {
  lanercnn::v1::PredictResponse resp;
  resp.set_request_id("fleet-7/tick-120");
  resp.set_map_id("DR_USA_Intersection_EP0");
  resp.set_map_version(3);
  resp.set_reference_time_us(1'700'000'000'001'900'000);
  auto* f = resp.add_forecasts();
  f->set_actor_id("veh-1");
  f->set_actor_type(lanercnn::v1::ACTOR_TYPE_VEHICLE);
  const double probs[] = {0.5, 0.3, 0.2};
  for (double pr : probs) {
    auto* m = f->add_modes();
    m->set_probability(pr);
    for (int i = 1; i <= 30; ++i) {
      auto* w = m->add_waypoints();
      w->set_t(0.1 * i);
      w->set_x(1035.3 + 1.2 * i);
      w->set_y(-33.25 + pr * i);
      w->set_heading(0.01 * i);
    }
  }
  auto* s = resp.add_skipped_actors();
  s->set_actor_id("ped-2");
  s->set_reason(lanercnn::v1::FORECAST_SKIP_REASON_NOT_REQUESTED);
  s->set_message("not in target_actor_ids");
  auto* model = resp.mutable_model();
  model->set_name("lanercnn");
  model->set_version(4);
  model->set_horizon_seconds(3.0);
  model->set_output_rate_hz(10);
  model->mutable_loaded_time()->set_seconds(1'700'000'000);
  auto* t = resp.mutable_timings();
  t->set_validation_us(40);
  t->set_network_us(5300);
  t->set_total_us(9100);
  return resp;
}

TEST(ApiRoundTrip, PredictResponseRoundTrips) {
  const lanercnn::v1::PredictResponse resp = SampleResponse();
  lanercnn::v1::PredictResponse back;
  ASSERT_TRUE(back.ParseFromString(resp.SerializeAsString()));
  EXPECT_TRUE(MessageDifferencer::Equals(resp, back));
  ASSERT_EQ(back.forecasts_size(), 1);
  ASSERT_EQ(back.forecasts(0).modes_size(), 3);
  double sum = 0;
  for (const auto& m : back.forecasts(0).modes()) {
    sum += m.probability();
    ASSERT_EQ(m.waypoints_size(), 30);
    EXPECT_DOUBLE_EQ(m.waypoints(29).t(), 3.0);
  }
  EXPECT_DOUBLE_EQ(sum, 1.0);
  EXPECT_EQ(back.skipped_actors(0).reason(), lanercnn::v1::FORECAST_SKIP_REASON_NOT_REQUESTED);
  EXPECT_EQ(back.timings().total_us(), 9100);
  EXPECT_EQ(back.model().loaded_time().seconds(), 1'700'000'000);

  // A different message must not compare equal (the comparison is real).
  lanercnn::v1::PredictResponse changed = back;
  changed.mutable_forecasts(0)->mutable_modes(2)->mutable_waypoints(7)->set_x(0.0);
  EXPECT_FALSE(MessageDifferencer::Equals(resp, changed));
}

// ---- google.rpc wire compatibility --------------------------------------------------

google::rpc::BadRequest SampleBadRequest() {
  google::rpc::BadRequest br;
  auto* v = br.add_field_violations();
  v->set_field("actors[3].states[7].x");
  v->set_description("actor 'veh-17': x is NaN");
  auto* v2 = br.add_field_violations();
  v2->set_field("num_modes");
  v2->set_description("num_modes 9 is outside 0..6");
  return br;
}

TEST(GoogleRpc, StatusWithPackedBadRequestRoundTripsThroughAny) {
  google::rpc::Status status;
  status.set_code(grpc::StatusCode::INVALID_ARGUMENT);
  status.set_message("2 invalid fields");
  ASSERT_TRUE(status.add_details()->PackFrom(SampleBadRequest()));
  google::rpc::ErrorInfo info;
  info.set_reason(lanercnn::v1::ErrorReason_Name(lanercnn::v1::ERROR_REASON_INVALID_FIELD));
  info.set_domain("lanercnn.v1");
  (*info.mutable_metadata())["actor_id"] = "veh-17";
  ASSERT_TRUE(status.add_details()->PackFrom(info));

  EXPECT_EQ(status.details(0).type_url(), "type.googleapis.com/google.rpc.BadRequest");
  EXPECT_EQ(status.details(1).type_url(), "type.googleapis.com/google.rpc.ErrorInfo");

  google::rpc::Status back;
  ASSERT_TRUE(back.ParseFromString(status.SerializeAsString()));
  EXPECT_EQ(back.code(), 3);
  EXPECT_EQ(back.message(), "2 invalid fields");
  ASSERT_EQ(back.details_size(), 2);
  EXPECT_TRUE(back.details(0).Is<google::rpc::BadRequest>());
  EXPECT_FALSE(back.details(0).Is<google::rpc::ErrorInfo>());
  google::rpc::BadRequest br;
  ASSERT_TRUE(back.details(0).UnpackTo(&br));
  EXPECT_TRUE(MessageDifferencer::Equals(br, SampleBadRequest()));
  EXPECT_EQ(br.field_violations(0).field(), "actors[3].states[7].x");
  google::rpc::ErrorInfo info_back;
  EXPECT_FALSE(back.details(1).UnpackTo(&br)) << "an ErrorInfo must not unpack as BadRequest";
  ASSERT_TRUE(back.details(1).UnpackTo(&info_back));
  EXPECT_EQ(info_back.reason(), "ERROR_REASON_INVALID_FIELD");
  EXPECT_EQ(info_back.metadata().at("actor_id"), "veh-17");

  // Through a grpc::Status trailer, as the server sends it.
  grpc::Status grpc_status;
  ASSERT_TRUE(grpc::SetErrorDetails(status, &grpc_status).ok());
  EXPECT_EQ(grpc_status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(grpc_status.error_message(), "2 invalid fields");
  google::rpc::Status extracted;
  ASSERT_TRUE(grpc::ExtractErrorDetails(grpc_status, &extracted).ok());
  EXPECT_TRUE(MessageDifferencer::Equals(extracted, status));
}

TEST(GoogleRpc, WireFormatMatchesThePublicFieldNumbers) {
  // Hand-encoded with the googleapis field numbers:
  //   FieldViolation{field=1 "a", description=2 "b"}, BadRequest{field_violations=1},
  //   Status{code=1 varint, message=2 "m", details=3 Any{type_url=1, value=2}}.
  google::rpc::BadRequest br;
  auto* v = br.add_field_violations();
  v->set_field("a");
  v->set_description("b");
  const std::string fv_bytes("\x0a\x01" "a" "\x12\x01" "b", 6);
  const std::string br_bytes = std::string("\x0a\x06", 2) + fv_bytes;
  EXPECT_EQ(br.SerializeAsString(), br_bytes);

  google::rpc::Status st;
  st.set_code(3);
  st.set_message("m");
  st.add_details()->PackFrom(br);
  const std::string url = "type.googleapis.com/google.rpc.BadRequest";
  const std::string any_bytes = std::string("\x0a", 1) + static_cast<char>(url.size()) + url +
                                std::string("\x12", 1) + static_cast<char>(br_bytes.size()) +
                                br_bytes;
  const std::string st_bytes = std::string("\x08\x03\x12\x01m\x1a", 6) +
                               static_cast<char>(any_bytes.size()) + any_bytes;
  EXPECT_EQ(st.SerializeAsString(), st_bytes);

  // And bytes written by any other implementation parse back.
  google::rpc::Status parsed;
  ASSERT_TRUE(parsed.ParseFromString(st_bytes));
  google::rpc::BadRequest parsed_br;
  ASSERT_TRUE(parsed.details(0).UnpackTo(&parsed_br));
  EXPECT_EQ(parsed_br.field_violations(0).description(), "b");
}

TEST(GoogleRpc, DetailMessagesHaveTheStandardFieldNumbers) {
  struct Field {
    const pb::Descriptor* message;
    const char* name;
    int number;
    pb::FieldDescriptor::Type type;
  };
  using FD = pb::FieldDescriptor;
  const Field fields[] = {
      {google::rpc::Status::descriptor(), "code", 1, FD::TYPE_INT32},
      {google::rpc::Status::descriptor(), "message", 2, FD::TYPE_STRING},
      {google::rpc::Status::descriptor(), "details", 3, FD::TYPE_MESSAGE},
      {google::rpc::BadRequest::descriptor(), "field_violations", 1, FD::TYPE_MESSAGE},
      {google::rpc::BadRequest::FieldViolation::descriptor(), "field", 1, FD::TYPE_STRING},
      {google::rpc::BadRequest::FieldViolation::descriptor(), "description", 2, FD::TYPE_STRING},
      {google::rpc::ErrorInfo::descriptor(), "reason", 1, FD::TYPE_STRING},
      {google::rpc::ErrorInfo::descriptor(), "domain", 2, FD::TYPE_STRING},
      {google::rpc::ErrorInfo::descriptor(), "metadata", 3, FD::TYPE_MESSAGE},
      {google::rpc::RetryInfo::descriptor(), "retry_delay", 1, FD::TYPE_MESSAGE},
      {google::rpc::QuotaFailure::descriptor(), "violations", 1, FD::TYPE_MESSAGE},
      {google::rpc::QuotaFailure::Violation::descriptor(), "subject", 1, FD::TYPE_STRING},
      {google::rpc::QuotaFailure::Violation::descriptor(), "description", 2, FD::TYPE_STRING},
      {google::rpc::ResourceInfo::descriptor(), "resource_type", 1, FD::TYPE_STRING},
      {google::rpc::ResourceInfo::descriptor(), "resource_name", 2, FD::TYPE_STRING},
      {google::rpc::ResourceInfo::descriptor(), "owner", 3, FD::TYPE_STRING},
      {google::rpc::ResourceInfo::descriptor(), "description", 4, FD::TYPE_STRING},
  };
  for (const Field& f : fields) {
    const FD* fd = f.message->FindFieldByName(f.name);
    ASSERT_NE(fd, nullptr) << f.message->full_name() << "." << f.name;
    EXPECT_EQ(fd->number(), f.number) << fd->full_name();
    EXPECT_EQ(fd->type(), f.type) << fd->full_name();
  }
  EXPECT_EQ(google::rpc::Status::descriptor()->FindFieldByName("details")->message_type()->full_name(),
            "google.protobuf.Any");
  EXPECT_TRUE(google::rpc::ErrorInfo::descriptor()->FindFieldByName("metadata")->is_map());
  EXPECT_EQ(google::rpc::RetryInfo::descriptor()
                ->FindFieldByName("retry_delay")
                ->message_type()
                ->full_name(),
            "google.protobuf.Duration");
}

TEST(ApiRoundTrip, StreamResponseCarriesPerTickStatus) {
  lanercnn::v1::PredictStreamResponse tick;
  tick.set_sequence(41);
  tick.set_request_id("fleet-7/tick-161");
  tick.mutable_status()->set_code(grpc::StatusCode::INVALID_ARGUMENT);
  tick.mutable_status()->set_message("1 invalid field");
  ASSERT_TRUE(tick.mutable_status()->add_details()->PackFrom(SampleBadRequest()));
  lanercnn::v1::PredictStreamResponse back;
  ASSERT_TRUE(back.ParseFromString(tick.SerializeAsString()));
  EXPECT_TRUE(MessageDifferencer::Equals(tick, back));
  EXPECT_FALSE(back.has_response());
  google::rpc::BadRequest br;
  ASSERT_TRUE(back.status().details(0).UnpackTo(&br));
  EXPECT_EQ(br.field_violations_size(), 2);

  lanercnn::v1::PredictStreamResponse ok;
  ok.set_sequence(42);
  *ok.mutable_response() = SampleResponse();
  ok.mutable_status();  // code 0 = OK
  ASSERT_TRUE(back.ParseFromString(ok.SerializeAsString()));
  EXPECT_TRUE(back.has_response());
  EXPECT_EQ(back.status().code(), 0);
  EXPECT_EQ(back.response().forecasts(0).modes_size(), 3);
}

// ---- docs/api.md examples parse against the protos ------------------------------------

TEST(ApiDocs, TextprotoExamplesParse) {
  // Every ```textproto block in docs/api.md starts with a
  // "# proto-message: lanercnn.v1.X" line and must parse as that message.
  const std::string doc =
      lanercnn::testing::ReadTextFile(lanercnn::testing::SourcePath("docs/api.md"));
  static const std::regex kBlock("```textproto\\n# proto-message: ([A-Za-z0-9_.]+)\\n([^`]*)```");
  int parsed = 0;
  std::set<std::string> types;
  for (auto it = std::sregex_iterator(doc.begin(), doc.end(), kBlock); it != std::sregex_iterator();
       ++it) {
    const std::string type = (*it)[1];
    const std::string body = (*it)[2];
    SCOPED_TRACE(type);
    const pb::Descriptor* d = pb::DescriptorPool::generated_pool()->FindMessageTypeByName(type);
    ASSERT_NE(d, nullptr) << "unknown message type in docs/api.md";
    std::unique_ptr<pb::Message> msg(pb::MessageFactory::generated_factory()->GetPrototype(d)->New());
    pb::TextFormat::Parser parser;
    parser.AllowUnknownExtension(false);
    EXPECT_TRUE(parser.ParseFromString(body, msg.get())) << body;
    EXPECT_GT(msg->ByteSizeLong(), 0u);
    types.insert(type);
    ++parsed;
  }
  EXPECT_GE(parsed, 3);
  EXPECT_TRUE(types.count("lanercnn.v1.PredictRequest"));
  EXPECT_TRUE(types.count("lanercnn.v1.PredictResponse"));
}

TEST(ApiDocs, JsonExamplesParse) {
  // A ```json block right after "<!-- proto-message: lanercnn.v1.X -->" must
  // parse as X with the proto3 JSON mapping (unknown fields rejected).
  const std::string doc =
      lanercnn::testing::ReadTextFile(lanercnn::testing::SourcePath("docs/api.md"));
  static const std::regex kBlock(
      "<!-- proto-message: ([A-Za-z0-9_.]+) -->\\n```json\\n([^`]*)```");
  int parsed = 0;
  for (auto it = std::sregex_iterator(doc.begin(), doc.end(), kBlock); it != std::sregex_iterator();
       ++it) {
    const std::string type = (*it)[1];
    SCOPED_TRACE(type);
    const pb::Descriptor* d = pb::DescriptorPool::generated_pool()->FindMessageTypeByName(type);
    ASSERT_NE(d, nullptr) << "unknown message type in docs/api.md";
    std::unique_ptr<pb::Message> msg(pb::MessageFactory::generated_factory()->GetPrototype(d)->New());
    pb::util::JsonParseOptions options;
    options.ignore_unknown_fields = false;
    const auto status = pb::util::JsonStringToMessage((*it)[2].str(), msg.get(), options);
    EXPECT_TRUE(status.ok()) << status.ToString();
    EXPECT_GT(msg->ByteSizeLong(), 0u);
    ++parsed;
  }
  EXPECT_GE(parsed, 1);
}

}  // namespace
