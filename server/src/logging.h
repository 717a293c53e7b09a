// Structured logs: one line per event, as key=value pairs (text) or as one
// JSON object (json), always with the event name and, for requests, the
// request id, method, status code and stage timings.
//
// SetupLogging configures spdlog's default logger (stderr, UTC timestamps) for
// the chosen format and level; LogEvent writes one line through it.
#ifndef LANERCNN_SERVER_SRC_LOGGING_H_
#define LANERCNN_SERVER_SRC_LOGGING_H_

#include <cstdint>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "absl/status/status.h"

namespace lanercnn::server {

enum class LogLevel { kDebug, kInfo, kWarn, kError };

// String values longer than this are abbreviated (and every value has its
// control bytes escaped), so no request can make a log line large.
inline constexpr size_t kMaxLoggedValueBytes = 512;

class LogFields {
 public:
  LogFields& Add(std::string key, std::string value);
  LogFields& Add(std::string key, const char* value) {
    return Add(std::move(key), std::string(value));
  }
  LogFields& Add(std::string key, int64_t value);
  LogFields& Add(std::string key, int value) {
    return Add(std::move(key), static_cast<int64_t>(value));
  }
  LogFields& Add(std::string key, double value);
  LogFields& Add(std::string key, bool value);

  // `event=predict request_id=abc code=OK ...` (values with spaces quoted).
  std::string Text() const;
  // `"event":"predict","request_id":"abc",...` (no braces).
  std::string JsonMembers() const;

 private:
  using Value = std::variant<std::string, int64_t, double, bool>;
  std::vector<std::pair<std::string, Value>> fields_;
};

// format: "text" or "json"; level: trace, debug, info, warn, error, off.
absl::Status SetupLogging(const std::string& format, const std::string& level);

void LogEvent(LogLevel level, const std::string& event, const LogFields& fields);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_LOGGING_H_
