#include "lanercnn/mapdb/file_io.h"

#include <zlib.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "absl/strings/str_format.h"

namespace lanercnn::mapdb {

absl::StatusOr<std::string> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return absl::NotFoundError(absl::StrFormat("%s: cannot open file", path));
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) {
    return absl::DataLossError(absl::StrFormat("%s: read error", path));
  }
  return MaybeGunzip(std::move(buffer).str(), path);
}

absl::StatusOr<std::string> MaybeGunzip(std::string bytes, std::string_view name) {
  if (bytes.size() < 2 || static_cast<unsigned char>(bytes[0]) != 0x1f ||
      static_cast<unsigned char>(bytes[1]) != 0x8b) {
    return bytes;
  }
  z_stream stream{};
  // 16 + MAX_WBITS: expect a gzip header.
  if (inflateInit2(&stream, 16 + MAX_WBITS) != Z_OK) {
    return absl::InternalError(absl::StrFormat("%s: zlib init failed", name));
  }
  std::string out;
  out.resize(std::max<size_t>(bytes.size() * 4, 1 << 16));
  stream.next_in = reinterpret_cast<Bytef*>(bytes.data());
  stream.avail_in = static_cast<uInt>(bytes.size());
  int rc = Z_OK;
  while (true) {
    if (stream.total_out >= out.size()) out.resize(out.size() * 2);
    stream.next_out = reinterpret_cast<Bytef*>(out.data() + stream.total_out);
    stream.avail_out = static_cast<uInt>(out.size() - stream.total_out);
    rc = inflate(&stream, Z_NO_FLUSH);
    if (rc == Z_STREAM_END) break;
    if (rc == Z_BUF_ERROR && stream.avail_in == 0) {
      inflateEnd(&stream);
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: gzip data is truncated after %d bytes", name, stream.total_in));
    }
    if (rc != Z_OK && rc != Z_BUF_ERROR) {
      std::string msg = stream.msg ? stream.msg : "unknown error";
      inflateEnd(&stream);
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: corrupt gzip data: %s", name, msg));
    }
  }
  out.resize(stream.total_out);
  inflateEnd(&stream);
  return out;
}

std::string FileStem(std::string_view path) {
  const size_t slash = path.find_last_of('/');
  std::string_view name = slash == std::string_view::npos ? path : path.substr(slash + 1);
  if (name.ends_with(".gz")) name.remove_suffix(3);
  const size_t dot = name.find_last_of('.');
  if (dot != std::string_view::npos && dot > 0) name = name.substr(0, dot);
  // CommonRoad scenarios are named "<benchmark id>.cr.xml".
  if (name.ends_with(".cr")) name.remove_suffix(3);
  return std::string(name);
}

int LineOfOffset(std::string_view text, size_t offset) {
  offset = std::min(offset, text.size());
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + offset, '\n'));
}

}  // namespace lanercnn::mapdb
