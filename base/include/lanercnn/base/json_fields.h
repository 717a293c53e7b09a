// JsonFields<T>: the one way a config (the server's, the trainer's, the
// model's) is read from JSON and written back.
//
// Each key of a JSON object is bound once to a place in a T with its type and
// range; that one binding reads the key, checks it and writes it back, so a
// config's reader, its writer and its list of keys cannot drift apart.
//
// Promises:
//  - Strict: a key that is not bound is an error, as is a value of the wrong
//    type or outside its range. Keys left out keep the T's default.
//  - Every error is InvalidArgument and names the config and the key's full
//    path, e.g.  train config: "model.channels" = 3 is outside [4, 1024].
//  - Integers must be JSON integers (1.5 is not an int); doubles must be
//    finite numbers; nothing here throws.
#ifndef LANERCNN_BASE_JSON_FIELDS_H_
#define LANERCNN_BASE_JSON_FIELDS_H_

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_format.h"

namespace lanercnn::base {

using Json = nlohmann::json;

// The object in `text`; InvalidArgument naming `what` when it does not parse
// or is not an object.
absl::StatusOr<Json> ParseJsonObject(std::string_view text, std::string_view what);

// "<what>: \"<path>\" <problem>", as InvalidArgument.
absl::Status JsonFieldError(std::string_view what, std::string_view path, std::string_view problem);

// Checks shared by the bindings (path names the key in errors).
absl::StatusOr<int64_t> ReadJsonInt(const Json& j, std::string_view what, std::string_view path,
                                    int64_t lo, int64_t hi);
absl::StatusOr<double> ReadJsonDouble(const Json& j, std::string_view what, std::string_view path,
                                      double lo, double hi);
absl::StatusOr<bool> ReadJsonBool(const Json& j, std::string_view what, std::string_view path);
absl::StatusOr<std::string> ReadJsonString(const Json& j, std::string_view what,
                                           std::string_view path);

template <typename T>
class JsonFields {
 public:
  // How a custom key is read: the value, its full path (for errors), the T.
  using ReadFn = std::function<absl::Status(const Json&, const std::string& path, T&)>;
  using WriteFn = std::function<Json(const T&)>;

  // `what` names the config in errors: "train config", "server config".
  explicit JsonFields(std::string what) : what_(std::move(what)) {}

  const std::string& what() const { return what_; }

  // Integer members of any width; `lo`/`hi` default to the type's range.
  template <typename Int, typename = std::enable_if_t<std::is_integral_v<Int> &&
                                                      !std::is_same_v<Int, bool>>>
  JsonFields& Integer(std::string key, Int T::*member,
                      int64_t lo = static_cast<int64_t>(std::numeric_limits<Int>::min()),
                      int64_t hi = ClampedMax<Int>()) {
    return IntegerAt<Int>(std::move(key), MemberPlace(member), lo, hi);
  }
  // The same for the place `at` names, a generic lambda such as
  // [](auto& c) -> auto& { return c.loss.hardest_negatives; } (a member of a
  // member); it is called on T& to read and on const T& to write.
  template <typename Int, typename At>
  JsonFields& IntegerAt(std::string key, At at, int64_t lo, int64_t hi) {
    return Scalar(std::move(key), at, IntReader(lo, hi));
  }

  JsonFields& Number(std::string key, double T::*member,
                     double lo = std::numeric_limits<double>::lowest(),
                     double hi = std::numeric_limits<double>::max()) {
    return NumberAt(std::move(key), MemberPlace(member), lo, hi);
  }
  template <typename At>
  JsonFields& NumberAt(std::string key, At at, double lo, double hi) {
    return Scalar(std::move(key), at,
                  [lo, hi](const Json& j, std::string_view what, std::string_view path) {
                    return ReadJsonDouble(j, what, path, lo, hi);
                  });
  }

  JsonFields& Flag(std::string key, bool T::*member) {
    return Scalar(std::move(key), MemberPlace(member), &ReadJsonBool);
  }

  JsonFields& Text(std::string key, std::string T::*member) {
    return Scalar(std::move(key), MemberPlace(member), &ReadJsonString);
  }

  // A list of strings (each entry checked as Text).
  JsonFields& TextList(std::string key, std::vector<std::string> T::*member) {
    return List(std::move(key), member, "strings", &ReadJsonString);
  }

  // A list of integers in [lo, hi].
  template <typename Int>
  JsonFields& IntegerList(std::string key, std::vector<Int> T::*member, int64_t lo, int64_t hi) {
    return List(std::move(key), member, "integers", IntReader(lo, hi));
  }

  // A nested object read by its own fields (errors name "key.inner").
  template <typename U>
  JsonFields& Object(std::string key, U T::*member, const JsonFields<U>& fields) {
    return Custom(
        std::move(key),
        [fields, member](const Json& j, const std::string& path, T& t) {
          return fields.Read(j, t.*member, path);
        },
        [fields, member](const T& t) { return fields.Write(t.*member); });
  }

  // Anything else. `write` may be empty: the key is then read only.
  JsonFields& Custom(std::string key, ReadFn read, WriteFn write = nullptr) {
    fields_[std::move(key)] = Field{std::move(read), std::move(write)};
    return *this;
  }

  // Applies every key of `object` to `out`; `prefix` is the object's own path
  // when it is nested in a larger config ("" at the top).
  absl::Status Read(const Json& object, T& out, std::string_view prefix = "") const {
    if (!object.is_object()) {
      if (prefix.empty()) {
        return absl::InvalidArgumentError(absl::StrFormat("%s: not a JSON object", what_));
      }
      return JsonFieldError(what_, prefix, "must be an object");
    }
    for (const auto& [key, value] : object.items()) {
      const std::string path = prefix.empty() ? key : absl::StrFormat("%s.%s", prefix, key);
      const auto it = fields_.find(key);
      if (it == fields_.end()) {
        return absl::InvalidArgumentError(absl::StrFormat("%s: unknown key \"%s\"", what_, path));
      }
      if (absl::Status s = it->second.read(value, path, out); !s.ok()) return s;
    }
    return absl::OkStatus();
  }

  // Every bound key that has a writer, in key order.
  Json Write(const T& value) const {
    Json j = Json::object();
    for (const auto& [key, field] : fields_) {
      if (field.write) j[key] = field.write(value);
    }
    return j;
  }

  // The bound keys, in order (for docs and tests).
  std::vector<std::string> Keys() const {
    std::vector<std::string> keys;
    for (const auto& [key, field] : fields_) keys.push_back(key);
    return keys;
  }

 private:
  // Every scalar binding: `read` checks the JSON value (naming `what` and the
  // path in errors) and its result is stored, converted to the place's type.
  template <typename At, typename Reader>
  JsonFields& Scalar(std::string key, At at, Reader read) {
    const std::string what = what_;
    return Custom(
        std::move(key),
        [what, at, read](const Json& j, const std::string& path, T& t) -> absl::Status {
          auto v = read(j, what, path);
          if (!v.ok()) return v.status();
          using Place = std::remove_reference_t<decltype(at(t))>;
          at(t) = static_cast<Place>(*std::move(v));
          return absl::OkStatus();
        },
        [at](const T& t) { return Json(at(t)); });
  }

  // Every list binding: an array whose entries each pass `read`, errors naming
  // "key[i]"; `kind` names the entries when the value is not an array.
  template <typename Elem, typename Reader>
  JsonFields& List(std::string key, std::vector<Elem> T::*member, std::string_view kind,
                   Reader read) {
    const std::string what = what_;
    const std::string not_array = absl::StrFormat("must be an array of %s", kind);
    return Custom(
        std::move(key),
        [what, member, not_array, read](const Json& j, const std::string& path,
                                        T& t) -> absl::Status {
          if (!j.is_array()) return JsonFieldError(what, path, not_array);
          std::vector<Elem> out;
          for (size_t i = 0; i < j.size(); ++i) {
            auto v = read(j[i], what, absl::StrFormat("%s[%d]", path, i));
            if (!v.ok()) return v.status();
            out.push_back(static_cast<Elem>(*std::move(v)));
          }
          t.*member = std::move(out);
          return absl::OkStatus();
        },
        [member](const T& t) { return Json(t.*member); });
  }

  template <typename M>
  static auto MemberPlace(M T::*member) {
    return [member](auto& t) -> auto& { return t.*member; };
  }

  static auto IntReader(int64_t lo, int64_t hi) {
    return [lo, hi](const Json& j, std::string_view what, std::string_view path) {
      return ReadJsonInt(j, what, path, lo, hi);
    };
  }

  template <typename Int>
  static constexpr int64_t ClampedMax() {
    if constexpr (std::numeric_limits<Int>::max() > std::numeric_limits<int64_t>::max()) {
      return std::numeric_limits<int64_t>::max();
    } else {
      return static_cast<int64_t>(std::numeric_limits<Int>::max());
    }
  }

  struct Field {
    ReadFn read;
    WriteFn write;
  };
  std::string what_;
  std::map<std::string, Field, std::less<>> fields_;
};

}  // namespace lanercnn::base

#endif  // LANERCNN_BASE_JSON_FIELDS_H_
