// The weights file: round trips through our writer, a byte buffer built by hand
// from the public spec (so the format is checked against the spec, not only
// against ourselves), every malformed input refused with a named problem, the
// checked loading helper, and atomic writes.
#include "lanercnn/model/safetensors.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "test_support.h"

namespace lanercnn::model {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

constexpr std::string_view kName = "bad.safetensors";

std::string U64(uint64_t v) {
  std::string s(8, '\0');
  for (int i = 0; i < 8; ++i) s[i] = static_cast<char>((v >> (8 * i)) & 0xFF);
  return s;
}

// A file made of `header` (as given, no padding added) and `data`.
std::string File(const std::string& header, const std::string& data = "") {
  return U64(header.size()) + header + data;
}

template <typename T>
std::string Bytes(const std::vector<T>& values) {
  std::string s(values.size() * sizeof(T), '\0');
  if (!values.empty()) std::memcpy(s.data(), values.data(), s.size());
  return s;
}

std::string Tensor(const std::string& name, const std::string& dtype, const std::string& shape,
                   uint64_t begin, uint64_t end) {
  return "\"" + name + "\":{\"dtype\":\"" + dtype + "\",\"shape\":" + shape +
         ",\"data_offsets\":[" + std::to_string(begin) + "," + std::to_string(end) + "]}";
}

SafetensorsFile ParseOk(std::string bytes) {
  auto file = SafetensorsFile::Parse(std::move(bytes), "test.safetensors");
  EXPECT_TRUE(file.ok()) << file.status();
  if (!file.ok()) std::abort();
  return *std::move(file);
}

// Parse must refuse `bytes` with `code`, naming the file and containing `problem`.
void ExpectRejected(const std::string& bytes, absl::StatusCode code, const std::string& problem) {
  auto file = SafetensorsFile::Parse(bytes, kName);
  ASSERT_FALSE(file.ok()) << "accepted; wanted: " << problem;
  EXPECT_EQ(file.status().code(), code) << file.status();
  EXPECT_THAT(file.status().message(), HasSubstr(std::string(kName))) << file.status();
  EXPECT_THAT(file.status().message(), HasSubstr(problem)) << file.status();
}

void ExpectInvalid(const std::string& header, const std::string& data, const std::string& problem) {
  SCOPED_TRACE(header);
  ExpectRejected(File(header, data), absl::StatusCode::kInvalidArgument, problem);
}

// ---- Round trip -------------------------------------------------------------------

TEST(SafetensorsTest, RoundTripKeepsValuesShapesMetadataAndLayout) {
  // A non-square matrix with entry (r, c) = 10 r + c: a transposed or
  // column-major write would put different numbers in the same places.
  Eigen::MatrixXf w(2, 3);
  w << 0, 1, 2, 10, 11, 12;
  Eigen::VectorXf b(3);
  b << -1.5f, 0.25f, 3e8f;

  SafetensorsWriter writer;
  ASSERT_TRUE(writer.AddMatrix("layer.weight", w).ok());
  ASSERT_TRUE(writer.AddVector("layer.bias", b).ok());
  writer.SetMetadata("format", "pt");
  writer.SetConfigJson(R"({"hidden": 128})");
  auto bytes = writer.Serialize();
  ASSERT_TRUE(bytes.ok()) << bytes.status();

  // The data buffer starts 8-byte aligned.
  uint64_t header_len = 0;
  std::memcpy(&header_len, bytes->data(), 8);
  EXPECT_EQ((8 + header_len) % 8, 0u);

  SafetensorsFile file = ParseOk(*bytes);
  ASSERT_EQ(file.tensors().size(), 2u);
  EXPECT_EQ(file.tensors()[0].name, "layer.bias");  // Sorted by name.
  const TensorView* tw = file.Find("layer.weight");
  ASSERT_NE(tw, nullptr);
  EXPECT_EQ(tw->dtype, DType::kF32);
  EXPECT_EQ(tw->shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(tw->num_elements(), 6);
  // Row-major on disk, as PyTorch writes it.
  std::vector<float> raw(6);
  ASSERT_EQ(tw->bytes.size(), 24u);
  std::memcpy(raw.data(), tw->bytes.data(), 24);
  EXPECT_EQ(raw, (std::vector<float>{0, 1, 2, 10, 11, 12}));

  auto read_w = file.ReadMatrix("layer.weight", 2, 3);
  ASSERT_TRUE(read_w.ok()) << read_w.status();
  EXPECT_EQ(read_w->rows(), 2);
  EXPECT_EQ(read_w->cols(), 3);
  EXPECT_EQ((*read_w)(1, 0), 10.0f);
  EXPECT_EQ((*read_w)(0, 2), 2.0f);
  EXPECT_TRUE(read_w->isApprox(w, 0.0f));
  auto read_b = file.ReadVector("layer.bias", 3);
  ASSERT_TRUE(read_b.ok()) << read_b.status();
  EXPECT_EQ(*read_b, b);

  EXPECT_EQ(file.metadata().size(), 2u);
  EXPECT_EQ(file.metadata().at("format"), "pt");
  EXPECT_EQ(file.metadata().at(std::string(kConfigMetadataKey)), R"({"hidden": 128})");
  auto config = file.ConfigJson();
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(*config, R"({"hidden": 128})");
}

TEST(SafetensorsTest, RoundTripOtherDtypesScalarsAndEmptyTensors) {
  SafetensorsWriter writer;
  ASSERT_TRUE(writer.AddTensor("ids", DType::kI64, {3}, Bytes<int64_t>({1, -2, 3})).ok());
  ASSERT_TRUE(writer.AddTensor("flag", DType::kBool, {}, std::string(1, '\1')).ok());
  ASSERT_TRUE(writer.AddTensor("half", DType::kF16, {1}, Bytes<uint16_t>({0x3C00})).ok());
  ASSERT_TRUE(writer.AddMatrix("empty", Eigen::MatrixXf(0, 3)).ok());
  auto bytes = writer.Serialize();
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  SafetensorsFile file = ParseOk(*bytes);
  ASSERT_EQ(file.tensors().size(), 4u);

  const TensorView* ids = file.Find("ids");
  ASSERT_NE(ids, nullptr);
  EXPECT_EQ(ids->dtype, DType::kI64);
  EXPECT_EQ(ids->bytes, Bytes<int64_t>({1, -2, 3}));
  // Larger elements are laid out first, so each tensor sits at a multiple of
  // its element size from the (8-byte aligned) start of the data.
  const char* data_start = ids->bytes.data();
  for (const TensorView& t : file.tensors()) {
    EXPECT_GE(t.bytes.data(), data_start) << t.name;
    EXPECT_EQ((t.bytes.data() - data_start) % static_cast<ptrdiff_t>(DTypeSize(t.dtype)), 0)
        << t.name;
  }
  const TensorView* flag = file.Find("flag");
  ASSERT_NE(flag, nullptr);
  EXPECT_TRUE(flag->shape.empty());
  EXPECT_EQ(flag->num_elements(), 1);
  auto half = file.ReadVector("half", 1);
  ASSERT_TRUE(half.ok()) << half.status();
  EXPECT_EQ((*half)(0), 1.0f);
  auto empty = file.ReadMatrix("empty", 0, 3);
  ASSERT_TRUE(empty.ok()) << empty.status();
  EXPECT_EQ(empty->size(), 0);
  EXPECT_TRUE(file.metadata().empty());
}

TEST(SafetensorsTest, CopiesAndMovesKeepTheViewsValid) {
  SafetensorsWriter writer;
  Eigen::MatrixXf m(1, 1);
  m << 7;
  ASSERT_TRUE(writer.AddMatrix("m", m).ok());
  SafetensorsFile file = ParseOk(*writer.Serialize());
  SafetensorsFile copy = file;
  SafetensorsFile moved = std::move(file);
  EXPECT_EQ((*moved.ReadMatrix("m", 1, 1))(0, 0), 7.0f);
  EXPECT_EQ((*copy.ReadMatrix("m", 1, 1))(0, 0), 7.0f);
}

// ---- Against the spec ---------------------------------------------------------------

TEST(SafetensorsTest, ParsesAHandBuiltSpecFile) {
  // Built byte by byte from the spec: u64 LE header length, JSON header padded
  // with spaces, then the tensors' little-endian bytes in offset order.
  const std::string data = Bytes<float>({1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f}) +  // a: [0, 24)
                           Bytes<double>({0.5, -4.0}) +                          // d: [24, 40)
                           Bytes<uint16_t>({0x3C00, 0xC000, 0x7BFF, 0x0001}) +   // h: [40, 48)
                           Bytes<uint16_t>({0x3F80, 0xC040, 0x4049, 0x0000}) +   // bf: [48, 56)
                           std::string(1, '\x7f');                               // s: [56, 57)
  std::string header =
      "{\"__metadata__\":{\"format\":\"pt\"}," + Tensor("a", "F32", "[3, 2]", 0, 24) + "," +
      Tensor("d", "F64", "[2]", 24, 40) + "," + Tensor("h", "F16", "[2,2]", 40, 48) + "," +
      Tensor("bf", "BF16", "[4]", 48, 56) + "," + Tensor("s", "I8", "[]", 56, 57) + "}";
  header.append(13, ' ');
  std::string bytes = U64(header.size()) + header + data;

  SafetensorsFile file = ParseOk(bytes);
  EXPECT_EQ(file.metadata(), (std::map<std::string, std::string>{{"format", "pt"}}));
  ASSERT_EQ(file.tensors().size(), 5u);

  // [3, 2] row-major: rows are (1, 2), (3, 4), (5, 6).
  auto a = file.ReadMatrix("a", 3, 2);
  ASSERT_TRUE(a.ok()) << a.status();
  Eigen::MatrixXf expected_a(3, 2);
  expected_a << 1, 2, 3, 4, 5, 6;
  EXPECT_EQ(*a, expected_a);

  auto d = file.ReadVector("d", 2);
  ASSERT_TRUE(d.ok()) << d.status();
  EXPECT_EQ((*d)(0), 0.5f);
  EXPECT_EQ((*d)(1), -4.0f);

  // F16: 0x3C00 = 1, 0xC000 = -2, 0x7BFF = 65504 (largest), 0x0001 = 2^-24 (smallest subnormal).
  auto h = file.ReadMatrix("h", 2, 2);
  ASSERT_TRUE(h.ok()) << h.status();
  EXPECT_EQ((*h)(0, 0), 1.0f);
  EXPECT_EQ((*h)(0, 1), -2.0f);
  EXPECT_EQ((*h)(1, 0), 65504.0f);
  EXPECT_EQ((*h)(1, 1), std::ldexp(1.0f, -24));

  // BF16: the top half of a float. 0x3F80 = 1, 0xC040 = -3, 0x4049 = 3.140625.
  auto bf = file.ReadVector("bf", 4);
  ASSERT_TRUE(bf.ok()) << bf.status();
  EXPECT_EQ((*bf)(0), 1.0f);
  EXPECT_EQ((*bf)(1), -3.0f);
  EXPECT_EQ((*bf)(2), 3.140625f);
  EXPECT_EQ((*bf)(3), 0.0f);

  const TensorView* s = file.Find("s");
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->dtype, DType::kI8);
  EXPECT_TRUE(s->shape.empty());
  EXPECT_EQ(s->bytes, std::string(1, '\x7f'));
}

TEST(SafetensorsTest, WriterOutputIsTheSpecLayoutByteForByte) {
  SafetensorsWriter writer;
  Eigen::VectorXf v(2);
  v << 1.0f, 2.0f;
  ASSERT_TRUE(writer.AddVector("v", v).ok());
  writer.SetMetadata("k", "x");
  std::string header =
      R"({"__metadata__":{"k":"x"},"v":{"data_offsets":[0,8],"dtype":"F32","shape":[2]}})";
  header.append((8 - header.size() % 8) % 8, ' ');  // Data starts 8-byte aligned.
  EXPECT_EQ(*writer.Serialize(), U64(header.size()) + header + Bytes<float>({1.0f, 2.0f}));
}

TEST(SafetensorsTest, HalfPrecisionSpecialValues) {
  const std::string data =
      Bytes<uint16_t>({0x7C00, 0xFC00, 0x7E00, 0x8000, 0x03FF, 0x0400, 0x3555});
  const std::string header = "{" + Tensor("h", "F16", "[7]", 0, 14) + "}";
  SafetensorsFile file = ParseOk(File(header, data));
  auto h = file.ReadVector("h", 7);
  ASSERT_TRUE(h.ok()) << h.status();
  EXPECT_EQ((*h)(0), std::numeric_limits<float>::infinity());
  EXPECT_EQ((*h)(1), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan((*h)(2)));
  EXPECT_EQ((*h)(3), 0.0f);
  EXPECT_TRUE(std::signbit((*h)(3)));
  EXPECT_EQ((*h)(4), 1023.0f * std::ldexp(1.0f, -24));  // Largest subnormal.
  EXPECT_EQ((*h)(5), std::ldexp(1.0f, -14));            // Smallest normal.
  EXPECT_EQ((*h)(6), 0.333251953125f);
}

TEST(SafetensorsTest, AcceptsEmptyHeaderAndTrailingSpaces) {
  EXPECT_TRUE(SafetensorsFile::Parse(File("{}"), kName).ok());
  EXPECT_TRUE(SafetensorsFile::Parse(File("{}      "), kName).ok());
  EXPECT_TRUE(SafetensorsFile::Parse(File("{ \"__metadata__\" : { } }"), kName).ok());
}

// ---- Malformed input ----------------------------------------------------------------

TEST(SafetensorsTest, RejectsTruncatedAndOversizedHeaders) {
  ExpectRejected("", absl::StatusCode::kDataLoss, "shorter than the 8-byte header length");
  ExpectRejected("\x02\0\0\0\0\0\0", absl::StatusCode::kDataLoss, "shorter than");
  ExpectRejected(U64(100) + "{}", absl::StatusCode::kDataLoss,
                 "header length 100 is larger than the 2 bytes");
  ExpectRejected(U64(kMaxHeaderBytes + 1) + "{}", absl::StatusCode::kInvalidArgument,
                 "exceeds the 100000000-byte limit");
  ExpectRejected(U64(std::numeric_limits<uint64_t>::max()), absl::StatusCode::kInvalidArgument,
                 "limit");
  ExpectRejected(U64(0), absl::StatusCode::kInvalidArgument, "header is empty");
}

TEST(SafetensorsTest, RejectsHeadersThatAreNotAJsonObject) {
  ExpectInvalid("[1, 2]", "", "must begin with '{'");
  ExpectInvalid(" {}", "", "must begin with '{'");
  ExpectInvalid("{not json}", "", "not valid JSON");
  ExpectInvalid("{\"a\":", "", "must be a JSON object followed only by space padding");
  ExpectInvalid("{}\n", "", "followed only by space padding");
  ExpectInvalid("{} x}", "", "not valid JSON");
  ExpectInvalid("{}{}", "", "not valid JSON");
  ExpectInvalid(std::string("{\"\xff\":1}"), "", "not valid JSON");  // Not UTF-8.
  ExpectInvalid(std::string("{\0}", 3), "", "not valid JSON");
}

TEST(SafetensorsTest, RejectsWrongTypesInTheHeader) {
  ExpectInvalid(R"({"a":1})", "", "tensor 'a': entry must be an object, not a number");
  ExpectInvalid(R"({"a":[1]})", "", "entry must be an object, not an array");
  ExpectInvalid(R"({"a":{"dtype":3,"shape":[],"data_offsets":[0,4]}})", "",
                "\"dtype\" must be a string, not a number");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":4,"data_offsets":[0,4]}})", "",
                "\"shape\" must be an array of non-negative integers, not a number");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", "",
                "\"shape\" entries must be non-negative integers, not a negative number");
  ExpectInvalid(
      R"({"a":{"dtype":"F32","shape":[1.5],"data_offsets":[0,4]}})", "",
      "entries must be non-negative integers, not the non-integer or out-of-range number 1.5");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[1e0],"data_offsets":[0,4]}})", "",
                "out-of-range number 1e0");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":["1"],"data_offsets":[0,4]}})", "",
                "entries must be non-negative integers, not a string");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[[1]],"data_offsets":[0,4]}})", "", "not an array");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[],"data_offsets":[0,4,8]}})", "", "2 entries");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[],"data_offsets":[0]}})", "", "2 entries");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[],"data_offsets":[-4,0]}})", "", "negative");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[]}})", "", "tensor 'a': missing \"data_offsets\"");
  ExpectInvalid(R"({"a":{"shape":[],"data_offsets":[0,4]}})", "", "missing \"dtype\"");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[],"data_offsets":[0,4],"x":1}})", "",
                "unknown field 'x'");
  ExpectInvalid(R"({"__metadata__":[]})", "", "__metadata__ must be an object of strings");
  ExpectInvalid(R"({"__metadata__":{"k":1}})", "", "__metadata__ value of 'k' must be a string");
  ExpectInvalid(R"({"__metadata__":{"k":null}})", "", "must be a string, not null");
  ExpectInvalid(R"({"":{"dtype":"F32","shape":[],"data_offsets":[0,4]}})", std::string(4, '\0'),
                "empty name");
  ExpectInvalid(R"({"a":{"dtype":"F8_E4M3","shape":[],"data_offsets":[0,1]}})",
                std::string(1, '\0'), "tensor 'a': unsupported dtype 'F8_E4M3'");
  ExpectInvalid(R"({"a":{"dtype":"f32","shape":[],"data_offsets":[0,4]}})", std::string(4, '\0'),
                "unsupported dtype");
}

TEST(SafetensorsTest, RejectsDuplicateKeys) {
  const std::string data(4, '\0');
  ExpectInvalid("{" + Tensor("a", "F32", "[]", 0, 4) + "," + Tensor("a", "F32", "[]", 0, 4) + "}",
                data, "duplicate key 'a'");
  ExpectInvalid(R"({"a":{"dtype":"F32","dtype":"F32","shape":[],"data_offsets":[0,4]}})", data,
                "tensor 'a': duplicate key 'dtype'");
  ExpectInvalid(R"({"__metadata__":{"k":"1","k":"2"}})", "", "duplicate key 'k'");
  ExpectInvalid(R"({"__metadata__":{},"__metadata__":{}})", "", "duplicate key '__metadata__'");
}

TEST(SafetensorsTest, RejectsOverflowingShapes) {
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[4611686018427387904,4],"data_offsets":[0,0]}})", "",
                "tensor 'a': shape [4611686018427387904, 4] overflows 64 bits");
  // Fits int64 as an element count, but not once multiplied by 8 bytes.
  ExpectInvalid(R"({"a":{"dtype":"F64","shape":[4611686018427387904],"data_offsets":[0,0]}})", "",
                "overflows");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[18446744073709551615],"data_offsets":[0,0]}})", "",
                "dimension 18446744073709551615 is too large");
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":[18446744073709551616],"data_offsets":[0,0]}})", "",
                "out-of-range number 18446744073709551616");
  // A zero dimension makes the product 0 however large the others are.
  EXPECT_TRUE(
      SafetensorsFile::Parse(
          File(R"({"a":{"dtype":"F32","shape":[0,9223372036854775807],"data_offsets":[0,0]}})"),
          kName)
          .ok());
  std::string many = "[";
  for (size_t i = 0; i <= kMaxTensorRank; ++i) many += i == 0 ? "1" : ",1";
  many += "]";
  ExpectInvalid(R"({"a":{"dtype":"F32","shape":)" + many + R"(,"data_offsets":[0,4]}})",
                std::string(4, '\0'), "more than 64 dimensions");
}

TEST(SafetensorsTest, RejectsBadOffsets) {
  const std::string d8(8, '\0'), d12(12, '\0');
  // Size mismatch: F32 [2] is 8 bytes.
  ExpectInvalid("{" + Tensor("a", "F32", "[2]", 0, 4) + "}", std::string(4, '\0'),
                "tensor 'a': data_offsets [0, 4] span 4 bytes, but F32 [2] needs 8");
  ExpectInvalid("{" + Tensor("a", "F32", "[2]", 8, 0) + "}", d8, "end before begin");
  ExpectInvalid("{" + Tensor("a", "F32", "[1]", 4, 8) + "}", d8,
                "first tensor must start at offset 0");
  ExpectInvalid(
      "{" + Tensor("a", "F32", "[2]", 0, 8) + "," + Tensor("b", "F32", "[2]", 4, 12) + "}", d12,
      "tensor 'b': data_offsets [4, 12] overlap tensor 'a', which ends at 8");
  ExpectInvalid(
      "{" + Tensor("a", "F32", "[1]", 0, 4) + "," + Tensor("b", "F32", "[1]", 8, 12) + "}", d12,
      "leave a gap after tensor 'a', which ends at 4");
  // Two tensors on the same bytes.
  ExpectInvalid("{" + Tensor("a", "F32", "[2]", 0, 8) + "," + Tensor("b", "F32", "[2]", 0, 8) + "}",
                d8, "overlap");
  // Offsets past the end of the file: truncated.
  ExpectRejected(File("{" + Tensor("a", "F32", "[2]", 0, 8) + "}", std::string(4, '\0')),
                 absl::StatusCode::kDataLoss,
                 "reach past the end of the 4-byte data buffer (truncated file?)");
  ExpectRejected(
      File("{" + Tensor("a", "U8", "[1]", 18446744073709551614ull, 18446744073709551615ull) + "}"),
      absl::StatusCode::kInvalidArgument, "first tensor must start at offset 0");
  // Bytes after the last tensor that no header entry accounts for.
  ExpectInvalid("{" + Tensor("a", "F32", "[1]", 0, 4) + "}", d8,
                "the data buffer is 8 bytes but the tensors cover only 4");
  ExpectInvalid("{}", "x", "fully indexed");
}

// Every prefix and every single-byte corruption of a valid file is either
// parsed or refused with a status; none crashes (the fuzzer goes further).
TEST(SafetensorsTest, TruncationsAndByteFlipsNeverCrash) {
  SafetensorsWriter writer;
  Eigen::MatrixXf m = Eigen::MatrixXf::Random(2, 3);
  ASSERT_TRUE(writer.AddMatrix("m", m).ok());
  ASSERT_TRUE(writer.AddTensor("h", DType::kF16, {2}, Bytes<uint16_t>({1, 2})).ok());
  writer.SetConfigJson("{}");
  const std::string good = *writer.Serialize();
  for (size_t n = 0; n < good.size(); ++n) {
    auto file = SafetensorsFile::Parse(good.substr(0, n), kName);
    EXPECT_FALSE(file.ok()) << "prefix of " << n << " bytes accepted";
  }
  int accepted = 0;
  for (size_t i = 0; i < good.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      std::string bad = good;
      bad[i] = static_cast<char>(bad[i] ^ (1 << bit));
      auto file = SafetensorsFile::Parse(std::move(bad), kName);
      if (file.ok()) {
        ++accepted;  // A flip inside tensor data or a string can be valid.
        for (const TensorView& t : file->tensors()) EXPECT_LE(t.bytes.size(), good.size());
      } else {
        EXPECT_THAT(file.status().message(), HasSubstr(std::string(kName)));
      }
    }
  }
  EXPECT_GT(accepted, 0);
}

// ---- Reading with expectations --------------------------------------------------------

TEST(SafetensorsTest, ReadErrorsNameFileTensorAndExpectation) {
  SafetensorsWriter writer;
  ASSERT_TRUE(writer.AddMatrix("w", Eigen::MatrixXf::Zero(2, 3)).ok());
  ASSERT_TRUE(writer.AddTensor("ids", DType::kI64, {2}, Bytes<int64_t>({1, 2})).ok());
  auto file = SafetensorsFile::Parse(*writer.Serialize(), "weights.safetensors");
  ASSERT_TRUE(file.ok()) << file.status();

  auto transposed = file->ReadMatrix("w", 3, 2);
  ASSERT_FALSE(transposed.ok());
  EXPECT_EQ(transposed.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(transposed.status().message(),
            "weights.safetensors: tensor 'w' has shape [2, 3], expected [3, 2]");

  auto as_vector = file->ReadVector("w", 6);
  ASSERT_FALSE(as_vector.ok());
  EXPECT_THAT(as_vector.status().message(), HasSubstr("has shape [2, 3], expected [6]"));

  auto ints = file->ReadVector("ids", 2);
  ASSERT_FALSE(ints.ok());
  EXPECT_THAT(ints.status().message(),
              HasSubstr("weights.safetensors: tensor 'ids' has dtype I64, expected a float dtype"));

  auto missing = file->ReadMatrix("nope", 1, 2);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(missing.status().message(),
            "weights.safetensors: no tensor 'nope' (expected F32 [1, 2])");

  auto floats = file->ReadFloats("w", {2, 3});
  ASSERT_TRUE(floats.ok());
  EXPECT_EQ(floats->size(), 6u);
}

TEST(SafetensorsTest, ConfigJsonMissingOrMalformed) {
  SafetensorsWriter none;
  auto file = SafetensorsFile::Parse(*none.Serialize(), "w.safetensors");
  ASSERT_TRUE(file.ok());
  EXPECT_EQ(file->ConfigJson().status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(file->ConfigJson().status().message(), HasSubstr("lanercnn_config"));

  SafetensorsWriter bad;
  bad.SetConfigJson("{oops");
  file = SafetensorsFile::Parse(*bad.Serialize(), "w.safetensors");
  ASSERT_TRUE(file.ok());
  EXPECT_EQ(file->ConfigJson().status().code(), absl::StatusCode::kInvalidArgument);
  bad.SetConfigJson("[1]");
  file = SafetensorsFile::Parse(*bad.Serialize(), "w.safetensors");
  ASSERT_TRUE(file.ok());
  EXPECT_EQ(file->ConfigJson().status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SafetensorsTest, CheckTensorsReportsEveryProblem) {
  SafetensorsWriter writer;
  ASSERT_TRUE(writer.AddMatrix("ok", Eigen::MatrixXf::Zero(2, 2)).ok());
  ASSERT_TRUE(writer.AddMatrix("wrong_shape", Eigen::MatrixXf::Zero(3, 2)).ok());
  ASSERT_TRUE(writer.AddTensor("wrong_dtype", DType::kF16, {4}, std::string(8, '\0')).ok());
  ASSERT_TRUE(writer.AddVector("extra", Eigen::VectorXf::Zero(5)).ok());
  auto file = SafetensorsFile::Parse(*writer.Serialize(), "w.safetensors");
  ASSERT_TRUE(file.ok());

  EXPECT_TRUE(CheckTensors(*file, {{"ok", {2, 2}},
                                   {"wrong_shape", {3, 2}},
                                   {"wrong_dtype", {4}, DType::kF16},
                                   {"extra", {5}}})
                  .ok());

  const absl::Status status = CheckTensors(
      *file, {{"ok", {2, 2}}, {"wrong_shape", {2, 3}}, {"wrong_dtype", {4}}, {"missing", {7, 1}}});
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(),
            "w.safetensors: the weights do not match the model (4 problems):\n"
            "  tensor 'wrong_shape': expected F32 [2, 3], file has F32 [3, 2]\n"
            "  tensor 'wrong_dtype': expected F32 [4], file has F16 [4]\n"
            "  missing tensor 'missing' (expected F32 [7, 1])\n"
            "  unexpected tensor 'extra' (F32 [5])");
}

TEST(SafetensorsTest, CheckTensorsCapsTheReport) {
  SafetensorsWriter writer;
  for (int i = 0; i < 30; ++i) {
    ASSERT_TRUE(writer.AddVector("t" + std::to_string(100 + i), Eigen::VectorXf::Zero(1)).ok());
  }
  auto file = SafetensorsFile::Parse(*writer.Serialize(), "w.safetensors");
  ASSERT_TRUE(file.ok());
  const absl::Status status = CheckTensors(*file, {});
  ASSERT_FALSE(status.ok());
  const std::string message(status.message());
  EXPECT_THAT(message, HasSubstr("(30 problems)"));
  EXPECT_EQ(std::count(message.begin(), message.end(), '\n'), kMaxReportedProblems + 1);
  EXPECT_THAT(message, HasSubstr("unexpected tensor 't119'"));
  EXPECT_THAT(message, Not(HasSubstr("'t120'")));
  EXPECT_THAT(message, HasSubstr("... and 10 more"));
}

// ---- Writer -------------------------------------------------------------------------

TEST(SafetensorsTest, WriterRejectsBadTensors) {
  SafetensorsWriter writer;
  ASSERT_TRUE(writer.AddVector("a", Eigen::VectorXf::Zero(2)).ok());
  EXPECT_THAT(writer.AddVector("a", Eigen::VectorXf::Zero(2)).message(), HasSubstr("duplicate"));
  EXPECT_FALSE(writer.AddVector("", Eigen::VectorXf::Zero(2)).ok());
  EXPECT_FALSE(writer.AddVector("__metadata__", Eigen::VectorXf::Zero(2)).ok());
  EXPECT_FALSE(writer.AddVector("\xff", Eigen::VectorXf::Zero(2)).ok());
  EXPECT_THAT(writer.AddTensor("b", DType::kF32, {3}, std::string(8, '\0')).message(),
              HasSubstr("F32 [3] needs 12 bytes, got 8"));
  EXPECT_FALSE(writer.AddTensor("c", DType::kF32, {-1}, "").ok());
  EXPECT_FALSE(writer.AddTensor("d", DType::kF32, {1LL << 62, 1LL << 62}, "").ok());  // Overflow.
  writer.SetMetadata("bad", "\xc0\x80");  // Overlong encoding: not UTF-8.
  EXPECT_EQ(writer.Serialize().status().code(), absl::StatusCode::kInvalidArgument);
}

std::vector<std::string> DirEntries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

SafetensorsWriter WriterWith(float value) {
  SafetensorsWriter writer;
  Eigen::VectorXf v(1);
  v << value;
  EXPECT_TRUE(writer.AddVector("v", v).ok());
  return writer;
}

TEST(SafetensorsTest, WriteIsAtomicAndLeavesNoTemporaryFile) {
  const fs::path dir = testing::MakeTempDir("safetensors-write");
  const std::string path = (dir / "w.safetensors").string();
  ASSERT_TRUE(WriterWith(1.0f).Write(path).ok());
  EXPECT_EQ(DirEntries(dir), std::vector<std::string>{"w.safetensors"});
  EXPECT_EQ(testing::ReadTextFile(path), *WriterWith(1.0f).Serialize());

  ASSERT_TRUE(WriterWith(2.0f).Write(path).ok());  // Replaces the old file.
  EXPECT_EQ(DirEntries(dir), std::vector<std::string>{"w.safetensors"});
  auto file = SafetensorsFile::Load(path);
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(file->file_name(), path);
  EXPECT_EQ((*file->ReadVector("v", 1))(0), 2.0f);

  // A bare file name writes into the current directory.
  const fs::path cwd = fs::current_path();
  fs::current_path(dir);
  EXPECT_TRUE(WriterWith(3.0f).Write("bare.safetensors").ok());
  fs::current_path(cwd);
  EXPECT_EQ(DirEntries(dir), (std::vector<std::string>{"bare.safetensors", "w.safetensors"}));
}

TEST(SafetensorsTest, LoadErrors) {
  const fs::path dir = testing::MakeTempDir("safetensors-load");
  auto missing = SafetensorsFile::Load((dir / "none.safetensors").string());
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("none.safetensors"));
  EXPECT_FALSE(SafetensorsFile::Load(dir.string()).ok());

  const fs::path truncated = dir / "truncated.safetensors";
  const std::string good = *WriterWith(1.0f).Serialize();
  std::ofstream(truncated, std::ios::binary) << good.substr(0, good.size() - 2);
  auto file = SafetensorsFile::Load(truncated.string());
  EXPECT_EQ(file.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(file.status().message(), HasSubstr(truncated.string()));
}

TEST(SafetensorsTest, FailedRenameRemovesTheTemporaryFile) {
  const fs::path dir = testing::MakeTempDir("safetensors-fail");

  // The target is a directory: the temporary file is written, the rename fails,
  // and the temporary file is removed again.
  const fs::path occupied = dir / "occupied.safetensors";
  fs::create_directories(occupied / "inside");
  const absl::Status rename_failed = WriterWith(2.0f).Write(occupied.string());
  EXPECT_FALSE(rename_failed.ok());
  EXPECT_THAT(rename_failed.message(), HasSubstr("rename"));
  EXPECT_EQ(DirEntries(dir), std::vector<std::string>{"occupied.safetensors"});
  EXPECT_TRUE(fs::is_directory(occupied / "inside"));

  const absl::Status no_dir = WriterWith(2.0f).Write((dir / "absent" / "w.safetensors").string());
  EXPECT_FALSE(no_dir.ok());
  EXPECT_THAT(no_dir.message(), HasSubstr("cannot create a temporary file"));
}

TEST(SafetensorsTest, WriteIntoUnwritableDirectoryLeavesTheOldFileIntact) {
  const fs::path dir = testing::MakeTempDir("safetensors-locked");
  const std::string old_bytes = *WriterWith(1.0f).Serialize();
  const fs::path locked = dir / "locked";
  fs::create_directories(locked);
  const fs::path path = locked / "w.safetensors";
  ASSERT_TRUE(WriterWith(1.0f).Write(path.string()).ok());
  ASSERT_EQ(::chmod(locked.c_str(), 0555), 0);
  const bool permissions_enforced = ::access(locked.c_str(), W_OK) != 0;  // Not as root.
  const absl::Status locked_write = WriterWith(2.0f).Write(path.string());
  ::chmod(locked.c_str(), 0755);
  if (!permissions_enforced) {
    GTEST_SKIP() << "running as root: directory permissions are not enforced";
  }
  EXPECT_FALSE(locked_write.ok());
  EXPECT_EQ(locked_write.code(), absl::StatusCode::kPermissionDenied) << locked_write;
  EXPECT_EQ(testing::ReadTextFile(path), old_bytes);
  EXPECT_EQ(DirEntries(locked), std::vector<std::string>{"w.safetensors"});
}

}  // namespace
}  // namespace lanercnn::model
