#include "lanercnn/base/gzip.h"

#include <zlib.h>

#include <algorithm>

#include "absl/strings/str_format.h"

namespace lanercnn::base {

bool HasGzipMagic(std::string_view bytes) {
  return bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
         static_cast<unsigned char>(bytes[1]) == 0x8b;
}

struct GzipInflater::Stream {
  z_stream zs{};
  bool initialised = false;
  ~Stream() {
    if (initialised) inflateEnd(&zs);
  }
};

GzipInflater::GzipInflater(std::string name, InflateLimits limits)
    : name_(std::move(name)), limits_(limits), stream_(std::make_unique<Stream>()) {
  // 16 + MAX_WBITS: gzip framing only (no raw deflate, no zlib header).
  stream_->initialised = inflateInit2(&stream_->zs, 16 + MAX_WBITS) == Z_OK;
}

GzipInflater::~GzipInflater() = default;

absl::Status GzipInflater::Feed(std::string_view compressed, std::string& out) {
  if (!stream_->initialised) return absl::InternalError("zlib could not be initialised");
  if (compressed.empty()) return absl::OkStatus();
  if (ended_) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: %d bytes after the end of the gzip data", name_, compressed.size()));
  }
  z_stream& zs = stream_->zs;
  char buffer[1 << 16];
  // zlib counts in uInt: feed at most 1 GiB per call.
  size_t offset = 0;
  while (offset < compressed.size() && !ended_) {
    const size_t piece = std::min<size_t>(compressed.size() - offset, size_t{1} << 30);
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data() + offset));
    zs.avail_in = static_cast<uInt>(piece);
    while (zs.avail_in > 0 && !ended_) {
      zs.next_out = reinterpret_cast<Bytef*>(buffer);
      zs.avail_out = sizeof(buffer);
      const uInt before = zs.avail_in;
      const int rc = inflate(&zs, Z_NO_FLUSH);
      if (rc != Z_OK && rc != Z_STREAM_END && rc != Z_BUF_ERROR) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "%s: not valid gzip data (%s)", name_, zs.msg != nullptr ? zs.msg : "corrupt"));
      }
      consumed_ += before - zs.avail_in;
      const size_t n = sizeof(buffer) - zs.avail_out;
      produced_ += static_cast<int64_t>(n);
      if (produced_ > limits_.max_output_bytes) {
        return absl::ResourceExhaustedError(absl::StrFormat(
            "%s inflates to more than %d bytes", name_, limits_.max_output_bytes));
      }
      if (produced_ > limits_.ratio_floor_bytes &&
          static_cast<double>(produced_) >
              limits_.max_ratio * static_cast<double>(std::max<int64_t>(consumed_, 1))) {
        return absl::ResourceExhaustedError(absl::StrFormat(
            "%s inflates to more than %g times its %d compressed bytes (a gzip bomb?)", name_,
            limits_.max_ratio, consumed_));
      }
      out.append(buffer, n);
      if (rc == Z_STREAM_END) ended_ = true;
      if (rc == Z_BUF_ERROR && n == 0) break;  // Needs more input.
    }
    if (ended_ && zs.avail_in > 0) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: %d bytes after the end of the gzip data", name_, zs.avail_in));
    }
    offset += piece;
  }
  return absl::OkStatus();
}

absl::Status GzipInflater::Finish() const {
  if (!ended_) return absl::InvalidArgumentError(absl::StrFormat("%s: truncated gzip data", name_));
  return absl::OkStatus();
}

std::string Gzip(std::string_view bytes) {
  z_stream zs{};
  deflateInit2(&zs, Z_BEST_COMPRESSION, Z_DEFLATED, 16 + MAX_WBITS, 8, Z_DEFAULT_STRATEGY);
  std::string out;
  char buffer[1 << 16];
  size_t offset = 0;
  int rc = Z_OK;
  while (rc != Z_STREAM_END) {
    const size_t piece = std::min<size_t>(bytes.size() - offset, size_t{1} << 30);
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data() + offset));
    zs.avail_in = static_cast<uInt>(piece);
    const bool last = offset + piece == bytes.size();
    do {
      zs.next_out = reinterpret_cast<Bytef*>(buffer);
      zs.avail_out = sizeof(buffer);
      rc = deflate(&zs, last ? Z_FINISH : Z_NO_FLUSH);
      out.append(buffer, sizeof(buffer) - zs.avail_out);
    } while (zs.avail_out == 0);
    offset += piece;
  }
  deflateEnd(&zs);
  return out;
}

absl::Status Gunzip(std::string_view compressed, const std::string& name,
                    const InflateLimits& limits, std::string& out) {
  out.clear();
  GzipInflater inflater(name, limits);
  if (absl::Status s = inflater.Feed(compressed, out); !s.ok()) {
    out.clear();
    return s;
  }
  return inflater.Finish();
}

}  // namespace lanercnn::base
