// The weights file: one `.safetensors` file holding every tensor of the model
// and, in its metadata, the model config.
//
// Format (Hugging Face safetensors): 8 bytes little-endian uint64 N, then N
// bytes of UTF-8 JSON mapping tensor names to {"dtype", "shape",
// "data_offsets": [begin, end]} plus an optional "__metadata__" object of
// string -> string, then the raw little-endian tensor bytes. Offsets are
// relative to the byte buffer after the header.
//
// Promises:
// - SafetensorsFile::Parse accepts only files that follow the spec to the
//   letter: the header is a JSON object beginning with '{' (trailing 0x20
//   padding allowed), ≤ 100 MB, with no duplicate keys and no unknown fields;
//   names are unique and non-empty; shapes are non-negative integers whose
//   product (and byte size) does not overflow; the tensors' offsets tile the
//   byte buffer exactly (in order, no gaps, no overlaps, nothing left over);
//   end - begin == product(shape) * dtype size. Anything else is refused with
//   InvalidArgument (malformed header) or DataLoss (truncated / incomplete
//   file), naming the file and the problem. Nothing throws, whatever the bytes.
// - Tensor data is row-major (as PyTorch / libtorch write it); ReadMatrix
//   returns the Eigen (column-major) matrix with the same (row, col) entries.
// - SafetensorsWriter::Write replaces the target atomically: a reader sees the
//   old file or the complete new one, never a partial file.
//
// The model config is JSON stored under the metadata key "lanercnn_config"
// (kConfigMetadataKey). This header hands it out as a string so that the JSON
// library stays out of public headers; the model parses it.
//
// Hosts must be little-endian (checked at compile time).
#ifndef LANERCNN_MODEL_SAFETENSORS_H_
#define LANERCNN_MODEL_SAFETENSORS_H_

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace lanercnn::model {

// The metadata key whose value is the model config as JSON.
inline constexpr std::string_view kConfigMetadataKey = "lanercnn_config";
// The spec's sanity limit on the JSON header.
inline constexpr uint64_t kMaxHeaderBytes = 100'000'000;
// Ours: more dimensions than any real tensor has (PyTorch's own limit is 64);
// bounds the memory a hostile header can make us spend on one shape.
inline constexpr size_t kMaxTensorRank = 64;

enum class DType { kF32, kF64, kF16, kBF16, kI64, kI32, kI16, kI8, kU8, kBool };

// The spec's spelling: "F32", "BF16", "BOOL", ...
std::string_view DTypeName(DType dtype);
// Bytes per element.
size_t DTypeSize(DType dtype);
// The dtype spelled `name` in a header; nullopt for a name we do not support.
std::optional<DType> DTypeFromName(std::string_view name);

// "[3, 4]"; "[]" for a scalar.
std::string ShapeString(const std::vector<int64_t>& shape);

// One tensor of a parsed file. `bytes` points into the file's buffer and stays
// valid as long as any copy of the SafetensorsFile it came from.
struct TensorView {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;
  std::string_view bytes;

  // product(shape); 1 for a scalar.
  int64_t num_elements() const;
};

class SafetensorsFile {
 public:
  // Parses a whole file held in `bytes` (taken over; the views point into it).
  // `file_name` is only used in error messages.
  static absl::StatusOr<SafetensorsFile> Parse(std::string bytes, std::string_view file_name);
  // Reads and parses `path` (NotFound when it cannot be opened).
  static absl::StatusOr<SafetensorsFile> Load(const std::string& path);

  const std::string& file_name() const { return file_name_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  // Every tensor, sorted by name.
  const std::vector<TensorView>& tensors() const { return tensors_; }
  // nullptr when there is no tensor called `name`.
  const TensorView* Find(std::string_view name) const;

  // The tensor `name` as a rows x cols float matrix. The tensor must have shape
  // exactly [rows, cols] and a float dtype (F32; F16, BF16 and F64 are
  // converted); otherwise the error names the file, the tensor, and the
  // expected and actual shape / dtype.
  absl::StatusOr<Eigen::MatrixXf> ReadMatrix(std::string_view name, Eigen::Index rows,
                                             Eigen::Index cols) const;
  // The tensor `name`, of shape exactly [n], as a float vector.
  absl::StatusOr<Eigen::VectorXf> ReadVector(std::string_view name, Eigen::Index n) const;
  // The tensor `name`, of shape exactly `shape` (any rank), as floats in the
  // file's row-major order.
  absl::StatusOr<std::vector<float>> ReadFloats(std::string_view name,
                                                const std::vector<int64_t>& shape) const;

  // The model config (metadata["lanercnn_config"]), checked to be a JSON
  // object. NotFound when the key is missing, InvalidArgument when not JSON.
  absl::StatusOr<std::string> ConfigJson() const;

 private:
  SafetensorsFile() = default;

  std::string file_name_;
  // Shared so that copies are cheap and moves never relocate the bytes the
  // views point into (a moved std::string may, with the small-string buffer).
  std::shared_ptr<const std::string> buffer_;
  std::map<std::string, std::string> metadata_;
  std::vector<TensorView> tensors_;
};

// Builds a safetensors file. Tensors are laid out by decreasing element size,
// then by name, with the header padded so that the data starts at a multiple
// of 8 bytes: every tensor is then naturally aligned for readers that map the
// file.
class SafetensorsWriter {
 public:
  // Shape [rows, cols], F32, written row-major (PyTorch's layout).
  absl::Status AddMatrix(std::string name, const Eigen::Ref<const Eigen::MatrixXf>& matrix);
  // Shape [n], F32.
  absl::Status AddVector(std::string name, const Eigen::Ref<const Eigen::VectorXf>& vector);
  // Any dtype; `bytes` is the little-endian row-major data and must hold
  // exactly product(shape) * DTypeSize(dtype) bytes.
  absl::Status AddTensor(std::string name, DType dtype, std::vector<int64_t> shape,
                         std::string bytes);
  // Names must be non-empty, unique, valid UTF-8 and not "__metadata__".

  void SetMetadata(std::string key, std::string value);
  // metadata["lanercnn_config"] = config_json.
  void SetConfigJson(std::string config_json);

  // The whole file. Fails only on metadata that is not valid UTF-8.
  absl::StatusOr<std::string> Serialize() const;
  // Serializes and replaces `path` atomically: writes a temporary file in the
  // same directory, fsyncs it, renames it over `path`, fsyncs the directory.
  // On failure `path` is untouched and the temporary file is removed.
  absl::Status Write(const std::string& path) const;

 private:
  struct Entry {
    std::string name;
    DType dtype;
    std::vector<int64_t> shape;
    std::string bytes;
  };
  std::vector<Entry> entries_;
  std::map<std::string, std::string> metadata_;
};

// What the model expects one tensor to be.
struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
  DType dtype = DType::kF32;
};

// OK when `file` holds exactly the `expected` tensors: each present with that
// shape and dtype, and nothing else. Otherwise InvalidArgument listing every
// missing, unexpected and mismatched tensor (name, expected vs actual), at most
// kMaxReportedProblems lines plus a count of the rest.
inline constexpr int kMaxReportedProblems = 20;
absl::Status CheckTensors(const SafetensorsFile& file, const std::vector<TensorSpec>& expected);

}  // namespace lanercnn::model

#endif  // LANERCNN_MODEL_SAFETENSORS_H_
