#include "scene_file.h"

#include <zlib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <vector>

#include "absl/strings/str_format.h"

namespace lanercnn::client {
namespace {

struct State {
  double t = 0;
  double x = 0, y = 0;
  std::optional<double> heading, vx, vy;
};
struct Track {
  std::string id;
  v1::ActorType type = v1::ACTOR_TYPE_UNKNOWN;
  std::optional<double> length, width;
  std::vector<State> states;
};
struct Parsed {
  std::string map_id;
  std::vector<Track> tracks;
  std::vector<std::string> focal;
  double default_at = 0;
};

std::string Lower(std::string_view s) {
  std::string out;
  for (char c : s) out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string Trim(std::string_view s) {
  size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t' || s[a] == '\r' || s[a] == '"')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r' || s[b - 1] == '"')) --b;
  return std::string(s.substr(a, b - a));
}

std::vector<std::string> SplitCsv(std::string_view line) {
  std::vector<std::string> out;
  std::string field;
  bool quoted = false;
  for (char c : line) {
    if (c == '"') {
      quoted = !quoted;
    } else if (c == ',' && !quoted) {
      out.push_back(Trim(field));
      field.clear();
    } else {
      field += c;
    }
  }
  out.push_back(Trim(field));
  return out;
}

bool ParseDouble(const std::string& s, double& out) {
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, out);
  return r.ec == std::errc() && r.ptr == end && std::isfinite(out);
}

// Lines of a CSV file with the header's column indices.
struct Csv {
  std::map<std::string, size_t> columns;
  std::vector<std::vector<std::string>> rows;
  std::vector<int> line_numbers;
};

absl::StatusOr<Csv> ReadCsv(std::string_view text, const std::string& path) {
  Csv csv;
  size_t pos = 0;
  int line_no = 0;
  bool header = true;
  if (text.substr(0, 3) == "\xEF\xBB\xBF") pos = 3;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (Trim(line).empty()) continue;
    std::vector<std::string> fields = SplitCsv(line);
    if (header) {
      for (size_t i = 0; i < fields.size(); ++i) csv.columns[fields[i]] = i;
      header = false;
      continue;
    }
    csv.rows.push_back(std::move(fields));
    csv.line_numbers.push_back(line_no);
  }
  if (header) return absl::InvalidArgumentError(absl::StrFormat("%s: empty file", path));
  return csv;
}

absl::StatusOr<Parsed> ParseSceneJson(std::string_view text, const std::string& path) {
  const nlohmann::json j = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: not a JSON object", path));
  }
  if (j.value("format", std::string()) != "lanercnn.scene.v1") {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: format must be \"lanercnn.scene.v1\" (docs/scenes.md)", path));
  }
  Parsed p;
  if (j.contains("map_id") && j["map_id"].is_string()) p.map_id = j["map_id"].get<std::string>();
  if (j.contains("focal_actor_ids") && j["focal_actor_ids"].is_array()) {
    for (const auto& f : j["focal_actor_ids"]) {
      if (f.is_string()) p.focal.push_back(f.get<std::string>());
    }
  }
  if (!j.contains("actors") || !j["actors"].is_array()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: actors must be an array", path));
  }
  auto number = [](const nlohmann::json& o, const char* key) -> std::optional<double> {
    if (!o.contains(key) || !o[key].is_number()) return std::nullopt;
    return o[key].get<double>();
  };
  double latest = -INFINITY;
  for (size_t i = 0; i < j["actors"].size(); ++i) {
    const auto& a = j["actors"][i];
    if (!a.is_object() || !a.contains("id") || !a["id"].is_string() || !a.contains("states") ||
        !a["states"].is_array()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: actors[%d] needs a string id and a states array", path, i));
    }
    Track t;
    t.id = a["id"].get<std::string>();
    t.type = ActorTypeFromName(a.value("type", std::string("unknown")));
    t.length = number(a, "length");
    t.width = number(a, "width");
    for (size_t k = 0; k < a["states"].size(); ++k) {
      const auto& s = a["states"][k];
      const auto tt = number(s, "t"), x = number(s, "x"), y = number(s, "y");
      if (!tt || !x || !y) {
        return absl::InvalidArgumentError(
            absl::StrFormat("%s: actors[%d].states[%d] needs numbers t, x and y", path, i, k));
      }
      State st{*tt, *x, *y, number(s, "heading"), number(s, "vx"), number(s, "vy")};
      if (!st.vx || !st.vy) st.vx = st.vy = std::nullopt;
      latest = std::max(latest, st.t);
      t.states.push_back(st);
    }
    p.tracks.push_back(std::move(t));
  }
  p.default_at = std::isfinite(latest) ? latest : 0.0;
  return p;
}

std::string ParentFolder(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos || slash == 0) return "";
  const size_t prev = path.find_last_of('/', slash - 1);
  return path.substr(prev == std::string::npos ? 0 : prev + 1,
                     prev == std::string::npos ? slash : slash - prev - 1);
}

absl::StatusOr<Parsed> ParseInteraction(const Csv& csv, const std::string& path) {
  for (const char* col : {"track_id", "timestamp_ms", "agent_type", "x", "y"}) {
    if (csv.columns.count(col) == 0) {
      return absl::InvalidArgumentError(absl::StrFormat("%s: missing column '%s'", path, col));
    }
  }
  auto col = [&](const char* name) -> std::optional<size_t> {
    auto it = csv.columns.find(name);
    return it == csv.columns.end() ? std::nullopt : std::optional<size_t>(it->second);
  };
  Parsed p;
  p.map_id = ParentFolder(path);
  std::map<std::string, size_t> index;
  double first = INFINITY;
  for (size_t r = 0; r < csv.rows.size(); ++r) {
    const auto& f = csv.rows[r];
    if (f.size() != csv.columns.size()) continue;
    double ms = 0, x = 0, y = 0;
    if (!ParseDouble(f[*col("timestamp_ms")], ms) || !ParseDouble(f[*col("x")], x) ||
        !ParseDouble(f[*col("y")], y)) {
      continue;
    }
    const std::string& id = f[*col("track_id")];
    auto [it, inserted] = index.emplace(id, p.tracks.size());
    if (inserted) {
      Track t;
      t.id = id;
      const std::string type = Lower(f[*col("agent_type")]);
      if (type == "car" || type == "van")
        t.type = v1::ACTOR_TYPE_VEHICLE;
      else if (type == "truck" || type == "trailer")
        t.type = v1::ACTOR_TYPE_TRUCK;
      else if (type == "bus")
        t.type = v1::ACTOR_TYPE_BUS;
      else if (type == "pedestrian" || type == "pedestrian/bicycle")
        t.type = v1::ACTOR_TYPE_PEDESTRIAN;
      else if (type == "bicycle" || type == "cyclist")
        t.type = v1::ACTOR_TYPE_CYCLIST;
      else if (type == "motorcycle" || type == "motorcyclist")
        t.type = v1::ACTOR_TYPE_MOTORCYCLIST;
      else
        t.type = v1::ACTOR_TYPE_UNKNOWN;
      double v = 0;
      if (col("length") && ParseDouble(f[*col("length")], v) && v > 0) t.length = v;
      if (col("width") && ParseDouble(f[*col("width")], v) && v > 0) t.width = v;
      p.tracks.push_back(std::move(t));
    }
    State s{ms / 1000.0, x, y, std::nullopt, std::nullopt, std::nullopt};
    double v = 0, w = 0;
    if (col("psi_rad") && ParseDouble(f[*col("psi_rad")], v)) s.heading = v;
    if (col("vx") && col("vy") && ParseDouble(f[*col("vx")], v) && ParseDouble(f[*col("vy")], w)) {
      s.vx = v;
      s.vy = w;
    }
    first = std::min(first, s.t);
    p.tracks[it->second].states.push_back(s);
  }
  p.default_at = std::isfinite(first) ? first + 1.9 : 0.0;
  return p;
}

absl::StatusOr<Parsed> ParseArgoverse1(const Csv& csv, const std::string& path) {
  for (const char* col : {"TIMESTAMP", "TRACK_ID", "OBJECT_TYPE", "X", "Y", "CITY_NAME"}) {
    if (csv.columns.count(col) == 0) {
      return absl::InvalidArgumentError(absl::StrFormat("%s: missing column '%s'", path, col));
    }
  }
  const size_t ct = csv.columns.at("TIMESTAMP"), cid = csv.columns.at("TRACK_ID"),
               ctype = csv.columns.at("OBJECT_TYPE"), cx = csv.columns.at("X"),
               cy = csv.columns.at("Y"), ccity = csv.columns.at("CITY_NAME");
  std::set<double> stamps;
  for (const auto& f : csv.rows) {
    double t = 0;
    if (f.size() == csv.columns.size() && ParseDouble(f[ct], t)) stamps.insert(t);
  }
  std::map<double, int> sweep;
  for (double t : stamps) sweep.emplace(t, static_cast<int>(sweep.size()));
  Parsed p;
  std::map<std::string, size_t> index;
  for (const auto& f : csv.rows) {
    double t = 0, x = 0, y = 0;
    if (f.size() != csv.columns.size() || !ParseDouble(f[ct], t) || !ParseDouble(f[cx], x) ||
        !ParseDouble(f[cy], y)) {
      continue;
    }
    if (p.map_id.empty() && !f[ccity].empty()) p.map_id = f[ccity] + "_lane_centerlines";
    auto [it, inserted] = index.emplace(f[cid], p.tracks.size());
    if (inserted) {
      Track tr;
      tr.id = f[cid];
      tr.type = v1::ACTOR_TYPE_VEHICLE;  // AV1 has no classes (as the scenes reader).
      if (f[ctype] == "AGENT") p.focal.push_back(f[cid]);
      p.tracks.push_back(std::move(tr));
    }
    p.tracks[it->second].states.push_back(
        {0.1 * sweep[t], x, y, std::nullopt, std::nullopt, std::nullopt});
  }
  p.default_at = 1.9;
  return p;
}

absl::StatusOr<std::string> Gunzip(const std::string& bytes, const std::string& path) {
  z_stream zs{};
  if (inflateInit2(&zs, 16 + MAX_WBITS) != Z_OK) return absl::InternalError("zlib init failed");
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
  zs.avail_in = static_cast<uInt>(bytes.size());
  std::string out;
  char buffer[1 << 16];
  int rc = Z_OK;
  while (rc != Z_STREAM_END) {
    zs.next_out = reinterpret_cast<Bytef*>(buffer);
    zs.avail_out = sizeof(buffer);
    rc = inflate(&zs, Z_NO_FLUSH);
    if ((rc != Z_OK && rc != Z_STREAM_END) ||
        (rc == Z_OK && zs.avail_in == 0 && zs.avail_out != 0)) {
      inflateEnd(&zs);
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: corrupt or truncated gzip data", path));
    }
    out.append(buffer, sizeof(buffer) - zs.avail_out);
  }
  inflateEnd(&zs);
  return out;
}

}  // namespace

v1::ActorType ActorTypeFromName(std::string_view name) {
  const std::string n = Lower(name);
  if (n == "vehicle" || n == "car") return v1::ACTOR_TYPE_VEHICLE;
  if (n == "pedestrian") return v1::ACTOR_TYPE_PEDESTRIAN;
  if (n == "cyclist") return v1::ACTOR_TYPE_CYCLIST;
  if (n == "motorcyclist") return v1::ACTOR_TYPE_MOTORCYCLIST;
  if (n == "bus") return v1::ACTOR_TYPE_BUS;
  if (n == "truck") return v1::ACTOR_TYPE_TRUCK;
  return v1::ACTOR_TYPE_UNKNOWN;
}

absl::StatusOr<v1::PredictRequest> SceneToRequest(std::string_view text, const std::string& path,
                                                  const SceneFileOptions& options) {
  SceneFormat format = options.format;
  absl::StatusOr<Csv> csv = Csv{};
  if (format == SceneFormat::kAuto) {
    const bool json = path.size() >= 5 && path.compare(path.size() - 5, 5, ".json") == 0;
    if (json) {
      format = SceneFormat::kSceneJson;
    } else {
      csv = ReadCsv(text, path);
      if (!csv.ok()) return csv.status();
      if (csv->columns.count("TRACK_ID") > 0 && csv->columns.count("CITY_NAME") > 0) {
        format = SceneFormat::kArgoverse1Csv;
      } else if (csv->columns.count("track_id") > 0 && csv->columns.count("timestamp_ms") > 0) {
        format = SceneFormat::kInteractionCsv;
      } else {
        return absl::InvalidArgumentError(absl::StrFormat(
            "%s: not a scene JSON, INTERACTION track CSV or Argoverse 1 CSV", path));
      }
    }
  } else if (format != SceneFormat::kSceneJson) {
    csv = ReadCsv(text, path);
    if (!csv.ok()) return csv.status();
  }
  absl::StatusOr<Parsed> parsed = format == SceneFormat::kSceneJson ? ParseSceneJson(text, path)
                                  : format == SceneFormat::kInteractionCsv
                                      ? ParseInteraction(*csv, path)
                                      : ParseArgoverse1(*csv, path);
  if (!parsed.ok()) return parsed.status();
  if (!options.map_id.empty()) parsed->map_id = options.map_id;
  if (parsed->map_id.empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: no map id; pass --map-id", path));
  }
  const double at = options.at.value_or(parsed->default_at);
  const auto at_us = static_cast<int64_t>(std::llround(at * 1e6));
  const auto history_us = static_cast<int64_t>(std::llround(options.history_seconds * 1e6));

  v1::PredictRequest request;
  request.set_map_id(parsed->map_id);
  request.set_reference_time_us(at_us);
  std::set<std::string> kept;
  for (Track& t : parsed->tracks) {
    std::stable_sort(t.states.begin(), t.states.end(),
                     [](const State& a, const State& b) { return a.t < b.t; });
    v1::Actor actor;
    actor.set_id(t.id);
    actor.set_type(t.type);
    if (t.length) actor.set_length(*t.length);
    if (t.width) actor.set_width(*t.width);
    int64_t last = INT64_MIN;
    for (const State& s : t.states) {
      const auto us = static_cast<int64_t>(std::llround(s.t * 1e6));
      if (us > at_us || at_us - us > history_us || us == last) continue;
      last = us;
      v1::ActorState* st = actor.add_states();
      st->set_timestamp_us(us);
      st->set_x(s.x);
      st->set_y(s.y);
      if (s.heading) st->set_heading(*s.heading);
      if (s.vx && s.vy) {
        st->set_vx(*s.vx);
        st->set_vy(*s.vy);
      }
    }
    if (actor.states_size() == 0) continue;
    kept.insert(actor.id());
    *request.add_actors() = std::move(actor);
  }
  if (options.focal_only) {
    for (const std::string& f : parsed->focal) {
      if (kept.count(f) > 0) request.add_target_actor_ids(f);
    }
  }
  return request;
}

absl::StatusOr<v1::PredictRequest> ReadSceneFile(const std::string& path,
                                                 const SceneFileOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrFormat("cannot read %s", path));
  std::stringstream ss;
  ss << in.rdbuf();
  std::string bytes = ss.str();
  std::string name = path;
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
      static_cast<unsigned char>(bytes[1]) == 0x8b) {
    auto inflated = Gunzip(bytes, path);
    if (!inflated.ok()) return inflated.status();
    bytes = *std::move(inflated);
    if (name.size() > 3 && name.compare(name.size() - 3, 3, ".gz") == 0)
      name.resize(name.size() - 3);
  }
  return SceneToRequest(bytes, name, options);
}

}  // namespace lanercnn::client
