// Our own scene file, "lanercnn.scene.v1" (docs/scenes.md, "## Scene JSON
// format"): the format recorded scenes are saved in and the client sends.
//
// The reader is strict about structure (every field type-checked, unknown
// fields and duplicate keys or actor ids rejected, errors naming the file and
// JSON path) and lenient about data the way the CSV readers are: states out
// of order, duplicate or gapped are counted by NormaliseScene, an unknown
// type is counted and kept as unknown. Nothing here throws: the DOM is built
// with the non-throwing parse and only accessors that cannot throw are used.
#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "lanercnn/scenes/readers.h"

namespace lanercnn::scenes {
namespace {

using nlohmann::json;

constexpr std::string_view kFormat = "lanercnn.scene.v1";

// Path of the value being parsed, for the duplicate-key check that runs as
// a parser callback (the DOM keeps only the last of two equal keys).
class DuplicateKeyCheck {
 public:
  bool operator()(int /*depth*/, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
        StartElement();
        frames_.emplace_back();
        break;
      case json::parse_event_t::array_start:
        StartElement();
        frames_.emplace_back();
        frames_.back().is_array = true;
        break;
      case json::parse_event_t::key: {
        Frame& top = frames_.back();
        top.key = parsed.is_string() ? parsed.get_ref<const std::string&>() : std::string();
        if (!top.keys.insert(top.key).second && error_.empty()) error_ = Path() + ": duplicate key";
        break;
      }
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        if (!frames_.empty()) frames_.pop_back();
        break;
      case json::parse_event_t::value:
        StartElement();
        break;
    }
    return true;
  }
  const std::string& error() const { return error_; }

 private:
  struct Frame {
    bool is_array = false;
    int64_t index = -1;
    std::string key;
    std::set<std::string> keys;
  };
  void StartElement() {
    if (!frames_.empty() && frames_.back().is_array) ++frames_.back().index;
  }
  std::string Path() const {
    std::string path;
    for (const Frame& f : frames_) {
      if (f.is_array) {
        absl::StrAppendFormat(&path, "[%d]", f.index);
      } else {
        if (!path.empty()) path += '.';
        path += f.key;
      }
    }
    return path;
  }
  std::vector<Frame> frames_;
  std::string error_;
};

// Finds the syntax error the DOM parse only reports as "discarded".
class SyntaxErrorSax : public nlohmann::json_sax<json> {
 public:
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return true; }
  bool key(string_t&) override { return true; }
  bool end_object() override { return true; }
  bool start_array(std::size_t) override { return true; }
  bool end_array() override { return true; }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception& ex) override {
    message = ex.what();
    // "[json.exception.parse_error.101] parse error at line 1, column 9: ..."
    if (const size_t close = message.find("] "); message.starts_with("[json.") &&
                                                 close != std::string::npos) {
      message.erase(0, close + 2);
    }
    return false;
  }
  std::string message = "invalid JSON";
};

const char* TypeOf(const json& j) {
  switch (j.type()) {
    case json::value_t::null: return "null";
    case json::value_t::object: return "an object";
    case json::value_t::array: return "an array";
    case json::value_t::string: return "a string";
    case json::value_t::boolean: return "a boolean";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
    case json::value_t::number_float: return "a number";
    case json::value_t::binary: return "binary";
    case json::value_t::discarded: break;
  }
  return "nothing";
}

// Type-checked field access with errors "<file>: <path>: expected ...".
class Checker {
 public:
  explicit Checker(std::string_view file_name) : file_name_(file_name) {}

  absl::Status Error(const std::string& path, std::string_view what) const {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s: %s", file_name_, path, what));
  }
  absl::Status Expected(const std::string& path, const char* what, const json& got) const {
    return Error(path, absl::StrFormat("expected %s, got %s", what, TypeOf(got)));
  }
  // Every key of `object` must be one of `allowed`.
  absl::Status OnlyKnownKeys(const json& object, const std::string& path,
                             std::initializer_list<std::string_view> allowed) const {
    for (auto it = object.begin(); it != object.end(); ++it) {
      bool known = false;
      for (std::string_view a : allowed) known = known || it.key() == a;
      if (!known) return Error(Join(path, it.key()), "unknown field");
    }
    return absl::OkStatus();
  }
  static std::string Join(const std::string& path, std::string_view key) {
    return path.empty() ? std::string(key) : absl::StrFormat("%s.%s", path, key);
  }
  static const json* Find(const json& object, std::string_view key) {
    auto it = object.find(key);
    return it == object.end() ? nullptr : &*it;
  }
  absl::StatusOr<double> Number(const json& object, const std::string& path,
                                std::string_view key) const {
    const json* v = Find(object, key);
    if (v == nullptr) return Error(Join(path, key), "missing (expected a number)");
    if (!v->is_number()) return Expected(Join(path, key), "a number", *v);
    return v->get<double>();
  }
  // Absent and null both mean "not given".
  absl::StatusOr<std::optional<double>> OptionalNumber(const json& object, const std::string& path,
                                                       std::string_view key) const {
    const json* v = Find(object, key);
    if (v == nullptr || v->is_null()) return std::optional<double>();
    if (!v->is_number()) return Expected(Join(path, key), "a number or null", *v);
    return std::optional<double>(v->get<double>());
  }
  absl::StatusOr<std::string> String(const json& object, const std::string& path,
                                     std::string_view key, bool required,
                                     std::string fallback = {}) const {
    const json* v = Find(object, key);
    if (v == nullptr) {
      if (required) return Error(Join(path, key), "missing (expected a string)");
      return fallback;
    }
    if (!v->is_string()) return Expected(Join(path, key), "a string", *v);
    return v->get_ref<const std::string&>();
  }

 private:
  std::string_view file_name_;
};

#define LANERCNN_JSON_ASSIGN(lhs, expr)   \
  do {                                    \
    auto _v = (expr);                     \
    if (!_v.ok()) return _v.status();     \
    lhs = *std::move(_v);                 \
  } while (0)

std::optional<input::ActorType> TypeFromName(std::string_view name) {
  for (input::ActorType t : {input::ActorType::kUnknown, input::ActorType::kVehicle, input::ActorType::kPedestrian,
                      input::ActorType::kCyclist, input::ActorType::kMotorcyclist, input::ActorType::kBus,
                      input::ActorType::kTruck}) {
    if (input::ActorTypeName(t) == name) return t;
  }
  return std::nullopt;
}

absl::Status ReadState(const Checker& c, const json& j, const std::string& path, ActorState& s) {
  if (!j.is_object()) return c.Expected(path, "an object", j);
  absl::Status st = c.OnlyKnownKeys(j, path, {"t", "x", "y", "heading", "vx", "vy"});
  if (!st.ok()) return st;
  LANERCNN_JSON_ASSIGN(s.t, c.Number(j, path, "t"));
  LANERCNN_JSON_ASSIGN(s.x, c.Number(j, path, "x"));
  LANERCNN_JSON_ASSIGN(s.y, c.Number(j, path, "y"));
  LANERCNN_JSON_ASSIGN(s.heading, c.OptionalNumber(j, path, "heading"));
  LANERCNN_JSON_ASSIGN(s.vx, c.OptionalNumber(j, path, "vx"));
  LANERCNN_JSON_ASSIGN(s.vy, c.OptionalNumber(j, path, "vy"));
  if (s.vx.has_value() != s.vy.has_value()) {
    return c.Error(path, "vx and vy must be given together");
  }
  return absl::OkStatus();
}

absl::Status ReadActor(const Checker& c, const json& j, const std::string& path,
                       std::string_view file_name, Actor& actor, ReadReport& report) {
  if (!j.is_object()) return c.Expected(path, "an object", j);
  absl::Status st = c.OnlyKnownKeys(j, path, {"id", "type", "length", "width", "states"});
  if (!st.ok()) return st;
  LANERCNN_JSON_ASSIGN(actor.id, c.String(j, path, "id", /*required=*/true));
  if (actor.id.empty()) return c.Error(Checker::Join(path, "id"), "empty actor id");
  std::string type;
  LANERCNN_JSON_ASSIGN(type, c.String(j, path, "type", /*required=*/false, "unknown"));
  const std::optional<input::ActorType> t = TypeFromName(type);
  actor.type = t.value_or(input::ActorType::kUnknown);
  if (!t.has_value()) {
    report.Note(report.unknown_types,
                absl::StrFormat("%s: %s (id '%s'): unknown type '%s' (kept as unknown)",
                                file_name, path, actor.id, type));
  }
  for (auto [key, field] : {std::pair{"length", &actor.length}, std::pair{"width", &actor.width}}) {
    LANERCNN_JSON_ASSIGN(*field, c.OptionalNumber(j, path, key));
    if (field->has_value() && !(std::isfinite(**field) && **field > 0)) {
      return c.Error(Checker::Join(path, key), "expected a positive number");
    }
  }
  const json* states = Checker::Find(j, "states");
  const std::string states_path = Checker::Join(path, "states");
  if (states == nullptr) return c.Error(states_path, "missing (expected an array)");
  if (!states->is_array()) return c.Expected(states_path, "an array", *states);
  // An actor without states would vanish in NormaliseScene without a count.
  if (states->empty()) return c.Error(states_path, "empty (an actor needs at least one state)");
  actor.states.resize(states->size());
  for (size_t k = 0; k < states->size(); ++k) {
    st = ReadState(c, (*states)[k], absl::StrFormat("%s[%d]", states_path, k), actor.states[k]);
    if (!st.ok()) return st;
  }
  report.rows += static_cast<int64_t>(actor.states.size());
  return absl::OkStatus();
}

absl::StatusOr<ReadResult> ReadSceneJsonOrThrow(std::string_view bytes,
                                                std::string_view file_name) {
  DuplicateKeyCheck duplicates;
  const json doc = json::parse(bytes.begin(), bytes.end(), std::ref(duplicates),
                               /*allow_exceptions=*/false);
  if (doc.is_discarded()) {
    SyntaxErrorSax sax;
    json::sax_parse(bytes.begin(), bytes.end(), &sax);
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: not valid JSON: %s", file_name, sax.message));
  }
  const Checker c(file_name);
  if (!duplicates.error().empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: %s", file_name, duplicates.error()));
  }
  if (!doc.is_object()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: expected an object at the top level, got %s", file_name, TypeOf(doc)));
  }
  absl::Status st = c.OnlyKnownKeys(
      doc, "", {"format", "map_id", "source", "recording_id", "dt", "focal_actor_ids", "actors"});
  if (!st.ok()) return st;
  std::string format;
  LANERCNN_JSON_ASSIGN(format, c.String(doc, "", "format", /*required=*/true));
  if (format != kFormat) {
    return c.Error("format", absl::StrFormat("expected \"%s\", got \"%s\"", kFormat, format));
  }
  ReadResult result;
  Scene& scene = result.scene;
  LANERCNN_JSON_ASSIGN(scene.map_id, c.String(doc, "", "map_id", /*required=*/true));
  LANERCNN_JSON_ASSIGN(scene.source, c.String(doc, "", "source", /*required=*/false));
  LANERCNN_JSON_ASSIGN(scene.recording_id, c.String(doc, "", "recording_id", /*required=*/false));
  std::optional<double> dt;
  LANERCNN_JSON_ASSIGN(dt, c.OptionalNumber(doc, "", "dt"));
  if (dt.has_value() && !(std::isfinite(*dt) && *dt > 0)) {
    return c.Error("dt", "expected a positive number");
  }
  scene.dt = dt.value_or(0.1);

  const json* actors = Checker::Find(doc, "actors");
  if (actors == nullptr) return c.Error("actors", "missing (expected an array)");
  if (!actors->is_array()) return c.Expected("actors", "an array", *actors);
  std::map<std::string, size_t> index_of;
  scene.actors.resize(actors->size());
  for (size_t i = 0; i < actors->size(); ++i) {
    const std::string path = absl::StrFormat("actors[%d]", i);
    st = ReadActor(c, (*actors)[i], path, file_name, scene.actors[i], result.report);
    if (!st.ok()) return st;
    auto [it, inserted] = index_of.emplace(scene.actors[i].id, i);
    if (!inserted) {
      return c.Error(path + ".id", absl::StrFormat("duplicate actor id '%s' (also actors[%d])",
                                                   scene.actors[i].id, it->second));
    }
  }

  if (const json* focal = Checker::Find(doc, "focal_actor_ids"); focal != nullptr) {
    if (!focal->is_array()) return c.Expected("focal_actor_ids", "an array", *focal);
    for (size_t k = 0; k < focal->size(); ++k) {
      const json& id = (*focal)[k];
      const std::string path = absl::StrFormat("focal_actor_ids[%d]", k);
      if (!id.is_string()) return c.Expected(path, "a string", id);
      const std::string& s = id.get_ref<const std::string&>();
      if (!index_of.contains(s)) return c.Error(path, absl::StrFormat("no actor with id '%s'", s));
      for (const std::string& earlier : scene.focal_actor_ids) {
        if (earlier == s) return c.Error(path, absl::StrFormat("'%s' is listed twice", s));
      }
      scene.focal_actor_ids.push_back(s);
    }
  }
  NormaliseScene(scene, result.report, file_name);
  return result;
}

std::string Dump(const nlohmann::ordered_json& j) {
  // Invalid UTF-8 in an id would make dump() throw; it is replaced instead.
  return j.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

}  // namespace

absl::StatusOr<ReadResult> ReadSceneJson(std::string_view bytes, std::string_view file_name) {
  // The parse and all accessors used are non-throwing; this is the last
  // line against allocation failure, so no exception leaves the reader.
  try {
    return ReadSceneJsonOrThrow(bytes, file_name);
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrFormat("%s: %s", file_name, e.what()));
  }
}

// Numbers print as nlohmann's shortest round-trip decimals, so a written
// double reads back bit for bit. Absent optional fields are left out.
std::string WriteSceneJson(const Scene& scene) {
  using ojson = nlohmann::ordered_json;
  // One actor header and one state per line: diffable and still compact.
  std::string out = "{";
  auto field = [&](const char* key, const ojson& value, bool last = false) {
    absl::StrAppendFormat(&out, "\n  %s: %s%s", Dump(ojson(key)), Dump(value), last ? "" : ",");
  };
  field("format", std::string(kFormat));
  field("map_id", scene.map_id);
  field("source", scene.source);
  field("recording_id", scene.recording_id);
  field("dt", scene.dt);
  field("focal_actor_ids", scene.focal_actor_ids);
  out += "\n  \"actors\": [";
  for (size_t i = 0; i < scene.actors.size(); ++i) {
    const Actor& a = scene.actors[i];
    ojson head;
    head["id"] = a.id;
    head["type"] = std::string(input::ActorTypeName(a.type));
    if (a.length) head["length"] = *a.length;
    if (a.width) head["width"] = *a.width;
    std::string h = Dump(head);
    h.pop_back();  // Reopen the object to append "states".
    absl::StrAppendFormat(&out, "%s\n    %s,\"states\":[", i == 0 ? "" : ",", h);
    for (size_t k = 0; k < a.states.size(); ++k) {
      const ActorState& s = a.states[k];
      ojson j;
      j["t"] = s.t;
      j["x"] = s.x;
      j["y"] = s.y;
      if (s.heading) j["heading"] = *s.heading;
      if (s.vx && s.vy) {
        j["vx"] = *s.vx;
        j["vy"] = *s.vy;
      }
      absl::StrAppendFormat(&out, "%s\n      %s", k == 0 ? "" : ",", Dump(j));
    }
    out += "\n    ]}";
  }
  out += scene.actors.empty() ? "]\n}\n" : "\n  ]\n}\n";
  return out;
}

}  // namespace lanercnn::scenes
