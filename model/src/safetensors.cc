#include "lanercnn/model/safetensors.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <tuple>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/string_view.h"
#include "nlohmann/json.hpp"

namespace lanercnn::model {

// The file's numbers are little-endian and tensors are copied byte for byte.
static_assert(std::endian::native == std::endian::little,
              "safetensors loading assumes a little-endian host");

namespace {

using Json = nlohmann::json;

constexpr std::string_view kMetadataKey = "__metadata__";
constexpr size_t kLengthPrefixBytes = 8;

constexpr DType kAllDTypes[] = {DType::kF32, DType::kF64, DType::kF16, DType::kBF16, DType::kI64,
                                DType::kI32, DType::kI16, DType::kI8,  DType::kU8,   DType::kBool};

// Names come from untrusted files: escape control bytes and cap the length so
// that an error message stays one readable line.
std::string Quote(std::string_view name) {
  constexpr size_t kMaxShown = 120;
  std::string shown =
      absl::CHexEscape(absl::string_view(name.data(), std::min(name.size(), kMaxShown)));
  if (name.size() > kMaxShown) shown += "...";
  return "'" + shown + "'";
}

std::string DTypeList() {
  std::vector<std::string> names;
  for (DType d : kAllDTypes) names.emplace_back(DTypeName(d));
  return absl::StrJoin(names, ", ");
}

bool IsFloatDType(DType d) {
  return d == DType::kF32 || d == DType::kF16 || d == DType::kBF16 || d == DType::kF64;
}

// product(shape) * element_size, or nullopt on a negative dimension or on
// overflow of int64 (the element count must fit Eigen::Index) or size_t.
std::optional<uint64_t> ByteSize(const std::vector<int64_t>& shape, size_t element_size) {
  int64_t elements = 1;
  for (int64_t d : shape) {
    if (d < 0 || __builtin_mul_overflow(elements, d, &elements)) return std::nullopt;
  }
  uint64_t bytes = 0;
  if (__builtin_mul_overflow(static_cast<uint64_t>(elements), element_size, &bytes) ||
      bytes > std::numeric_limits<size_t>::max()) {
    return std::nullopt;
  }
  return bytes;
}

bool IsValidUtf8(std::string_view s) {
  size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    size_t len = 0;
    uint32_t cp = 0;
    if (c < 0x80) {
      ++i;
      continue;
    } else if ((c & 0xE0) == 0xC0) {
      len = 2, cp = c & 0x1F;
    } else if ((c & 0xF0) == 0xE0) {
      len = 3, cp = c & 0x0F;
    } else if ((c & 0xF8) == 0xF0) {
      len = 4, cp = c & 0x07;
    } else {
      return false;
    }
    if (i + len > s.size()) return false;
    for (size_t k = 1; k < len; ++k) {
      const auto cc = static_cast<unsigned char>(s[i + k]);
      if ((cc & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (cc & 0x3F);
    }
    // Overlong encodings, surrogates and values past U+10FFFF are not UTF-8.
    static constexpr uint32_t kMinForLength[] = {0, 0, 0x80, 0x800, 0x10000};
    if (cp < kMinForLength[len] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) {
      return false;
    }
    i += len;
  }
  return true;
}

// ---- Header parsing ------------------------------------------------------------
//
// A SAX handler rather than a DOM: it stops at the first problem, sees
// duplicate keys (a DOM silently keeps the last one), and never builds more
// than the few structures a valid header can describe, whatever the input.

struct RawTensor {
  std::string name;
  std::string dtype;
  std::vector<uint64_t> shape;
  std::vector<uint64_t> offsets;
  bool has_dtype = false;
  bool has_shape = false;
  bool has_offsets = false;
};

class HeaderSax final : public nlohmann::json_sax<Json> {
 public:
  std::string error;  // The first problem; empty on success.
  std::vector<RawTensor> tensors;
  std::map<std::string, std::string> metadata;

  bool null() override { return Unexpected("null"); }
  bool boolean(bool) override { return Unexpected("a boolean"); }
  bool number_integer(number_integer_t v) override {
    // Only negative integers (and "-0") arrive here.
    if (state_ == State::kArray && v >= 0) return ArrayEntry(static_cast<uint64_t>(v));
    return Unexpected(state_ == State::kArray ? "a negative number" : "a number");
  }
  bool number_unsigned(number_unsigned_t v) override {
    if (state_ == State::kArray) return ArrayEntry(v);
    return Unexpected("a number");
  }
  bool number_float(number_float_t, const string_t& literal) override {
    // Fractions, exponents and integers beyond 64 bits all arrive here.
    if (state_ != State::kArray) return Unexpected("a number");
    constexpr size_t kMaxShown = 40;
    return Unexpected(absl::StrFormat("the non-integer or out-of-range number %s%s",
                                      literal.substr(0, kMaxShown),
                                      literal.size() > kMaxShown ? "..." : ""));
  }
  bool binary(binary_t&) override { return Unexpected("binary data"); }
  bool string(string_t& v) override {
    if (state_ == State::kAwaitField && field_ == Field::kDType) {
      auto& t = tensors.back();
      t.dtype = std::move(v);
      state_ = State::kTensor;
      return true;
    }
    if (state_ == State::kAwaitMetadataValue) {
      metadata.emplace(std::move(metadata_key_), std::move(v));
      state_ = State::kMetadata;
      return true;
    }
    return Unexpected("a string");
  }
  bool start_object(std::size_t) override {
    switch (state_) {
      case State::kStart:
        state_ = State::kRoot;
        return true;
      case State::kAwaitTensor:
        state_ = State::kTensor;
        return true;
      case State::kAwaitMetadata:
        state_ = State::kMetadata;
        return true;
      default:
        return Unexpected("an object");
    }
  }
  bool key(string_t& k) override {
    switch (state_) {
      case State::kRoot:
        if (!root_keys_.insert(k).second) return Fail("duplicate key " + Quote(k));
        if (k == kMetadataKey) {
          state_ = State::kAwaitMetadata;
          return true;
        }
        if (k.empty()) return Fail("a tensor has an empty name");
        tensors.emplace_back().name = std::move(k);
        state_ = State::kAwaitTensor;
        return true;
      case State::kTensor: {
        auto& t = tensors.back();
        bool* seen = nullptr;
        if (k == "dtype") {
          field_ = Field::kDType, seen = &t.has_dtype;
        } else if (k == "shape") {
          field_ = Field::kShape, seen = &t.has_shape;
        } else if (k == "data_offsets") {
          field_ = Field::kOffsets, seen = &t.has_offsets;
        } else {
          return Fail(absl::StrFormat(
              "tensor %s: unknown field %s (expected \"dtype\", \"shape\", \"data_offsets\")",
              Quote(t.name), Quote(k)));
        }
        if (*seen)
          return Fail(absl::StrFormat("tensor %s: duplicate key %s", Quote(t.name), Quote(k)));
        *seen = true;
        state_ = State::kAwaitField;
        return true;
      }
      case State::kMetadata:
        if (metadata.contains(k)) return Fail("__metadata__: duplicate key " + Quote(k));
        metadata_key_ = std::move(k);
        state_ = State::kAwaitMetadataValue;
        return true;
      default:
        return Fail("unexpected key " + Quote(k));  // Unreachable for well-formed JSON.
    }
  }
  bool end_object() override {
    switch (state_) {
      case State::kRoot:
        state_ = State::kDone;
        return true;
      case State::kTensor: {
        const auto& t = tensors.back();
        const char* missing = !t.has_dtype     ? "dtype"
                              : !t.has_shape   ? "shape"
                              : !t.has_offsets ? "data_offsets"
                                               : nullptr;
        if (missing != nullptr) {
          return Fail(absl::StrFormat("tensor %s: missing \"%s\"", Quote(t.name), missing));
        }
        state_ = State::kRoot;
        return true;
      }
      case State::kMetadata:
        state_ = State::kRoot;
        return true;
      default:
        return Fail("unexpected end of object");  // Unreachable for well-formed JSON.
    }
  }
  bool start_array(std::size_t) override {
    if (state_ == State::kAwaitField && field_ != Field::kDType) {
      state_ = State::kArray;
      return true;
    }
    return Unexpected("an array");
  }
  bool end_array() override {
    if (state_ != State::kArray) return Fail("unexpected end of array");
    const auto& t = tensors.back();
    if (field_ == Field::kOffsets && t.offsets.size() != 2) {
      return Fail(absl::StrFormat("tensor %s: \"data_offsets\" must have 2 entries, has %d",
                                  Quote(t.name), t.offsets.size()));
    }
    state_ = State::kTensor;
    return true;
  }
  bool parse_error(std::size_t, const std::string&,
                   const nlohmann::detail::exception& ex) override {
    return Fail(absl::StrFormat("header is not valid JSON: %s", ex.what()));
  }

 private:
  enum class State {
    kStart,
    kRoot,
    kAwaitTensor,
    kTensor,
    kAwaitField,
    kArray,
    kAwaitMetadata,
    kMetadata,
    kAwaitMetadataValue,
    kDone
  };
  enum class Field { kDType, kShape, kOffsets };

  bool Fail(std::string message) {
    if (error.empty()) error = std::move(message);
    return false;
  }

  bool ArrayEntry(uint64_t v) {
    auto& t = tensors.back();
    if (field_ == Field::kShape) {
      if (t.shape.size() >= kMaxTensorRank) {
        return Fail(
            absl::StrFormat("tensor %s: more than %d dimensions", Quote(t.name), kMaxTensorRank));
      }
      t.shape.push_back(v);
    } else {
      if (t.offsets.size() >= 2) {
        return Fail(
            absl::StrFormat("tensor %s: \"data_offsets\" must have 2 entries", Quote(t.name)));
      }
      t.offsets.push_back(v);
    }
    return true;
  }

  std::string_view FieldName() const {
    return field_ == Field::kDType ? "dtype" : field_ == Field::kShape ? "shape" : "data_offsets";
  }

  // A value of kind `what` where the state does not allow it.
  bool Unexpected(std::string_view what) {
    switch (state_) {
      case State::kStart:
        return Fail(absl::StrFormat("header must be a JSON object, not %s", what));
      case State::kAwaitTensor:
        return Fail(absl::StrFormat("tensor %s: entry must be an object, not %s",
                                    Quote(tensors.back().name), what));
      case State::kAwaitField:
        return Fail(absl::StrFormat(
            "tensor %s: \"%s\" must be %s, not %s", Quote(tensors.back().name), FieldName(),
            field_ == Field::kDType ? "a string" : "an array of non-negative integers", what));
      case State::kArray:
        return Fail(
            absl::StrFormat("tensor %s: \"%s\" entries must be non-negative integers, not %s",
                            Quote(tensors.back().name), FieldName(), what));
      case State::kAwaitMetadata:
        return Fail(absl::StrFormat("__metadata__ must be an object of strings, not %s", what));
      case State::kAwaitMetadataValue:
        return Fail(absl::StrFormat("__metadata__ value of %s must be a string, not %s",
                                    Quote(metadata_key_), what));
      default:
        return Fail(absl::StrFormat("unexpected %s", what));  // Unreachable for valid JSON.
    }
  }

  State state_ = State::kStart;
  Field field_ = Field::kDType;
  std::set<std::string> root_keys_;
  std::string metadata_key_;
};

float HalfToFloat(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exponent = (h >> 10) & 0x1Fu;
  const uint32_t mantissa = h & 0x3FFu;
  if (exponent == 0) {
    // Zero or subnormal: mantissa * 2^-24, exact in float.
    const float magnitude = std::ldexp(static_cast<float>(mantissa), -24);
    return sign != 0 ? -magnitude : magnitude;
  }
  uint32_t bits;
  if (exponent == 0x1F) {
    bits = sign | 0x7F800000u | (mantissa << 13);  // Inf / NaN (payload kept).
  } else {
    bits = sign | ((exponent + (127 - 15)) << 23) | (mantissa << 13);
  }
  return std::bit_cast<float>(bits);
}

float BFloat16ToFloat(uint16_t b) { return std::bit_cast<float>(static_cast<uint32_t>(b) << 16); }

template <typename T>
T LoadAt(const char* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));  // The buffer gives no alignment guarantee.
  return value;
}

// Converts a float tensor (checked by the caller) to floats, row-major.
void ConvertToFloats(const TensorView& t, float* out) {
  const size_t n = t.bytes.size() / DTypeSize(t.dtype);
  const char* p = t.bytes.data();
  switch (t.dtype) {
    case DType::kF32:
      if (n > 0) std::memcpy(out, p, n * sizeof(float));
      break;
    case DType::kF64:
      for (size_t i = 0; i < n; ++i) out[i] = static_cast<float>(LoadAt<double>(p + 8 * i));
      break;
    case DType::kF16:
      for (size_t i = 0; i < n; ++i) out[i] = HalfToFloat(LoadAt<uint16_t>(p + 2 * i));
      break;
    case DType::kBF16:
      for (size_t i = 0; i < n; ++i) out[i] = BFloat16ToFloat(LoadAt<uint16_t>(p + 2 * i));
      break;
    default:
      break;
  }
}

// 0, or the errno of the failed write.
int WriteAll(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::write(fd, bytes.data(), bytes.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    bytes.remove_prefix(static_cast<size_t>(n));
  }
  return 0;
}

absl::Status WriteFileAtomically(const std::string& path, std::string_view bytes) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  static std::atomic<uint64_t> counter{0};

  // A unique name per process and call, so that concurrent writers of the same
  // target never share (or clobber) a temporary file.
  std::string temp;
  int fd = -1;
  for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
    temp = (dir / absl::StrFormat(".%s.tmp-%d-%d", target.filename().string(), ::getpid(),
                                  counter.fetch_add(1)))
               .string();
    fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0 && errno != EEXIST) break;
  }
  if (fd < 0) {
    return absl::ErrnoToStatus(
        errno, absl::StrFormat("%s: cannot create a temporary file in %s", path, dir.string()));
  }
  auto fail = [&](std::string_view step, int err) {
    ::unlink(temp.c_str());
    return absl::ErrnoToStatus(err, absl::StrFormat("%s: %s failed", path, step));
  };
  if (const int err = WriteAll(fd, bytes); err != 0) {
    ::close(fd);
    return fail("writing the temporary file", err);
  }
  // fsync before rename: otherwise a crash can leave the new name pointing at
  // a file whose data never reached the disk.
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    return fail("fsync", err);
  }
  if (::close(fd) != 0) return fail("close", errno);
  if (::rename(temp.c_str(), path.c_str()) != 0) return fail("rename", errno);
  // Makes the rename itself durable. The new file is already in place, so a
  // failure here is not reported as a failed write.
  if (const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
  return absl::OkStatus();
}

std::string SpecString(DType dtype, const std::vector<int64_t>& shape) {
  return absl::StrFormat("%s %s", DTypeName(dtype), ShapeString(shape));
}

}  // namespace

// ---- DType ----------------------------------------------------------------------

std::string_view DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kF32:
      return "F32";
    case DType::kF64:
      return "F64";
    case DType::kF16:
      return "F16";
    case DType::kBF16:
      return "BF16";
    case DType::kI64:
      return "I64";
    case DType::kI32:
      return "I32";
    case DType::kI16:
      return "I16";
    case DType::kI8:
      return "I8";
    case DType::kU8:
      return "U8";
    case DType::kBool:
      return "BOOL";
  }
  return "?";
}

size_t DTypeSize(DType dtype) {
  switch (dtype) {
    case DType::kF64:
    case DType::kI64:
      return 8;
    case DType::kF32:
    case DType::kI32:
      return 4;
    case DType::kF16:
    case DType::kBF16:
    case DType::kI16:
      return 2;
    case DType::kI8:
    case DType::kU8:
    case DType::kBool:
      return 1;
  }
  return 1;
}

std::optional<DType> DTypeFromName(std::string_view name) {
  for (DType d : kAllDTypes) {
    if (DTypeName(d) == name) return d;
  }
  return std::nullopt;
}

std::string ShapeString(const std::vector<int64_t>& shape) {
  return "[" + absl::StrJoin(shape, ", ") + "]";
}

int64_t TensorView::num_elements() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;  // Parse guaranteed this does not overflow.
  return n;
}

// ---- SafetensorsFile ------------------------------------------------------------

absl::StatusOr<SafetensorsFile> SafetensorsFile::Parse(std::string bytes,
                                                       std::string_view file_name) {
  auto invalid = [&](std::string_view problem) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s", file_name, problem));
  };
  auto data_loss = [&](std::string_view problem) {
    return absl::DataLossError(absl::StrFormat("%s: %s", file_name, problem));
  };

  if (bytes.size() < kLengthPrefixBytes) {
    return data_loss(absl::StrFormat(
        "file is %d bytes, shorter than the 8-byte header length (truncated file?)", bytes.size()));
  }
  const uint64_t header_len = LoadAt<uint64_t>(bytes.data());
  if (header_len > kMaxHeaderBytes) {
    return invalid(
        absl::StrFormat("header length %d exceeds the %d-byte limit (not a safetensors file?)",
                        header_len, kMaxHeaderBytes));
  }
  const uint64_t available = bytes.size() - kLengthPrefixBytes;
  if (header_len > available) {
    return data_loss(absl::StrFormat(
        "header length %d is larger than the %d bytes after the length prefix (truncated file?)",
        header_len, available));
  }
  if (header_len == 0) return invalid("header is empty");

  std::string_view header(bytes.data() + kLengthPrefixBytes, header_len);
  if (header.front() != '{') return invalid("header must begin with '{'");
  // The spec allows padding the header with trailing spaces (0x20), nothing else.
  while (!header.empty() && header.back() == ' ') header.remove_suffix(1);
  if (header.back() != '}') {
    return invalid("header must be a JSON object followed only by space padding");
  }

  HeaderSax sax;
  const bool parsed = Json::sax_parse(header.begin(), header.end(), &sax,
                                      Json::input_format_t::json, /*strict=*/true);
  if (!parsed || !sax.error.empty()) {
    return invalid(sax.error.empty() ? std::string("header is not valid JSON") : sax.error);
  }

  const uint64_t data_start = kLengthPrefixBytes + header_len;
  const uint64_t data_size = bytes.size() - data_start;

  SafetensorsFile file;
  file.file_name_ = std::string(file_name);
  file.metadata_ = std::move(sax.metadata);

  struct Placed {
    size_t index;  // Into file.tensors_.
    uint64_t begin, end;
  };
  std::vector<Placed> placed;
  placed.reserve(sax.tensors.size());
  file.tensors_.reserve(sax.tensors.size());
  for (RawTensor& raw : sax.tensors) {
    const std::optional<DType> dtype = DTypeFromName(raw.dtype);
    if (!dtype) {
      return invalid(absl::StrFormat("tensor %s: unsupported dtype %s (supported: %s)",
                                     Quote(raw.name), Quote(raw.dtype), DTypeList()));
    }
    TensorView view;
    view.dtype = *dtype;
    for (uint64_t d : raw.shape) {
      if (d > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
        return invalid(absl::StrFormat("tensor %s: dimension %d is too large", Quote(raw.name), d));
      }
      view.shape.push_back(static_cast<int64_t>(d));
    }
    if (!ByteSize(view.shape, DTypeSize(view.dtype))) {
      return invalid(absl::StrFormat("tensor %s: shape %s overflows 64 bits", Quote(raw.name),
                                     ShapeString(view.shape)));
    }
    view.name = std::move(raw.name);
    placed.push_back({file.tensors_.size(), raw.offsets[0], raw.offsets[1]});
    file.tensors_.push_back(std::move(view));
  }

  // The spec requires the tensors to tile the byte buffer exactly; checking it
  // in offset order also rules out overlaps, gaps and out-of-bounds reads.
  std::sort(placed.begin(), placed.end(), [](const Placed& a, const Placed& b) {
    return std::tie(a.begin, a.end, a.index) < std::tie(b.begin, b.end, b.index);
  });
  uint64_t position = 0;
  const TensorView* previous = nullptr;
  for (const Placed& p : placed) {
    const TensorView& t = file.tensors_[p.index];
    const std::string where =
        absl::StrFormat("tensor %s: data_offsets [%d, %d]", Quote(t.name), p.begin, p.end);
    if (p.end < p.begin) return invalid(where + " end before begin");
    if (p.begin != position) {
      if (previous == nullptr) {
        return invalid(absl::StrFormat(
            "%s leave a gap: the first tensor must start at offset 0 (the spec requires the "
            "buffer to be fully indexed)",
            where));
      }
      return invalid(absl::StrFormat(
          "%s %s tensor %s, which ends at %d (offsets must be contiguous and non-overlapping)",
          where, p.begin < position ? "overlap" : "leave a gap after", Quote(previous->name),
          position));
    }
    const uint64_t expected = *ByteSize(t.shape, DTypeSize(t.dtype));
    if (p.end - p.begin != expected) {
      return invalid(absl::StrFormat("%s span %d bytes, but %s %s needs %d", where, p.end - p.begin,
                                     DTypeName(t.dtype), ShapeString(t.shape), expected));
    }
    if (p.end > data_size) {
      return data_loss(absl::StrFormat(
          "%s reach past the end of the %d-byte data buffer (truncated file?)", where, data_size));
    }
    position = p.end;
    previous = &t;
  }
  if (position != data_size) {
    return invalid(absl::StrFormat(
        "the data buffer is %d bytes but the tensors cover only %d (the spec requires the buffer "
        "to be fully indexed)",
        data_size, position));
  }

  file.buffer_ = std::make_shared<const std::string>(std::move(bytes));
  const char* data = file.buffer_->data() + data_start;
  for (const Placed& p : placed) {
    file.tensors_[p.index].bytes = std::string_view(data + p.begin, p.end - p.begin);
  }
  std::sort(file.tensors_.begin(), file.tensors_.end(),
            [](const TensorView& a, const TensorView& b) { return a.name < b.name; });
  return file;
}

absl::StatusOr<SafetensorsFile> SafetensorsFile::Load(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    // ENOENT maps to NotFound; the message gets strerror appended.
    return absl::ErrnoToStatus(errno, absl::StrFormat("%s: cannot open", path));
  }
  std::string bytes;
  struct stat st {};
  if (::fstat(fd, &st) == 0) {
    if (S_ISDIR(st.st_mode)) {
      ::close(fd);
      return absl::InvalidArgumentError(absl::StrFormat("%s: is a directory", path));
    }
    if (st.st_size > 0) bytes.reserve(static_cast<size_t>(st.st_size));
  }
  char chunk[1 << 16];
  while (true) {
    const ssize_t n = ::read(fd, chunk, sizeof(chunk));
    if (n == 0) break;
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      return absl::DataLossError(absl::StrFormat("%s: read error: %s", path, std::strerror(err)));
    }
    bytes.append(chunk, static_cast<size_t>(n));
  }
  ::close(fd);
  return Parse(std::move(bytes), path);
}

const TensorView* SafetensorsFile::Find(std::string_view name) const {
  auto it = std::lower_bound(tensors_.begin(), tensors_.end(), name,
                             [](const TensorView& t, std::string_view n) { return t.name < n; });
  return it != tensors_.end() && it->name == name ? &*it : nullptr;
}

absl::StatusOr<std::vector<float>> SafetensorsFile::ReadFloats(
    std::string_view name, const std::vector<int64_t>& shape) const {
  const TensorView* t = Find(name);
  if (t == nullptr) {
    return absl::NotFoundError(absl::StrFormat("%s: no tensor %s (expected F32 %s)", file_name_,
                                               Quote(name), ShapeString(shape)));
  }
  if (t->shape != shape) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: tensor %s has shape %s, expected %s",
                                                      file_name_, Quote(name),
                                                      ShapeString(t->shape), ShapeString(shape)));
  }
  if (!IsFloatDType(t->dtype)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: tensor %s has dtype %s, expected a float dtype (F32, F16, BF16 or F64)", file_name_,
        Quote(name), DTypeName(t->dtype)));
  }
  std::vector<float> values(static_cast<size_t>(t->num_elements()));
  ConvertToFloats(*t, values.data());
  return values;
}

absl::StatusOr<Eigen::MatrixXf> SafetensorsFile::ReadMatrix(std::string_view name,
                                                            Eigen::Index rows,
                                                            Eigen::Index cols) const {
  absl::StatusOr<std::vector<float>> values = ReadFloats(name, {rows, cols});
  if (!values.ok()) return values.status();
  // The file is row-major; the map reads it as such and the assignment
  // re-lays it out column-major, entry (r, c) for entry (r, c).
  using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  return Eigen::MatrixXf(Eigen::Map<const RowMajor>(values->data(), rows, cols));
}

absl::StatusOr<Eigen::VectorXf> SafetensorsFile::ReadVector(std::string_view name,
                                                            Eigen::Index n) const {
  absl::StatusOr<std::vector<float>> values = ReadFloats(name, {n});
  if (!values.ok()) return values.status();
  return Eigen::VectorXf(Eigen::Map<const Eigen::VectorXf>(values->data(), n));
}

absl::StatusOr<std::string> SafetensorsFile::ConfigJson() const {
  auto it = metadata_.find(std::string(kConfigMetadataKey));
  if (it == metadata_.end()) {
    return absl::NotFoundError(
        absl::StrFormat("%s: no \"%s\" entry in the metadata (not a LaneRCNN weights file?)",
                        file_name_, kConfigMetadataKey));
  }
  const Json config = Json::parse(it->second, nullptr, /*allow_exceptions=*/false);
  if (config.is_discarded() || !config.is_object()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: metadata \"%s\" is not a JSON object",
                                                      file_name_, kConfigMetadataKey));
  }
  return it->second;
}

// ---- SafetensorsWriter ----------------------------------------------------------

absl::Status SafetensorsWriter::AddTensor(std::string name, DType dtype, std::vector<int64_t> shape,
                                          std::string bytes) {
  if (name.empty()) return absl::InvalidArgumentError("safetensors: empty tensor name");
  if (name == kMetadataKey || !IsValidUtf8(name)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("safetensors: invalid tensor name %s", Quote(name)));
  }
  for (const Entry& e : entries_) {
    if (e.name == name) {
      return absl::InvalidArgumentError(
          absl::StrFormat("safetensors: duplicate tensor name %s", Quote(name)));
    }
  }
  const std::optional<uint64_t> size = ByteSize(shape, DTypeSize(dtype));
  if (!size) {
    return absl::InvalidArgumentError(absl::StrFormat("safetensors: tensor %s: invalid shape %s",
                                                      Quote(name), ShapeString(shape)));
  }
  if (*size != bytes.size()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("safetensors: tensor %s: %s %s needs %d bytes, got %d", Quote(name),
                        DTypeName(dtype), ShapeString(shape), *size, bytes.size()));
  }
  entries_.push_back({std::move(name), dtype, std::move(shape), std::move(bytes)});
  return absl::OkStatus();
}

absl::Status SafetensorsWriter::AddMatrix(std::string name,
                                          const Eigen::Ref<const Eigen::MatrixXf>& matrix) {
  using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const RowMajor row_major = matrix;
  std::string bytes(reinterpret_cast<const char*>(row_major.data()),
                    static_cast<size_t>(row_major.size()) * sizeof(float));
  return AddTensor(std::move(name), DType::kF32, {matrix.rows(), matrix.cols()}, std::move(bytes));
}

absl::Status SafetensorsWriter::AddVector(std::string name,
                                          const Eigen::Ref<const Eigen::VectorXf>& vector) {
  const Eigen::VectorXf contiguous = vector;  // A Ref may have an inner stride.
  std::string bytes(reinterpret_cast<const char*>(contiguous.data()),
                    static_cast<size_t>(contiguous.size()) * sizeof(float));
  return AddTensor(std::move(name), DType::kF32, {vector.size()}, std::move(bytes));
}

void SafetensorsWriter::SetMetadata(std::string key, std::string value) {
  metadata_[std::move(key)] = std::move(value);
}

void SafetensorsWriter::SetConfigJson(std::string config_json) {
  SetMetadata(std::string(kConfigMetadataKey), std::move(config_json));
}

absl::StatusOr<std::string> SafetensorsWriter::Serialize() const {
  for (const auto& [key, value] : metadata_) {
    if (!IsValidUtf8(key) || !IsValidUtf8(value)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("safetensors: metadata %s is not valid UTF-8", Quote(key)));
    }
  }
  // Larger elements first keeps every tensor aligned to its element size.
  std::vector<const Entry*> order;
  for (const Entry& e : entries_) order.push_back(&e);
  std::sort(order.begin(), order.end(), [](const Entry* a, const Entry* b) {
    const size_t sa = DTypeSize(a->dtype), sb = DTypeSize(b->dtype);
    return sa != sb ? sa > sb : a->name < b->name;
  });

  Json header = Json::object();
  uint64_t offset = 0;
  for (const Entry* e : order) {
    const uint64_t end = offset + e->bytes.size();
    header[e->name] = {{"dtype", std::string(DTypeName(e->dtype))},
                       {"shape", e->shape},
                       {"data_offsets", Json::array({offset, end})}};
    offset = end;
  }
  if (!metadata_.empty()) header[std::string(kMetadataKey)] = metadata_;
  // UTF-8 was checked above, so `replace` never fires; it only rules out a throw.
  std::string text = header.dump(-1, ' ', false, Json::error_handler_t::replace);
  // Pad so the data starts 8-byte aligned.
  text.append((8 - (kLengthPrefixBytes + text.size()) % 8) % 8, ' ');

  std::string out;
  out.reserve(kLengthPrefixBytes + text.size() + offset);
  const uint64_t header_len = text.size();
  out.append(reinterpret_cast<const char*>(&header_len), sizeof(header_len));
  out += text;
  for (const Entry* e : order) out += e->bytes;
  return out;
}

absl::Status SafetensorsWriter::Write(const std::string& path) const {
  absl::StatusOr<std::string> bytes = Serialize();
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomically(path, *bytes);
}

// ---- CheckTensors ---------------------------------------------------------------

absl::Status CheckTensors(const SafetensorsFile& file, const std::vector<TensorSpec>& expected) {
  std::vector<std::string> problems;
  std::set<std::string_view> expected_names;
  for (const TensorSpec& spec : expected) {
    if (!expected_names.insert(spec.name).second) {
      problems.push_back(
          absl::StrFormat("the model's expected list names %s twice", Quote(spec.name)));
      continue;
    }
    const TensorView* t = file.Find(spec.name);
    if (t == nullptr) {
      problems.push_back(absl::StrFormat("missing tensor %s (expected %s)", Quote(spec.name),
                                         SpecString(spec.dtype, spec.shape)));
    } else if (t->shape != spec.shape || t->dtype != spec.dtype) {
      problems.push_back(absl::StrFormat("tensor %s: expected %s, file has %s", Quote(spec.name),
                                         SpecString(spec.dtype, spec.shape),
                                         SpecString(t->dtype, t->shape)));
    }
  }
  for (const TensorView& t : file.tensors()) {
    if (!expected_names.contains(t.name)) {
      problems.push_back(absl::StrFormat("unexpected tensor %s (%s)", Quote(t.name),
                                         SpecString(t.dtype, t.shape)));
    }
  }
  if (problems.empty()) return absl::OkStatus();

  std::string message =
      absl::StrFormat("%s: the weights do not match the model (%d problem%s):", file.file_name(),
                      problems.size(), problems.size() == 1 ? "" : "s");
  const size_t shown = std::min(problems.size(), static_cast<size_t>(kMaxReportedProblems));
  for (size_t i = 0; i < shown; ++i) message += "\n  " + problems[i];
  if (problems.size() > shown) {
    message += absl::StrFormat("\n  ... and %d more", problems.size() - shown);
  }
  return absl::InvalidArgumentError(message);
}

}  // namespace lanercnn::model
