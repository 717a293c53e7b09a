#include "lanercnn/base/json_fields.h"

#include <cmath>

namespace lanercnn::base {

absl::StatusOr<Json> ParseJsonObject(std::string_view text, std::string_view what) {
  Json j = Json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrFormat("%s: not valid JSON", what));
  if (!j.is_object()) return absl::InvalidArgumentError(absl::StrFormat("%s: not a JSON object", what));
  return j;
}

absl::Status JsonFieldError(std::string_view what, std::string_view path, std::string_view problem) {
  return absl::InvalidArgumentError(absl::StrFormat("%s: \"%s\" %s", what, path, problem));
}

absl::StatusOr<int64_t> ReadJsonInt(const Json& j, std::string_view what, std::string_view path,
                                    int64_t lo, int64_t hi) {
  if (!j.is_number_integer()) return JsonFieldError(what, path, "must be an integer");
  // nlohmann keeps integers above INT64_MAX as unsigned.
  if (j.is_number_unsigned() && j.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX)) {
    return JsonFieldError(what, path, absl::StrFormat("= %d is outside [%d, %d]", j.get<uint64_t>(), lo, hi));
  }
  const int64_t v = j.get<int64_t>();
  if (v < lo || v > hi) {
    return JsonFieldError(what, path, absl::StrFormat("= %d is outside [%d, %d]", v, lo, hi));
  }
  return v;
}

absl::StatusOr<double> ReadJsonDouble(const Json& j, std::string_view what, std::string_view path,
                                      double lo, double hi) {
  if (!j.is_number()) return JsonFieldError(what, path, "must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v) || !(v >= lo && v <= hi)) {
    return JsonFieldError(what, path, absl::StrFormat("= %g is outside [%g, %g]", v, lo, hi));
  }
  return v;
}

absl::StatusOr<bool> ReadJsonBool(const Json& j, std::string_view what, std::string_view path) {
  if (!j.is_boolean()) return JsonFieldError(what, path, "must be true or false");
  return j.get<bool>();
}

absl::StatusOr<std::string> ReadJsonString(const Json& j, std::string_view what,
                                           std::string_view path) {
  if (!j.is_string()) return JsonFieldError(what, path, "must be a string");
  return j.get<std::string>();
}

}  // namespace lanercnn::base
