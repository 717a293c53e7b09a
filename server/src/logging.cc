#include "logging.h"

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "lanercnn/base/text.h"

namespace lanercnn::server {
namespace {

std::atomic<bool> g_json{false};

std::string Quote(const std::string& s) {
  bool plain = !s.empty();
  for (char c : s) {
    if (c == ' ' || c == '"' || c == '=' || c == '\\' || static_cast<unsigned char>(c) < 0x20) {
      plain = false;
    }
  }
  if (plain) return s;
  return nlohmann::json(s).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace

LogFields& LogFields::Add(std::string key, std::string value) {
  // Values often echo requests or files: a refused 1 MiB id costs a bounded
  // line, and control bytes cannot reach a terminal that tails the log.
  fields_.emplace_back(std::move(key), base::EchoSafe(value, kMaxLoggedValueBytes));
  return *this;
}
LogFields& LogFields::Add(std::string key, int64_t value) {
  fields_.emplace_back(std::move(key), value);
  return *this;
}
LogFields& LogFields::Add(std::string key, double value) {
  fields_.emplace_back(std::move(key), value);
  return *this;
}
LogFields& LogFields::Add(std::string key, bool value) {
  fields_.emplace_back(std::move(key), value);
  return *this;
}

std::string LogFields::Text() const {
  std::string out;
  for (const auto& [k, v] : fields_) {
    if (!out.empty()) out += ' ';
    out += k;
    out += '=';
    if (const auto* s = std::get_if<std::string>(&v)) {
      out += Quote(*s);
    } else if (const auto* i = std::get_if<int64_t>(&v)) {
      out += std::to_string(*i);
    } else if (const auto* d = std::get_if<double>(&v)) {
      out += absl::StrFormat("%.6g", *d);
    } else {
      out += std::get<bool>(v) ? "true" : "false";
    }
  }
  return out;
}

std::string LogFields::JsonMembers() const {
  std::string out;
  for (const auto& [k, v] : fields_) {
    if (!out.empty()) out += ',';
    out += nlohmann::json(k).dump();
    out += ':';
    nlohmann::json j;
    if (const auto* s = std::get_if<std::string>(&v)) {
      j = *s;
    } else if (const auto* i = std::get_if<int64_t>(&v)) {
      j = *i;
    } else if (const auto* d = std::get_if<double>(&v)) {
      j = *d;
    } else {
      j = std::get<bool>(v);
    }
    out += j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  }
  return out;
}

absl::Status SetupLogging(const std::string& format, const std::string& level) {
  if (format != "text" && format != "json") {
    return absl::InvalidArgumentError(absl::StrFormat("log format '%s': use text or json", format));
  }
  const spdlog::level::level_enum lvl = spdlog::level::from_str(level);
  if (lvl == spdlog::level::off && level != "off") {
    return absl::InvalidArgumentError(absl::StrFormat("unknown log level '%s'", level));
  }
  g_json = format == "json";
  spdlog::drop("lanercnn");
  auto logger = spdlog::stderr_logger_mt("lanercnn");
  logger->set_level(lvl);
  if (g_json) {
    logger->set_pattern("{\"ts\":\"%Y-%m-%dT%H:%M:%S.%fZ\",\"level\":\"%l\",%v}",
                        spdlog::pattern_time_type::utc);
  } else {
    logger->set_pattern("%Y-%m-%dT%H:%M:%S.%fZ %l %v", spdlog::pattern_time_type::utc);
  }
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
  return absl::OkStatus();
}

void LogEvent(LogLevel level, const std::string& event, const LogFields& fields) {
  std::string body;
  if (g_json) {
    const std::string members = fields.JsonMembers();
    body = "\"event\":" + nlohmann::json(event).dump() + (members.empty() ? "" : "," + members);
  } else {
    const std::string text = fields.Text();
    body = "event=" + event + (text.empty() ? "" : " " + text);
  }
  switch (level) {
    case LogLevel::kDebug:
      spdlog::debug("{}", body);
      break;
    case LogLevel::kInfo:
      spdlog::info("{}", body);
      break;
    case LogLevel::kWarn:
      spdlog::warn("{}", body);
      break;
    case LogLevel::kError:
      spdlog::error("{}", body);
      break;
  }
}

}  // namespace lanercnn::server
