// SPDX-License-Identifier: MIT
#include "earshot/io/plot.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "earshot/core/error.hpp"
#include "earshot/core/geometry.hpp"
#include "earshot/io/json_lines.hpp"

namespace earshot::plot {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

constexpr std::size_t max_listed_problems = 20;

// Collects the problems of one file; at most max_listed_problems are kept, the rest counted.
class problems {
 public:
  explicit problems(std::string file) : file_(std::move(file)) {}
  void add(int line, int column, std::string key, const json* value, std::string message) {
    if (list_.size() >= max_listed_problems) {
      ++more_;
      return;
    }
    std::string v;
    if (value) {
      v = value->dump(-1, ' ', false, json::error_handler_t::replace);
      if (v.size() > 60) v = v.substr(0, 57) + "...";
    }
    list_.push_back(diagnostic{file_, line, column, std::move(key), std::move(v), std::move(message)});
  }
  // The value as written (a line's text), not JSON-quoted.
  void add_text(int line, int column, std::string text, std::string message) {
    if (text.size() > 40) text = text.substr(0, 37) + "...";
    if (list_.size() >= max_listed_problems) {
      ++more_;
      return;
    }
    list_.push_back(diagnostic{file_, line, column, "", std::move(text), std::move(message)});
  }
  bool empty() const { return list_.empty(); }
  void throw_if_any() {
    if (list_.empty()) return;
    if (more_ > 0)
      list_.push_back(diagnostic{file_, 0, 0, "", "", "and " + std::to_string(more_) + " more problems"});
    throw input_error(std::move(list_));
  }

 private:
  std::string file_;
  std::vector<diagnostic> list_;
  std::size_t more_ = 0;
};

bool finite_number(const json& v) { return v.is_number() && std::isfinite(v.get<double>()); }

// obj[key] as a finite number; records a problem and returns false otherwise.
bool number_at(const json& obj, const char* key, const std::string& path, int line, problems& p, double& out,
               bool required = true) {
  const auto it = obj.find(key);
  if (it == obj.end()) {
    if (required) p.add(line, 0, path + key, nullptr, "missing; expected a finite number");
    return false;
  }
  if (!finite_number(*it)) {
    p.add(line, 0, path + key, &*it, "expected a finite number");
    return false;
  }
  out = it->get<double>();
  return true;
}

struct point {
  double x = 0, y = 0, z = 0, azimuth = 0, elevation = 0, distance = 0;
};

// A position object {x, y, z[, azimuth, elevation, distance]}; the angles are computed when absent.
bool point_at(const json& obj, const std::string& path, int line, problems& p, point& out) {
  bool ok = number_at(obj, "x", path, line, p, out.x);
  ok = number_at(obj, "y", path, line, p, out.y) && ok;
  ok = number_at(obj, "z", path, line, p, out.z) && ok;
  if (!ok) return false;
  const vec3 v{out.x, out.y, out.z};
  out.azimuth = azimuth_deg(v);
  out.elevation = elevation_deg(v);
  out.distance = norm(v);
  // Written values win (they are the run's own); each must be a number when present.
  if (obj.contains("azimuth")) ok = number_at(obj, "azimuth", path, line, p, out.azimuth) && ok;
  if (obj.contains("elevation")) ok = number_at(obj, "elevation", path, line, p, out.elevation) && ok;
  if (obj.contains("distance")) ok = number_at(obj, "distance", path, line, p, out.distance) && ok;
  return ok;
}

double r4(double v) { return round_to(v, 1e-4); }
double r2(double v) { return round_to(v, 1e-2); }

struct series {
  json t = json::array(), x = json::array(), y = json::array(), z = json::array(), azimuth = json::array(),
       elevation = json::array(), distance = json::array();
  void push(double time, const point& q) {
    t.push_back(r4(time));
    x.push_back(r4(q.x));
    y.push_back(r4(q.y));
    z.push_back(r4(q.z));
    azimuth.push_back(r2(q.azimuth));
    elevation.push_back(r2(q.elevation));
    distance.push_back(r4(q.distance));
  }
  json to_json() const {
    return {{"t", t}, {"x", x}, {"y", y}, {"z", z}, {"azimuth", azimuth}, {"elevation", elevation},
            {"distance", distance}};
  }
};

// Line and column (1-based) of a byte offset in a text.
std::pair<int, int> line_column(const std::string& text, std::size_t byte) {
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

// nlohmann's parse message without its "[json.exception...] parse error at line 1, column 5: " prefix.
std::string parse_message(const json::parse_error& e) {
  std::string m = e.what();
  const std::size_t k = m.find(": ", m.find("parse error"));
  return k == std::string::npos ? m : m.substr(k + 2);
}

std::string read_whole(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in || fs::is_directory(path))
    throw input_error(diagnostic{path, 0, 0, "", "", std::string("cannot open the ") + what + " (missing or unreadable)"});
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void load_run(const std::string& path, json& out) {
  const std::string text = read_whole(path, "run output");
  problems p(path);
  series est;
  json energy = json::array(), est_frame = json::array();
  std::map<std::int64_t, series> tracks;
  json maps_t = json::array();
  std::vector<json> maps_q8;  // per layer: [frame][sector]
  json heights = json::array();
  std::size_t num_sectors = 0, num_fields = 0;
  int maps_first_line = 0;
  std::int64_t frames = 0;
  double hop_s = 0;
  std::istringstream in(text);
  std::string raw;
  int line = 0;
  while (std::getline(in, raw)) {
    ++line;
    if (raw.find_first_not_of(" \t\r") == std::string::npos) continue;
    json j;
    try {
      j = json::parse(raw);
    } catch (const json::parse_error& e) {
      p.add_text(line, static_cast<int>(e.byte), raw,
                 "not valid JSON (" + parse_message(e) + "); expected one JSON object per line");
      continue;
    } catch (const json::exception& e) {  // a number too large for a double
      std::string m = e.what();
      m = m.substr(m.find(']') == std::string::npos ? 0 : m.find(']') + 2);
      p.add_text(line, 0, raw, "unusable JSON (" + m + "); expected finite numbers");
      continue;
    }
    if (!j.is_object()) {
      p.add(line, 0, "", &j, "expected a JSON object with a \"type\"");
      continue;
    }
    const auto type = j.find("type");
    if (type == j.end() || !type->is_string()) {
      p.add(line, 0, "type", type == j.end() ? nullptr : &*type, type == j.end() ? "missing; expected a string"
                                                                                  : "expected a string");
      continue;
    }
    if (*type == "end") {
      if (const auto h = j.find("hop_s"); h != j.end() && finite_number(*h)) hop_s = h->get<double>();
      continue;
    }
    if (*type != "frame") continue;
    ++frames;
    double t = 0;
    if (!number_at(j, "t", "", line, p, t)) continue;
    std::int64_t frame_index = frames - 1;
    if (const auto f = j.find("frame"); f != j.end()) {
      if (!f->is_number_integer()) p.add(line, 0, "frame", &*f, "expected a whole number (the hop index)");
      else frame_index = f->get<std::int64_t>();
    }
    // estimate: null (skipped) or a position
    if (const auto e = j.find("estimate"); e != j.end() && !e->is_null()) {
      point q;
      if (!e->is_object()) {
        p.add(line, 0, "estimate", &*e, "expected an object with x, y, z, or null");
      } else if (point_at(*e, "estimate.", line, p, q)) {
        double en = 0;
        bool have_energy = false;
        if (const auto pk = j.find("peak"); pk != j.end() && !pk->is_null()) {
          if (!pk->is_object()) p.add(line, 0, "peak", &*pk, "expected an object or null");
          else have_energy = number_at(*pk, "energy", "peak.", line, p, en, false);
          if (pk->is_object() && pk->contains("energy") && !have_energy) continue;
        }
        est.push(t, q);
        energy.push_back(have_energy ? json(round_to(en, 1e-4)) : json(nullptr));
        est_frame.push_back(frame_index);
      }
    }
    // tracks: [{id, x, y, z, ...}]
    if (const auto tr = j.find("tracks"); tr != j.end() && !tr->is_null()) {
      if (!tr->is_array()) {
        p.add(line, 0, "tracks", &*tr, "expected an array of tracks");
      } else {
        for (std::size_t k = 0; k < tr->size(); ++k) {
          const json& a = (*tr)[k];
          const std::string kp = "tracks[" + std::to_string(k) + "].";
          if (!a.is_object()) {
            p.add(line, 0, kp.substr(0, kp.size() - 1), &a, "expected an object with id, x, y, z");
            continue;
          }
          const auto id = a.find("id");
          if (id == a.end() || !id->is_number_integer()) {
            p.add(line, 0, kp + "id", id == a.end() ? nullptr : &*id, "expected a whole number");
            continue;
          }
          point q;
          if (point_at(a, kp, line, p, q)) tracks[id->get<std::int64_t>()].push(t, q);
        }
      }
    }
    // sector_maps: [{height, values: [[per field] per sector]}], the same shape on every line
    if (const auto sm = j.find("sector_maps"); sm != j.end() && !sm->is_null()) {
      if (!sm->is_array() || sm->empty()) {
        p.add(line, 0, "sector_maps", &*sm, "expected a non-empty array of height layers");
        continue;
      }
      const bool first = maps_first_line == 0;
      if (!first && sm->size() != maps_q8.size()) {
        p.add(line, 0, "sector_maps", nullptr,
              "has " + std::to_string(sm->size()) + " layers; expected " + std::to_string(maps_q8.size()) +
                  " as on line " + std::to_string(maps_first_line));
        continue;
      }
      std::vector<json> row(sm->size());
      bool ok = true;
      for (std::size_t l = 0; l < sm->size() && ok; ++l) {
        const json& layer = (*sm)[l];
        const std::string lp = "sector_maps[" + std::to_string(l) + "].";
        double h = 0;
        if (!layer.is_object()) {
          p.add(line, 0, lp.substr(0, lp.size() - 1), &layer, "expected an object {height, values}");
          ok = false;
          break;
        }
        if (!number_at(layer, "height", lp, line, p, h)) {
          ok = false;
          break;
        }
        const auto vals = layer.find("values");
        if (vals == layer.end() || !vals->is_array() || vals->empty()) {
          p.add(line, 0, lp + "values", vals == layer.end() ? nullptr : &*vals,
                "expected an array of sectors, each an array of distance-field values");
          ok = false;
          break;
        }
        if (first && l == 0) num_sectors = vals->size();
        if (vals->size() != num_sectors) {
          p.add(line, 0, lp + "values", nullptr,
                "has " + std::to_string(vals->size()) + " sectors; expected " + std::to_string(num_sectors) +
                    (first ? " as in layer 0" : " as on line " + std::to_string(maps_first_line)));
          ok = false;
          break;
        }
        row[l] = json::array();
        for (std::size_t s = 0; s < vals->size() && ok; ++s) {
          const json& cells = (*vals)[s];
          const std::string sp = lp + "values[" + std::to_string(s) + "]";
          if (!cells.is_array() || cells.empty()) {
            p.add(line, 0, sp, &cells, "expected an array of distance-field values");
            ok = false;
            break;
          }
          if (first && l == 0 && s == 0) num_fields = cells.size();
          if (cells.size() != num_fields) {
            p.add(line, 0, sp, nullptr,
                  "has " + std::to_string(cells.size()) + " distance fields; expected " + std::to_string(num_fields));
            ok = false;
            break;
          }
          double mx = 0;
          for (std::size_t f = 0; f < cells.size(); ++f) {
            if (!finite_number(cells[f]) || cells[f].get<double>() < -1e-6 || cells[f].get<double>() > 1 + 1e-6) {
              p.add(line, 0, sp + "[" + std::to_string(f) + "]", &cells[f], "expected a number in [0, 1]");
              ok = false;
              break;
            }
            mx = std::max(mx, cells[f].get<double>());
          }
          row[l].push_back(static_cast<int>(std::lround(std::clamp(mx, 0.0, 1.0) * 255.0)));
        }
        if (ok && first) heights.push_back(round_to(h, 1e-4));
      }
      if (!ok) continue;
      if (first) {
        maps_first_line = line;
        maps_q8.assign(row.size(), json::array());
      }
      maps_t.push_back(r4(t));
      for (std::size_t l = 0; l < row.size(); ++l) maps_q8[l].push_back(std::move(row[l]));
    }
  }
  if (frames == 0 && p.empty())
    p.add(0, 0, "", nullptr, "holds no frame lines; expected the JSON Lines output of earshot run");
  p.throw_if_any();
  json e = est.to_json();
  e["energy"] = std::move(energy);
  e["frame"] = std::move(est_frame);
  json tr = json::array();
  for (const auto& [id, s] : tracks) {
    json o = s.to_json();
    o["id"] = id;
    tr.push_back(std::move(o));
  }
  out["run"] = path;
  out["frames"] = frames;
  out["hop_s"] = hop_s;
  out["estimate"] = std::move(e);
  out["tracks"] = std::move(tr);
  if (maps_first_line == 0) {
    out["sector_maps"] = nullptr;
  } else {
    json q = json::array();
    for (auto& l : maps_q8) q.push_back(std::move(l));
    out["sector_maps"] = {{"heights", heights},     {"num_sectors", num_sectors}, {"num_fields", num_fields},
                          {"t", std::move(maps_t)}, {"q8", std::move(q)}};
  }
}

json load_truth(const std::string& path) {
  const std::string text = read_whole(path, "truth file");
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    const auto [l, c] = line_column(text, e.byte > 0 ? e.byte - 1 : 0);
    throw input_error(diagnostic{path, l, c, "", "", "not valid JSON (" + parse_message(e) +
                                                         "); expected the truth JSON written by earshot simulate"});
  }
  problems p(path);
  json sources = json::array();
  const auto src = j.is_object() ? j.find("sources") : j.end();
  if (!j.is_object()) {
    p.add(0, 0, "", nullptr, "expected a JSON object (the truth written by earshot simulate --truth)");
  } else if (src == j.end() || !src->is_array()) {
    p.add(0, 0, "sources", src == j.end() ? nullptr : &*src, src == j.end() ? "missing; expected an array of sources"
                                                                              : "expected an array of sources");
  } else {
    for (std::size_t i = 0; i < src->size(); ++i) {
      const json& s = (*src)[i];
      const std::string sp = "sources[" + std::to_string(i) + "]";
      if (!s.is_object()) {
        p.add(0, 0, sp, &s, "expected an object with positions");
        continue;
      }
      std::int64_t id = static_cast<std::int64_t>(i) + 1;
      if (const auto it = s.find("id"); it != s.end()) {
        if (!it->is_number_integer()) p.add(0, 0, sp + ".id", &*it, "expected a whole number");
        else id = it->get<std::int64_t>();
      }
      const auto pos = s.find("positions");
      if (pos == s.end() || !pos->is_array() || pos->empty()) {
        p.add(0, 0, sp + ".positions", pos == s.end() ? nullptr : &*pos,
              "expected a non-empty array of {t, x, y, z}");
        continue;
      }
      series ser;
      for (std::size_t k = 0; k < pos->size(); ++k) {
        const json& q = (*pos)[k];
        const std::string qp = sp + ".positions[" + std::to_string(k) + "].";
        if (!q.is_object()) {
          p.add(0, 0, qp.substr(0, qp.size() - 1), &q, "expected an object {t, x, y, z}");
          continue;
        }
        double t = 0;
        point pt;
        const bool ok_t = number_at(q, "t", qp, 0, p, t);
        const bool ok_p = number_at(q, "x", qp, 0, p, pt.x) & number_at(q, "y", qp, 0, p, pt.y) &
                          number_at(q, "z", qp, 0, p, pt.z);
        if (!ok_t || !ok_p) continue;
        const vec3 v{pt.x, pt.y, pt.z};
        pt.azimuth = azimuth_deg(v);
        pt.elevation = elevation_deg(v);
        pt.distance = norm(v);
        ser.push(t, pt);
      }
      json changes = json::array(), active = json::array();
      if (const auto c = s.find("changes"); c != s.end()) {
        if (!c->is_array()) p.add(0, 0, sp + ".changes", &*c, "expected an array of times (s)");
        else
          for (std::size_t k = 0; k < c->size(); ++k) {
            if (!finite_number((*c)[k])) p.add(0, 0, sp + ".changes[" + std::to_string(k) + "]", &(*c)[k], "expected a finite number");
            else changes.push_back((*c)[k].get<double>());
          }
      }
      if (const auto a = s.find("active"); a != s.end()) {
        if (!a->is_array()) p.add(0, 0, sp + ".active", &*a, "expected an array of [start, end] intervals");
        else
          for (std::size_t k = 0; k < a->size(); ++k) {
            const json& iv = (*a)[k];
            if (!iv.is_array() || iv.size() != 2 || !finite_number(iv[0]) || !finite_number(iv[1]))
              p.add(0, 0, sp + ".active[" + std::to_string(k) + "]", &iv, "expected [start, end] in seconds");
            else active.push_back({iv[0].get<double>(), iv[1].get<double>()});
          }
      }
      json o = ser.to_json();
      o["id"] = id;
      o["changes"] = std::move(changes);
      o["active"] = std::move(active);
      sources.push_back(std::move(o));
    }
  }
  json mics = json::array();
  if (j.is_object())
    if (const auto m = j.find("mics"); m != j.end()) {
      if (!m->is_array()) {
        p.add(0, 0, "mics", &*m, "expected an array of {x, y, z}");
      } else {
        for (std::size_t k = 0; k < m->size(); ++k) {
          const std::string mp = "mics[" + std::to_string(k) + "].";
          point q;
          if (!(*m)[k].is_object()) p.add(0, 0, mp.substr(0, mp.size() - 1), &(*m)[k], "expected an object {x, y, z}");
          else if (number_at((*m)[k], "x", mp, 0, p, q.x) & number_at((*m)[k], "y", mp, 0, p, q.y) &
                   number_at((*m)[k], "z", mp, 0, p, q.z))
            mics.push_back({r4(q.x), r4(q.y), r4(q.z)});
        }
      }
    }
  p.throw_if_any();
  return {{"sources", std::move(sources)}, {"mics", std::move(mics)}};
}

void replace_all(std::string& s, std::string_view from, std::string_view to) {
  for (std::size_t k = s.find(from); k != std::string::npos; k = s.find(from, k + to.size())) s.replace(k, from.size(), to);
}

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string file_url(const std::string& path) {
  const std::string abs = fs::absolute(path).lexically_normal().string();
  std::string u = "file://";
  static const char hex[] = "0123456789ABCDEF";
  for (unsigned char c : abs) {
    if (std::isalnum(c) || c == '/' || c == '-' || c == '_' || c == '.' || c == '~') {
      u += static_cast<char>(c);
    } else {
      u += '%';
      u += hex[c >> 4];
      u += hex[c & 15];
    }
  }
  return u;
}

std::vector<std::uint8_t> base64_decode(std::string_view s) {
  auto val = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::vector<std::uint8_t> out;
  out.reserve(s.size() * 3 / 4);
  std::uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    const int v = val(c);
    if (v < 0) continue;  // padding and line breaks
    acc = (acc << 6) | static_cast<std::uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<std::uint8_t>((acc >> bits) & 0xFF));
    }
  }
  return out;
}

bool executable(const std::string& p) { return !p.empty() && ::access(p.c_str(), X_OK) == 0 && !fs::is_directory(p); }

}  // namespace

nlohmann::json load_report_data(const std::string& jsonl_path, const std::string& truth_path) {
  json out = json::object();
  // The run's and the truth's problems are reported together.
  std::vector<diagnostic> all;
  try {
    load_run(jsonl_path, out);
  } catch (const input_error& e) {
    all = e.problems();
  }
  out["truth_file"] = truth_path.empty() ? json(nullptr) : json(truth_path);
  out["truth"] = nullptr;
  if (!truth_path.empty()) {
    try {
      out["truth"] = load_truth(truth_path);
    } catch (const input_error& e) {
      all.insert(all.end(), e.problems().begin(), e.problems().end());
    }
  }
  if (!all.empty()) throw input_error(std::move(all));
  return out;
}

std::string report_html(const nlohmann::json& data, std::string_view page_template, std::string_view script) {
  std::string d = data.dump(-1, ' ', false, json::error_handler_t::replace);
  // "<" only occurs inside JSON strings, where \u003c means the same: the data cannot close its script element.
  replace_all(d, "<", "\\u003c");
  std::string title = "earshot plot: " + data.value("run", std::string("run"));
  std::string page(page_template);
  replace_all(page, "{{EARSHOT_PLOT_TITLE}}", html_escape(title));
  // The script and the data go in last, so their text is never searched for placeholders.
  const std::string data_mark = "{{EARSHOT_PLOT_DATA}}", script_mark = "{{EARSHOT_PLOT_SCRIPT}}";
  const std::size_t kd = page.find(data_mark);
  if (kd != std::string::npos) page.replace(kd, data_mark.size(), d);
  const std::size_t ks = page.find(script_mark, kd == std::string::npos ? 0 : kd + d.size());
  if (ks != std::string::npos) page.replace(ks, script_mark.size(), script);
  return page;
}

std::string find_chromium() {
  if (const char* env = std::getenv("EARSHOT_CHROMIUM"); env && *env) return executable(env) ? env : "";
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  for (const char* name : {"chromium", "chromium-browser"}) {
    std::size_t start = 0;
    while (start <= dirs.size()) {
      const std::size_t end = std::min(dirs.find(':', start), dirs.size());
      const std::string dir = dirs.substr(start, end - start);
      const std::string cand = (dir.empty() ? "." : dir) + "/" + name;
      if (executable(cand)) return cand;
      start = end + 1;
    }
  }
  return "";
}

std::vector<std::string> write_pngs(const std::string& html_path, const std::string& dir, double timeout_s) {
  const std::string chromium = find_chromium();
  if (chromium.empty())
    throw runtime_failure(
        "cannot write PNG files: no headless Chromium found (looked for $EARSHOT_CHROMIUM, then chromium and "
        "chromium-browser on PATH); install Debian's chromium (apt-get install chromium, or scripts/setup.sh full)");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw runtime_failure("cannot create the PNG directory " + dir + ": " + ec.message());
  char tmpl[] = "/tmp/earshot-plot-XXXXXX";
  if (!::mkdtemp(tmpl)) throw runtime_failure(std::string("cannot create a temporary directory: ") + std::strerror(errno));
  const std::string profile = tmpl;
  const std::string err_path = profile + "/chromium.stderr";
  // Flags from docs/viewer.md: a fresh profile, no sandbox (root in containers), software rendering.
  std::vector<std::string> args = {chromium,
                                   "--headless=new",
                                   "--no-sandbox",
                                   "--disable-dev-shm-usage",
                                   "--enable-unsafe-swiftshader",
                                   "--use-angle=swiftshader",
                                   "--no-first-run",
                                   "--disable-extensions",
                                   "--user-data-dir=" + profile + "/profile",
                                   "--dump-dom",
                                   file_url(html_path) + "#png"};
  int out_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) {
    fs::remove_all(profile, ec);
    throw runtime_failure(std::string("cannot create a pipe: ") + std::strerror(errno));
  }
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    fs::remove_all(profile, ec);
    throw runtime_failure(std::string("cannot start chromium: ") + std::strerror(errno));
  }
  if (pid == 0) {
    ::dup2(out_pipe[1], STDOUT_FILENO);
    const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (err >= 0) ::dup2(err, STDERR_FILENO);
    const int nul = ::open("/dev/null", O_RDONLY);
    if (nul >= 0) ::dup2(nul, STDIN_FILENO);
    ::setpgid(0, 0);  // its own process group, so the whole browser can be stopped on a timeout
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    _exit(127);
  }
  ::close(out_pipe[1]);
  std::string dom;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  bool timed_out = false;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd pfd{out_pipe[0], POLLIN, 0};
    const int r = ::poll(&pfd, 1, static_cast<int>(std::min<long long>(left.count(), 1000)));
    if (r < 0 && errno != EINTR) break;
    if (r <= 0) continue;
    char buf[65536];
    const ssize_t n = ::read(out_pipe[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    dom.append(buf, static_cast<std::size_t>(n));
  }
  ::close(out_pipe[0]);
  if (timed_out) ::kill(-pid, SIGKILL);
  int status = 0;
  // After stdout closed the browser exits within moments; stop it if it lingers.
  for (int i = 0; i < 100; ++i) {
    if (::waitpid(pid, &status, WNOHANG) == pid) break;
    if (i == 99) {
      ::kill(-pid, SIGKILL);
      ::waitpid(pid, &status, 0);
    }
    ::usleep(50000);
  }
  std::string err_text;
  {
    std::ifstream e(err_path);
    std::ostringstream ss;
    ss << e.rdbuf();
    err_text = ss.str();
    if (err_text.size() > 800) err_text = "..." + err_text.substr(err_text.size() - 800);
  }
  fs::remove_all(profile, ec);
  if (timed_out)
    throw runtime_failure("chromium (" + chromium + ") did not render " + html_path + " within " +
                          std::to_string(static_cast<int>(timeout_s)) + " s");
  std::vector<std::string> written;
  const std::string mark = "EARSHOT_PNG ";
  bool done = dom.find("EARSHOT_PNG_DONE") != std::string::npos;
  for (std::size_t k = dom.find(mark); k != std::string::npos; k = dom.find(mark, k + mark.size())) {
    const std::size_t name_start = k + mark.size();
    const std::size_t sp = dom.find(' ', name_start);
    if (sp == std::string::npos) break;
    const std::string name = dom.substr(name_start, sp - name_start);
    bool safe = !name.empty();
    for (char c : name)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) safe = false;
    const std::string prefix = "data:image/png;base64,";
    if (!safe || dom.compare(sp + 1, prefix.size(), prefix) != 0) continue;
    const std::size_t b = sp + 1 + prefix.size();
    const std::size_t e = dom.find_first_not_of(
        "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/=", b);
    const std::vector<std::uint8_t> png = base64_decode(std::string_view(dom).substr(b, (e == std::string::npos ? dom.size() : e) - b));
    const std::string file = (fs::path(dir) / (name + ".png")).string();
    std::ofstream f(file, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
    f.close();
    if (!f) throw runtime_failure("cannot write " + file);
    written.push_back(file);
  }
  if (!done || written.empty()) {
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    throw runtime_failure("chromium (" + chromium + ") rendered no figures from " + html_path + " (exit status " +
                          std::to_string(code) + ")" + (err_text.empty() ? "" : "; its stderr ends: " + err_text));
  }
  return written;
}

}  // namespace earshot::plot
