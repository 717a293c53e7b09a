// Bounded, streaming gunzip: compressed bytes go in as they arrive and
// inflated bytes come out, with two bounds checked after every piece — the
// total output (max_output_bytes) and the output per input byte
// (max_ratio, applied once the output passes ratio_floor_bytes). A gzip
// bomb is therefore refused after inflating about max_ratio times what was
// received so far, not after filling memory up to the output bound.
#ifndef LANERCNN_BASE_GZIP_H_
#define LANERCNN_BASE_GZIP_H_

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/status.h"

namespace lanercnn::base {

// True when `bytes` start with the gzip magic number.
bool HasGzipMagic(std::string_view bytes);

struct InflateLimits {
  int64_t max_output_bytes = int64_t{512} << 20;
  // Real map files (XML, JSON, CSV) compress 5-30x; 1000x is deflate's limit.
  double max_ratio = 100.0;
  int64_t ratio_floor_bytes = int64_t{16} << 20;
};

class GzipInflater {
 public:
  // `name` names the stream in errors (a file name).
  GzipInflater(std::string name, InflateLimits limits);
  ~GzipInflater();
  GzipInflater(const GzipInflater&) = delete;
  GzipInflater& operator=(const GzipInflater&) = delete;

  // Inflates `compressed` onto `out`. ResourceExhausted past a bound (the
  // message says which), InvalidArgument for data that is not gzip or for
  // bytes after the end of the stream.
  absl::Status Feed(std::string_view compressed, std::string& out);
  // InvalidArgument when the stream ended early (truncated data).
  absl::Status Finish() const;

  int64_t consumed_bytes() const { return consumed_; }

 private:
  struct Stream;
  std::string name_;
  InflateLimits limits_;
  std::unique_ptr<Stream> stream_;
  int64_t consumed_ = 0;
  int64_t produced_ = 0;
  bool ended_ = false;
};

// `bytes` gzip-compressed at zlib's best level (uploads, test fixtures).
std::string Gzip(std::string_view bytes);

// The whole of `compressed` at once, with the same bounds.
absl::Status Gunzip(std::string_view compressed, const std::string& name,
                    const InflateLimits& limits, std::string& out);

}  // namespace lanercnn::base

#endif  // LANERCNN_BASE_GZIP_H_
