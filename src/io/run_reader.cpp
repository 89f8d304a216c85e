// SPDX-License-Identifier: MIT
#include "earshot/io/run_reader.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace earshot::io {

using nlohmann::json;

namespace {

bool finite(const json& v) { return v.is_number() && std::isfinite(v.get<double>()); }

// "expected X", or "missing; expected X" when there is no value.
std::string expectation(const json* value, const std::string& what) {
  return (value ? "expected " : "missing; expected ") + what;
}

std::string index_key(const std::string& base, std::size_t i) { return base + "[" + std::to_string(i) + "]"; }

// Where the checks of one line (or of the truth, line 0) report to.
struct place {
  problem_list& problems;
  int line;
  void add(const std::string& key, const json* value, const std::string& message) const {
    problems.add(line, key, value, message);
  }
};

const json* find(const json& obj, const char* key) {
  const auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

// obj[key] as a finite number; a problem at prefix + key when it is missing (and required) or not one.
bool number(const place& at, const json& obj, const char* key, const std::string& prefix, double& out,
            bool required = true, const char* what = "a finite number") {
  const json* v = find(obj, key);
  if (!v && !required) return false;
  if (!v || !finite(*v)) {
    at.add(prefix + key, v, expectation(v, what));
    return false;
  }
  out = v->get<double>();
  return true;
}

// obj's x, y, z, each checked.
bool xyz(const place& at, const json& obj, const std::string& prefix, vec3& out) {
  const bool ok_x = number(at, obj, "x", prefix, out.x);
  const bool ok_y = number(at, obj, "y", prefix, out.y);
  return number(at, obj, "z", prefix, out.z) && ok_x && ok_y;
}

constexpr const char* point_expected = "null or an object with numbers x, y, z (m) or azimuth, elevation (degrees)";
constexpr const char* track_expected = "an object with an integer id and numbers x, y, z (m) or azimuth, elevation";

// A position: x, y, z, or azimuth, elevation and distance (1 m when absent); every field present must be a
// finite number. The fields not written are computed.
bool read_point(const place& at, const json& v, const std::string& key, bool with_energy, point& out,
                const char* expected = point_expected) {
  if (!v.is_object()) {
    at.add(key, &v, "expected " + std::string(expected));
    return false;
  }
  const char* names[] = {"x", "y", "z", "azimuth", "elevation", "distance"};
  std::optional<double> got[6];
  bool ok = true;
  for (int i = 0; i < 6; ++i) {
    double d = 0;
    if (!find(v, names[i])) continue;
    if (number(at, v, names[i], key + ".", d))
      got[i] = d;
    else
      ok = false;
  }
  if (with_energy && find(v, "energy")) {
    double e = 0;
    if (number(at, v, "energy", key + ".", e))
      out.energy = e;
    else
      ok = false;
  }
  if (const json* sv = find(v, "distance_sigma"); sv && !sv->is_null()) {
    if (finite(*sv) && sv->get<double>() >= 0)
      out.distance_sigma = sv->get<double>();
    else {
      at.add(key + ".distance_sigma", sv, "expected a number >= 0 (m, one standard deviation of the distance)");
      ok = false;
    }
  }
  if (!ok) return false;
  if (got[0] && got[1] && got[2]) {
    out.p = {*got[0], *got[1], *got[2]};
    out.azimuth_deg = got[3] ? *got[3] : azimuth_deg(out.p);
    out.elevation_deg = got[4] ? *got[4] : elevation_deg(out.p);
    out.distance_m = got[5] ? *got[5] : norm(out.p);
    return true;
  }
  if (got[3] && got[4]) {
    out.azimuth_deg = *got[3];
    out.elevation_deg = *got[4];
    out.distance_m = got[5] ? *got[5] : 1.0;
    out.p = from_spherical_deg(out.azimuth_deg, out.elevation_deg, out.distance_m);
    return true;
  }
  at.add(key, &v, "lacks a position; expected " + std::string(expected));
  return false;
}

bool read_tracks(const place& at, const json& v, std::vector<track_point>& out) {
  if (!v.is_array()) {
    at.add("tracks", &v, "expected an array of tracks");
    return false;
  }
  bool ok = true;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const json& jt = v[i];
    const std::string key = index_key("tracks", i);
    track_point tp;
    bool good = read_point(at, jt, key, false, tp.at, track_expected);
    if (!jt.is_object()) {
      ok = false;
      continue;
    }
    const json* id = find(jt, "id");
    if (!id || !id->is_number_integer()) {
      at.add(key + ".id", id, expectation(id, "a whole number"));
      good = false;
    } else {
      tp.id = id->get<long long>();
    }
    if (good)
      out.push_back(tp);
    else
      ok = false;
  }
  return ok;
}

// The shape of the first valid sector maps; every later line must have the same.
struct map_shape {
  int line = 0;
  std::size_t layers = 0, sectors = 0, fields = 0;
};

// Stops at the first problem: one per line is enough to see what is wrong.
bool read_sector_maps(const place& at, const json& v, map_shape& shape, std::vector<sector_layer>& out) {
  if (!v.is_array() || v.empty()) {
    at.add("sector_maps", &v, "expected a non-empty array of height layers");
    return false;
  }
  const bool first = shape.line == 0;
  const std::string as_on = " as on line " + std::to_string(shape.line);
  if (!first && v.size() != shape.layers) {
    at.add("sector_maps", nullptr,
           "has " + std::to_string(v.size()) + " layers; expected " + std::to_string(shape.layers) + as_on);
    return false;
  }
  map_shape s = shape;
  std::vector<sector_layer> layers(v.size());
  for (std::size_t l = 0; l < v.size(); ++l) {
    const json& layer = v[l];
    const std::string lk = index_key("sector_maps", l);
    if (!layer.is_object()) {
      at.add(lk, &layer, "expected an object {height, values}");
      return false;
    }
    if (!number(at, layer, "height", lk + ".", layers[l].height_m)) return false;
    const json* vals = find(layer, "values");
    if (!vals || !vals->is_array() || vals->empty()) {
      at.add(lk + ".values", vals, expectation(vals, "an array of sectors, each an array of distance-field values"));
      return false;
    }
    if (first && l == 0) s.sectors = vals->size();
    if (vals->size() != s.sectors) {
      at.add(lk + ".values", nullptr,
             "has " + std::to_string(vals->size()) + " sectors; expected " + std::to_string(s.sectors) +
                 (first ? std::string(" as in layer 0") : as_on));
      return false;
    }
    for (std::size_t k = 0; k < vals->size(); ++k) {
      const json& cells = (*vals)[k];
      const std::string sk = lk + ".values" + "[" + std::to_string(k) + "]";
      if (!cells.is_array() || cells.empty()) {
        at.add(sk, &cells, "expected an array of distance-field values");
        return false;
      }
      if (first && l == 0 && k == 0) s.fields = cells.size();
      if (cells.size() != s.fields) {
        at.add(sk, nullptr,
               "has " + std::to_string(cells.size()) + " distance fields; expected " + std::to_string(s.fields));
        return false;
      }
      std::vector<double> row(cells.size());
      for (std::size_t f = 0; f < cells.size(); ++f) {
        if (!finite(cells[f]) || cells[f].get<double>() < -1e-6 || cells[f].get<double>() > 1 + 1e-6) {
          at.add(index_key(sk, f), &cells[f], "expected a number in [0, 1]");
          return false;
        }
        row[f] = cells[f].get<double>();
      }
      layers[l].values.push_back(std::move(row));
    }
  }
  if (first) {
    s.line = at.line;
    s.layers = v.size();
    shape = s;
  }
  out = std::move(layers);
  return true;
}

void read_end(const place& at, const json& j, end_fields& end) {
  auto field = [&](const char* name, std::optional<double>& out, bool zero_ok) {
    const json* v = find(j, name);
    if (!v || v->is_null()) return;
    if (!finite(*v) || !(v->get<double>() > 0 || (zero_ok && v->get<double>() == 0))) {
      at.add(name, v, zero_ok ? "expected a number >= 0" : "expected a positive number");
      return;
    }
    out = v->get<double>();
  };
  field("hop_s", end.hop_s, false);
  field("frame_s", end.frame_s, false);
  field("average_n", end.average_n, true);
}

void read_frame(const place& at, const json& j, map_shape& shape, run_output& run) {
  frame_line f;
  f.line = at.line;
  bool ok = number(at, j, "t", "", f.t_s, true, "a finite number (the frame centre, s)");
  if (const json* v = find(j, "frame")) {
    if (v->is_number_integer())
      f.frame = v->get<std::int64_t>();
    else {
      at.add("frame", v, "expected a whole number (the hop index)");
      ok = false;
    }
  }
  const json* act = find(j, "active");
  if (!act || !act->is_boolean()) {
    at.add("active", act, expectation(act, "true or false"));
    ok = false;
  } else {
    f.active = act->get<bool>();
  }
  const std::pair<const char*, std::optional<point>*> points[] = {
      {"peak", &f.peak}, {"refined", &f.refined}, {"estimate", &f.estimate}};
  for (const auto& [name, slot] : points) {
    const json* v = find(j, name);
    if (!v || v->is_null()) continue;
    point p;
    if (read_point(at, *v, name, name[0] != 'e', p))
      *slot = p;
    else
      ok = false;
  }
  if (const json* v = find(j, "tracks"); v && !v->is_null()) ok = read_tracks(at, *v, f.tracks) && ok;
  if (const json* v = find(j, "sector_maps"); v && !v->is_null())
    ok = read_sector_maps(at, *v, shape, f.sector_maps) && ok;
  if (ok) run.frames.push_back(std::move(f));
}

// The place of the first bracket beyond max_nesting (0 when there is none), outside strings.
std::size_t too_deep_at(std::string_view text) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max_nesting) return i + 1;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return 0;
}

// Line and column (1-based) of a 0-based byte offset in a text.
std::pair<int, int> line_column(std::string_view text, std::size_t byte) {
  int line = 1, col = 1;
  for (std::size_t i = 0; i < std::min(byte, text.size()); ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return {line, col};
}

// nlohmann's message without its "[json.exception...] parse error at line 1, column 5: " prefix (in a JSON
// Lines file its line is always 1), or without the "[json.exception...] " prefix of other errors.
std::string json_reason(const std::string& what) {
  const std::size_t pe = what.find("parse error");
  if (pe != std::string::npos) {
    const std::size_t k = what.find(": ", pe);
    if (k != std::string::npos) return what.substr(k + 2);
  }
  const std::size_t b = what.find("] ");
  return b == std::string::npos ? what : what.substr(b + 2);
}

std::string read_whole(std::istream& in) {
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool open_file(const std::string& path, std::ifstream& in, const char* what, problem_list& problems) {
  in.open(path, std::ios::binary);
  if (in && !std::filesystem::is_directory(path)) return true;
  problems.add(0, 0, "", "", std::string("cannot open the ") + what + " (missing or unreadable)");
  return false;
}

}  // namespace

void problem_list::add(int line, std::string key_path, const nlohmann::json* value, std::string message) {
  add(line, 0, std::move(key_path), value ? value->dump(-1, ' ', false, json::error_handler_t::replace) : "",
      std::move(message));
}

std::optional<nlohmann::json> parse_json(std::string_view text, int line, const std::string& expected,
                                         problem_list& problems) {
  // Where a problem inside `text` at a byte offset (0-based) is reported.
  auto report = [&](std::size_t byte, const std::string& message) {
    if (line > 0) {
      problems.add(line, static_cast<int>(byte + 1), "", std::string(text), message);
    } else {
      const auto [l, c] = line_column(text, byte);
      problems.add(l, c, "", "", message);
    }
  };
  // nlohmann's parser does not recurse, but dumping and comparing values do: very deep values never get in.
  if (const std::size_t deep = too_deep_at(text)) {
    report(deep - 1, "nested deeper than " + std::to_string(max_nesting) + " arrays or objects; " + expected);
    return std::nullopt;
  }
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    report(e.byte > 0 ? e.byte - 1 : 0, "not valid JSON (" + json_reason(e.what()) + "); " + expected);
  } catch (const json::exception& e) {  // a number too large for a double
    if (line > 0)
      problems.add(line, 0, "", std::string(text),
                   "unusable JSON (" + json_reason(e.what()) + "); expected finite numbers");
    else
      problems.add(0, 0, "", "", "unusable JSON (" + json_reason(e.what()) + "); expected finite numbers");
  }
  return std::nullopt;
}

run_output read_run(std::istream& in, problem_list& problems) {
  run_output run;
  map_shape shape;
  std::string text;
  int line = 0;
  while (std::getline(in, text)) {
    ++line;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    if (text.find_first_not_of(" \t") == std::string::npos) continue;
    const std::optional<json> parsed = parse_json(text, line, "expected one JSON object per line", problems);
    if (!parsed) continue;
    const json& j = *parsed;
    const place at{problems, line};
    if (!j.is_object()) {
      at.add("", &j, "expected a JSON object with a string \"type\"");
      continue;
    }
    const json* type = find(j, "type");
    if (!type || !type->is_string()) {
      at.add("type", type, expectation(type, "a string (frame, stats, end or error)"));
      continue;
    }
    const std::string& kind = type->get_ref<const std::string&>();
    if (kind == "frame") {
      read_frame(at, j, shape, run);
    } else if (kind == "end") {
      read_end(at, j, run.end);
    } else if (kind == "stats") {
      run.stats.push_back({line, j});
    } else if (kind == "error") {
      error_line e{line, ""};
      if (const json* m = find(j, "message"); m && m->is_string()) e.message = m->get<std::string>();
      run.errors.push_back(std::move(e));
    }
  }
  return run;
}

run_output read_run_file(const std::string& path, problem_list& problems) {
  std::ifstream in;
  if (!open_file(path, in, "run output", problems)) return {};
  return read_run(in, problems);
}

truth read_truth(const nlohmann::json& j, problem_list& problems) {
  truth out;
  const place at{problems, 0};
  if (!j.is_object()) {
    at.add("", nullptr, "expected a JSON object with \"sources\" (the truth written by earshot simulate --truth)");
    return out;
  }
  if (const json* d = find(j, "duration"); d && !d->is_null()) {
    double v = 0;
    if (number(at, j, "duration", "", v, true, "a finite number (s)")) out.duration_s = v;
  }
  const json* srcs = find(j, "sources");
  if (!srcs || !srcs->is_array()) {
    at.add("sources", srcs, expectation(srcs, "an array of sources"));
    return out;
  }
  for (std::size_t si = 0; si < srcs->size(); ++si) {
    const json& js = (*srcs)[si];
    const std::string base = index_key("sources", si);
    if (!js.is_object()) {
      at.add(base, &js, "expected an object with positions, changes and active");
      continue;
    }
    truth_source src;
    src.id = static_cast<long long>(si) + 1;
    if (const json* id = find(js, "id")) {
      if (id->is_number_integer())
        src.id = id->get<long long>();
      else
        at.add(base + ".id", id, "expected a whole number");
    }
    const json* pos = find(js, "positions");
    if (!pos || !pos->is_array() || pos->empty()) {
      at.add(base + ".positions", pos, expectation(pos, "a non-empty array of {t, x, y, z}"));
    } else {
      for (std::size_t k = 0; k < pos->size(); ++k) {
        const json& jp = (*pos)[k];
        const std::string pk = index_key(base + ".positions", k);
        if (!jp.is_object()) {
          at.add(pk, &jp, "expected an object {t, x, y, z}");
          continue;
        }
        double t = 0;
        vec3 p;
        const bool ok_t = number(at, jp, "t", pk + ".", t, true, "a finite number (s)");
        if (!xyz(at, jp, pk + ".", p) || !ok_t) continue;
        if (!src.t_s.empty() && t < src.t_s.back()) {
          at.add(pk + ".t", find(jp, "t"), "expected times in increasing order");
          continue;
        }
        src.t_s.push_back(t);
        src.positions_m.push_back(p);
      }
    }
    const json* ch = find(js, "changes");
    if (!ch || !ch->is_array()) {
      at.add(base + ".changes", ch, expectation(ch, "an array of times (s), possibly empty"));
    } else {
      for (std::size_t k = 0; k < ch->size(); ++k) {
        if (finite((*ch)[k]))
          src.changes_s.push_back((*ch)[k].get<double>());
        else
          at.add(index_key(base + ".changes", k), &(*ch)[k], "expected a finite number (s)");
      }
    }
    const json* act = find(js, "active");
    if (!act || !act->is_array()) {
      at.add(base + ".active", act, expectation(act, "an array of [start, end] intervals (s)"));
    } else {
      for (std::size_t k = 0; k < act->size(); ++k) {
        const json& iv = (*act)[k];
        if (!iv.is_array() || iv.size() != 2 || !finite(iv[0]) || !finite(iv[1]) ||
            iv[0].get<double>() > iv[1].get<double>()) {
          at.add(index_key(base + ".active", k), &iv, "expected [start, end] with start <= end (s)");
          continue;
        }
        src.active_s.emplace_back(iv[0].get<double>(), iv[1].get<double>());
      }
    }
    out.sources.push_back(std::move(src));
  }
  if (const json* mics = find(j, "mics")) {
    if (!mics->is_array()) {
      at.add("mics", mics, "expected an array of {x, y, z}");
    } else {
      for (std::size_t k = 0; k < mics->size(); ++k) {
        const json& m = (*mics)[k];
        const std::string mk = index_key("mics", k);
        if (!m.is_object()) {
          at.add(mk, &m, "expected an object {x, y, z}");
          continue;
        }
        vec3 p;
        if (xyz(at, m, mk + ".", p)) out.mics_m.push_back(p);
      }
    }
  }
  return out;
}

truth read_truth_file(const std::string& path, problem_list& problems) {
  std::ifstream in;
  if (!open_file(path, in, "truth file", problems)) return {};
  const std::string text = read_whole(in);
  const std::optional<json> j = parse_json(text, 0, "expected the truth JSON written by earshot simulate", problems);
  if (!j) return {};
  return read_truth(*j, problems);
}

}  // namespace earshot::io
