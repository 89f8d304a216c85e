// SPDX-License-Identifier: MIT
// Scene files (docs/scene.md): the brace-syntax tree checked and turned into a sim::scene, with every problem of
// the file collected into one input_error; the paper's demo scene; source positions over time.
#include <sndfile.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>

#include "earshot/config/tree.hpp"
#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"

namespace earshot::sim {

namespace {

constexpr double max_duration_s = 3600.0;
constexpr double demo_fan_level_db = -46.0;

/// "source_12" with prefix "source_" -> 12; nullopt when the name is not prefix + a positive integer.
std::optional<int> indexed_name(const std::string& name, const std::string& prefix) {
  if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) return std::nullopt;
  int value = 0;
  const char* first = name.data() + prefix.size();
  const char* last = name.data() + name.size();
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (ec != std::errc() || ptr != last || value < 1 || *first == '0') return std::nullopt;
  return value;
}

/// Trailing "_<digits>" of a name, or "_1", for suggestions such as "positon_2" -> "position_2".
std::string index_suffix(const std::string& name) {
  const auto underscore = name.find_last_of('_');
  if (underscore != std::string::npos && underscore + 1 < name.size() &&
      std::all_of(name.begin() + static_cast<std::ptrdiff_t>(underscore) + 1, name.end(),
                  [](char c) { return c >= '0' && c <= '9'; }))
    return name.substr(underscore);
  return "_1";
}

/// A number as a person writes it (0.5, 12, 1e-05).
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string join(const std::vector<std::string>& words) {
  std::string s;
  for (const auto& w : words) s += (s.empty() ? "" : ", ") + w;
  return s;
}

class reader {
 public:
  explicit reader(std::string file) : file_(std::move(file)) {}

  void problem(const config::node& n, const std::string& path, const std::string& message) {
    problems_.push_back({file_, n.line, n.column, path, n.is_block ? std::string() : n.value, message});
  }
  void add(diagnostic d) { problems_.push_back(std::move(d)); }
  const std::vector<diagnostic>& problems() const { return problems_; }
  const std::string& file() const { return file_; }

  /// Checks the children of a block: known keys (key: value), known indexed blocks (prefix_N{...}), duplicates.
  /// Returns the keys by name and the indexed blocks by (prefix, N).
  struct entries {
    std::map<std::string, const config::node*> keys;
    std::map<std::string, std::map<int, const config::node*>> blocks;
    std::map<std::string, const config::node*> plain;  ///< blocks without an index (room{}, diffuse{})
  };
  entries check_block(const config::node& block, const std::string& path, const std::vector<std::string>& keys,
                      const std::vector<std::string>& block_prefixes,
                      const std::vector<std::string>& plain_blocks = {}) {
    entries out;
    for (const auto& child : block.children) {
      const std::string child_path = path.empty() ? child.name : path + "." + child.name;
      if (std::find(plain_blocks.begin(), plain_blocks.end(), child.name) != plain_blocks.end()) {
        if (!child.is_block) {
          problem(child, child_path, "expected a block '" + child.name + "{ ... }', got a value");
          continue;
        }
        const auto [it, fresh] = out.plain.emplace(child.name, &child);
        if (!fresh) problem(child, child_path, "given twice (first at line " + std::to_string(it->second->line) + ")");
        continue;
      }
      if (std::find(keys.begin(), keys.end(), child.name) != keys.end()) {
        if (child.is_block) {
          problem(child, child_path, "expected '" + child.name + ": value', got a block");
          continue;
        }
        const auto [it, fresh] = out.keys.emplace(child.name, &child);
        if (!fresh) problem(child, child_path, "given twice (first at line " + std::to_string(it->second->line) + ")");
        continue;
      }
      bool matched = false;
      for (const auto& prefix : block_prefixes) {
        if (const auto index = indexed_name(child.name, prefix + "_")) {
          matched = true;
          if (!child.is_block) {
            problem(child, child_path, "expected a block '" + child.name + "{ ... }', got a value");
            break;
          }
          const auto [it, fresh] = out.blocks[prefix].emplace(*index, &child);
          if (!fresh)
            problem(child, child_path, "given twice (first at line " + std::to_string(it->second->line) + ")");
          break;
        }
      }
      if (matched) continue;
      std::vector<std::string> candidates = keys;
      candidates.insert(candidates.end(), plain_blocks.begin(), plain_blocks.end());
      for (const auto& prefix : block_prefixes) candidates.push_back(prefix + index_suffix(child.name));
      std::string message = child.is_block ? "unknown block" : "unknown key";
      if (const auto near = config::nearest(child.name, candidates)) {
        message += "; did you mean '" + *near + "'?";
      } else {
        std::vector<std::string> expected = keys;
        for (const auto& prefix : block_prefixes) expected.push_back(prefix + "_N{...}");
        message += "; expected one of: " + join(expected);
      }
      problem(child, child_path, message);
    }
    return out;
  }

  /// A finite number; reports what was expected otherwise.
  std::optional<double> number(const config::node& n, const std::string& path, const std::string& expected) {
    double v = 0.0;
    const char* first = n.value.data();
    const char* last = first + n.value.size();
    if (!n.value.empty() && *first == '+') ++first;
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (n.value.empty() || ec != std::errc() || ptr != last || !std::isfinite(v)) {
      problem(n, path, "not a number; expected " + expected);
      return std::nullopt;
    }
    return v;
  }

  /// A number that must pass `ok`; `expected` says what is allowed.
  template <class Pred>
  std::optional<double> number(const config::node& n, const std::string& path, const std::string& expected, Pred ok) {
    const auto v = number(n, path, expected);
    if (v && !ok(*v)) {
      problem(n, path, "out of range; expected " + expected);
      return std::nullopt;
    }
    return v;
  }

 private:
  std::string file_;
  std::vector<diagnostic> problems_;
};

const config::node* key(const reader::entries& e, const std::string& name) {
  const auto it = e.keys.find(name);
  return it == e.keys.end() ? nullptr : it->second;
}

template <class Enum>
std::optional<Enum> enum_value(reader& rd, const config::node& n, const std::string& path,
                               const std::vector<std::pair<std::string, Enum>>& choices) {
  std::vector<std::string> names;
  for (const auto& [name, value] : choices) {
    if (n.value == name) return value;
    names.push_back(name);
  }
  std::string message = "unknown value; expected one of: " + join(names);
  if (const auto near = config::nearest(n.value, names)) message += " (did you mean '" + *near + "'?)";
  rd.problem(n, path, message);
  return std::nullopt;
}

struct parsed_position {
  waypoint point;
  bool t_given = false;  ///< t: present
  bool has_t = false;    ///< t: present and valid
  const config::node* t_node = nullptr;
};

parsed_position read_position(reader& rd, const config::node& block, const std::string& path) {
  parsed_position out;
  const auto e = rd.check_block(block, path, {"x", "y", "z", "azimuth", "elevation", "distance", "t"}, {});
  const bool cartesian = key(e, "x") || key(e, "y") || key(e, "z");
  const bool spherical = key(e, "azimuth") || key(e, "elevation") || key(e, "distance");
  auto missing = [&](const std::string& name, const std::string& what) {
    rd.add({rd.file(), block.line, block.column, path + "." + name, "", "missing; expected " + what});
  };
  auto coordinate = [&](const std::string& name, const std::string& what) -> std::optional<double> {
    const auto* n = key(e, name);
    if (!n) return std::nullopt;
    return rd.number(*n, path + "." + name, what);
  };
  if (const auto* t = key(e, "t")) {
    out.t_given = true;
    out.t_node = t;
    if (const auto v = rd.number(*t, path + ".t", "a time in s, >= 0", [](double x) { return x >= 0.0; })) {
      out.point.t_s = *v;
      out.has_t = true;
    }
  }
  if (cartesian && spherical) {
    rd.problem(block, path, "give either x, y, z or azimuth, elevation, distance, not both");
  } else if (cartesian) {
    const auto x = coordinate("x", "a coordinate in m (array frame, x forward)");
    const auto y = coordinate("y", "a coordinate in m (array frame, y left)");
    const auto z = coordinate("z", "a coordinate in m (array frame, z up)");
    if (!key(e, "x")) missing("x", "a coordinate in m (array frame, x forward)");
    if (!key(e, "y")) missing("y", "a coordinate in m (array frame, y left)");
    if (!key(e, "z")) missing("z", "a coordinate in m (array frame, z up)");
    if (x && y && z) out.point.position_m = {*x, *y, *z};
  } else if (spherical) {
    const auto az = coordinate("azimuth", "an angle in degrees (0 forward, 90 left)");
    std::optional<double> el = 0.0;
    if (key(e, "elevation"))
      el = rd.number(*key(e, "elevation"), path + ".elevation", "an angle in degrees in [-90, 90]",
                     [](double v) { return v >= -90.0 && v <= 90.0; });
    std::optional<double> dist;
    if (const auto* d = key(e, "distance"))
      dist = rd.number(*d, path + ".distance", "a distance in m, > 0", [](double v) { return v > 0.0; });
    if (!key(e, "azimuth")) missing("azimuth", "an angle in degrees (0 forward, 90 left)");
    if (!key(e, "distance")) missing("distance", "a distance in m, > 0");
    if (az && el && dist) out.point.position_m = from_spherical_deg(*az, *el, *dist);
  } else {
    rd.problem(block, path, "no position; expected x, y, z (m) or azimuth, elevation (degrees), distance (m)");
  }
  return out;
}

void read_source(reader& rd, const config::node& block, const std::string& path, int id, const std::string& base_dir,
                 double duration_s, scene& sc) {
  const auto e = rd.check_block(
      block, path, {"signal", "tone_hz", "file", "level_db", "motion", "hop_s", "start_s", "stop_s", "role", "decay_s", "text",
                        "voice", "words_per_minute"},
      {"position"});
  source_spec src;
  src.id = id;
  src.line = block.line;
  src.column = block.column;
  auto sub = [&](const std::string& name) { return path + "." + name; };
  if (const auto* n = key(e, "signal")) {
    src.line = n->line;
    src.column = n->column;
    if (const auto v = enum_value<signal_kind>(rd, *n, sub("signal"),
                                               {{"white", signal_kind::white},
                                                {"pink", signal_kind::pink},
                                                {"tone", signal_kind::tone},
                                                {"speech", signal_kind::speech},
                                                {"file", signal_kind::file},
                                                {"fan", signal_kind::fan},
                                                {"slam", signal_kind::slam},
                                                {"tts", signal_kind::tts}}))
      src.signal = *v;
  }
  if (const auto* n = key(e, "decay_s"))
    if (const auto v = rd.number(*n, sub("decay_s"), "a decay time in s (60 dB), in [0.005, 1]",
                                 [](double x) { return x >= 0.005 && x <= 1.0; }))
      src.decay_s = *v;
  if (const auto* n = key(e, "voice")) {
    const bool ok = !n->value.empty() && std::all_of(n->value.begin(), n->value.end(), [](char c) {
      return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' ||
             c == '+' || c == '/';
    });
    if (ok)
      src.voice = n->value;
    else
      rd.problem(*n, sub("voice"), "not a voice name; expected an espeak-ng voice such as en, en-us or en-gb+f3");
  }
  if (const auto* n = key(e, "words_per_minute"))
    if (const auto v = rd.number(*n, sub("words_per_minute"), "a speaking rate in words per minute, in [80, 450]",
                                 [](double x) { return x >= 80.0 && x <= 450.0; }))
      src.words_per_minute = *v;
  if (const auto* n = key(e, "text")) {
    src.text = n->value;
    if (src.signal == signal_kind::tts) {
      src.line = n->line;
      src.column = n->column;
      if (std::all_of(n->value.begin(), n->value.end(), [](char c) { return c == ' ' || c == '\t'; }))
        rd.problem(*n, sub("text"), "empty; expected the words to speak, e.g. text: \"Good morning.\"");
    }
  } else if (src.signal == signal_kind::tts) {
    rd.problem(block, sub("text"), "missing; signal: tts needs text: \"words to speak\" (espeak-ng)");
  }
  if (const auto* n = key(e, "role"))
    if (const auto v = enum_value<bool>(rd, *n, sub("role"), {{"talker", false}, {"noise", true}})) src.noise = *v;
  if (const auto* n = key(e, "tone_hz"))
    if (const auto v = rd.number(*n, sub("tone_hz"), "a frequency in Hz, > 0", [](double x) { return x > 0.0; }))
      src.tone_hz = *v;
  if (const auto* n = key(e, "level_db"))
    if (const auto v = rd.number(*n, sub("level_db"), "a level in dB (0 = unit RMS at 1 m), in [-200, 100]",
                                 [](double x) { return x >= -200.0 && x <= 100.0; }))
      src.level_db = *v;
  if (const auto* n = key(e, "motion")) {
    if (const auto v = enum_value<motion_kind>(
            rd, *n, sub("motion"),
            {{"fixed", motion_kind::fixed}, {"hop", motion_kind::hop}, {"path", motion_kind::path}}))
      src.motion = *v;
  }
  if (const auto* n = key(e, "hop_s"))
    if (const auto v = rd.number(*n, sub("hop_s"), "seconds per position, >= 0.01", [](double x) { return x >= 0.01; }))
      src.hop_s = *v;
  const config::node* start_node = key(e, "start_s");
  if (start_node)
    if (const auto v = rd.number(*start_node, sub("start_s"), "a time in s, >= 0", [](double x) { return x >= 0.0; }))
      src.start_s = *v;
  if (start_node && src.start_s >= duration_s)
    rd.problem(*start_node, sub("start_s"),
               "at or after the end of the scene; expected a time before duration (" + num(duration_s) + " s)");
  if (const auto* n = key(e, "stop_s")) {
    if (const auto v =
            rd.number(*n, sub("stop_s"), "a time in s, > start_s", [&](double x) { return x > src.start_s; }))
      src.stop_s = *v;
  }

  if (src.signal == signal_kind::file) {
    const auto* n = key(e, "file");
    if (!n) {
      rd.problem(block, sub("file"), "missing; signal: file needs file: \"path.wav\" (WAV or FLAC)");
    } else {
      std::filesystem::path p(n->value);
      if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
      src.file = p.string();
      SF_INFO info{};
      SNDFILE* f = sf_open(src.file.c_str(), SFM_READ, &info);
      if (f == nullptr) {
        rd.problem(*n, sub("file"),
                   std::string("cannot open ") + src.file + ": " + sf_strerror(nullptr) +
                       "; expected a readable WAV or FLAC file");
      } else {
        if (info.frames < 1) rd.problem(*n, sub("file"), src.file + " holds no samples");
        sf_close(f);
      }
    }
  } else if (const auto* n = key(e, "file")) {
    src.file = n->value;  // unused unless signal: file
  }

  // Positions, in index order; numbering must be 1..N.
  std::vector<parsed_position> positions;
  const auto pos_it = e.blocks.find("position");
  if (pos_it == e.blocks.end() || pos_it->second.empty()) {
    rd.problem(block, sub("position_1"), "missing; a source needs at least one position_N{ x: y: z: } block");
  } else {
    int expected_index = 1;
    for (const auto& [index, node] : pos_it->second) {
      if (index != expected_index) {
        rd.problem(*node, sub(node->name),
                   "numbered out of sequence; expected position_" + std::to_string(expected_index) +
                       " (positions are numbered 1, 2, 3, ...)");
      }
      expected_index = index + 1;
      positions.push_back(read_position(rd, *node, sub(node->name)));
    }
  }
  if (src.motion == motion_kind::fixed && positions.size() > 1) {
    const config::node* motion_node = key(e, "motion");
    rd.problem(motion_node ? *motion_node : block, sub("motion"),
               "motion: fixed takes one position, got " + std::to_string(positions.size()) +
                   "; expected motion: hop or motion: path for several");
  }
  if (src.motion == motion_kind::path && pos_it != e.blocks.end()) {
    // Every waypoint needs t, and t must increase (compared between waypoints whose t was read).
    std::optional<double> previous_t;
    std::string previous_name;
    std::size_t i = 0;
    for (const auto& [index, node] : pos_it->second) {
      const auto& p = positions[i++];
      const std::string t_path = sub(node->name) + ".t";
      if (!p.t_given) {
        rd.problem(*node, t_path, "missing; motion: path needs t: (s) in every position");
        continue;
      }
      if (!p.has_t) continue;  // already reported
      if (previous_t && p.point.t_s <= *previous_t)
        rd.problem(
            *p.t_node, t_path,
            "waypoint times must increase; expected more than " + num(*previous_t) + " (t of " + previous_name + ")");
      previous_t = p.point.t_s;
      previous_name = node->name;
    }
  }
  for (const auto& p : positions) src.positions.push_back(p.point);
  sc.sources.push_back(std::move(src));
}

void read_room(reader& rd, const config::node& block, room_spec& room) {
  const std::string path = "scene.room";
  const auto e = rd.check_block(block, path,
                                {"size_x", "size_y", "size_z", "rt60", "rt60_formula", "absorption", "max_order",
                                 "tail_db", "highpass_hz", "array_x", "array_y", "array_z", "array_yaw_deg", "motion_block_s"},
                                {});
  room.enabled = true;
  auto get = [&](const char* name, double& out, const std::string& expected, auto ok) {
    if (const auto* n = key(e, name))
      if (const auto v = rd.number(*n, path + "." + name, expected, ok)) out = *v;
  };
  auto positive = [](double x) { return x > 0.0; };
  auto any = [](double) { return true; };
  get("size_x", room.size_m.x, "a length in m, > 0", positive);
  get("size_y", room.size_m.y, "a length in m, > 0", positive);
  get("size_z", room.size_m.z, "a length in m, > 0", positive);
  get("rt60", room.rt60_s, "a reverberation time in s, in (0, 10]", [](double x) { return x > 0.0 && x <= 10.0; });
  if (const auto* n = key(e, "rt60_formula"))
    if (const auto v = enum_value<room_spec::formula>(rd, *n, path + ".rt60_formula",
                                                      {{"image", room_spec::formula::image},
                                                       {"eyring", room_spec::formula::eyring},
                                                       {"sabine", room_spec::formula::sabine}}))
      room.rt60_formula = *v;
  get("absorption", room.absorption, "an energy absorption coefficient in (0, 1]",
      [](double x) { return x > 0.0 && x <= 1.0; });
  if (key(e, "absorption") && key(e, "rt60"))
    rd.problem(*key(e, "absorption"), path + ".absorption", "give either rt60 or absorption, not both");
  double order = -1.0;
  get("max_order", order, "a whole number >= 0, or -1 for no cap",
      [](double x) { return x >= -1.0 && x == std::floor(x) && x <= 1000.0; });
  room.max_order = static_cast<int>(order);
  get("highpass_hz", room.highpass_hz, "a frequency in Hz in [0, 1000] (0: off)",
      [](double x) { return x >= 0.0 && x <= 1000.0; });
  get("tail_db", room.tail_db, "a level in dB in [10, 120]", [](double x) { return x >= 10.0 && x <= 120.0; });
  room.array_position_m = {room.size_m.x * 0.4, room.size_m.y * 0.4, std::min(1.2, room.size_m.z / 2.0)};
  get("array_x", room.array_position_m.x, "a coordinate in m (room, from the corner)", any);
  get("array_y", room.array_position_m.y, "a coordinate in m (room, from the corner)", any);
  get("array_z", room.array_position_m.z, "a coordinate in m (room, from the floor)", any);
  get("array_yaw_deg", room.array_yaw_deg, "an angle in degrees", any);
  get("motion_block_s", room.motion_block_s, "a time in s in [0.005, 1]", [](double x) { return x >= 0.005 && x <= 1.0; });
}

void read_diffuse(reader& rd, const config::node& block, diffuse_spec& d) {
  const std::string path = "scene.diffuse";
  const auto e = rd.check_block(block, path, {"snr_db", "signal", "directions"}, {});
  d.snr_db = 20.0;
  if (const auto* n = key(e, "snr_db")) {
    if (n->value == "inf" || n->value == "off" || n->value == "none")
      d.snr_db = std::numeric_limits<double>::infinity();
    else if (const auto v = rd.number(*n, path + ".snr_db", "an SNR in dB, or off"))
      d.snr_db = *v;
  }
  if (const auto* n = key(e, "signal"))
    if (const auto v = enum_value<signal_kind>(
            rd, *n, path + ".signal",
            {{"white", signal_kind::white}, {"pink", signal_kind::pink}, {"fan", signal_kind::fan}}))
      d.signal = *v;
  if (const auto* n = key(e, "directions"))
    if (const auto v = rd.number(*n, path + ".directions", "a whole number in [1, 4096]",
                                 [](double x) { return x >= 1.0 && x <= 4096.0 && x == std::floor(x); }))
      d.num_directions = static_cast<int>(*v);
}

}  // namespace

const char* to_string(signal_kind k) noexcept {
  switch (k) {
    case signal_kind::white:
      return "white";
    case signal_kind::pink:
      return "pink";
    case signal_kind::tone:
      return "tone";
    case signal_kind::speech:
      return "speech";
    case signal_kind::file:
      return "file";
    case signal_kind::fan:
      return "fan";
    case signal_kind::slam:
      return "slam";
    case signal_kind::tts:
      return "tts";
  }
  return "?";
}

const char* to_string(motion_kind k) noexcept {
  switch (k) {
    case motion_kind::fixed:
      return "fixed";
    case motion_kind::hop:
      return "hop";
    case motion_kind::path:
      return "path";
  }
  return "?";
}

scene scene_from_tree(const config::node& root, const std::string& file_name) {
  reader r(file_name);
  scene sc;
  sc.source_file = file_name;
  const config::node* scene_block = nullptr;
  for (const auto& child : root.children) {
    if (child.name == "scene" && child.is_block) {
      if (scene_block)
        r.problem(child, "scene", "given twice (first at line " + std::to_string(scene_block->line) + ")");
      else
        scene_block = &child;
    } else if (child.name == "scene") {
      r.problem(child, "scene", "expected a block 'scene{ ... }', got a value");
    } else {
      std::string message = child.is_block ? "unknown block" : "unknown key";
      if (config::nearest(child.name, {"scene"}))
        message += "; did you mean 'scene'?";
      else
        message += "; a scene file holds one block scene{ ... }";
      r.problem(child, child.name, message);
    }
  }
  if (!scene_block) {
    r.add({file_name, 0, 0, "scene", "", "missing; a scene file holds one block scene{ ... }"});
    throw input_error(r.problems());
  }
  const auto e = r.check_block(*scene_block, "scene", {"duration", "seed", "snr_db"}, {"source"}, {"room", "diffuse"});
  if (const auto it = e.plain.find("room"); it != e.plain.end()) read_room(r, *it->second, sc.room);
  if (const auto it = e.plain.find("diffuse"); it != e.plain.end()) read_diffuse(r, *it->second, sc.diffuse);
  if (const auto* n = key(e, "duration"))
    if (const auto v = r.number(*n, "scene.duration", "a duration in s, > 0 and <= 3600",
                                [](double x) { return x > 0.0 && x <= max_duration_s; }))
      sc.duration_s = *v;
  if (const auto* n = key(e, "seed")) {
    std::uint64_t v = 0;
    const char* first = n->value.data();
    const char* last = first + n->value.size();
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (n->value.empty() || ec != std::errc() || ptr != last)
      r.problem(*n, "scene.seed", "not a seed; expected a whole number >= 0");
    else
      sc.seed = v;
  }
  if (const auto* n = key(e, "snr_db")) {
    if (n->value == "inf" || n->value == "off" || n->value == "none")
      sc.snr_db = std::numeric_limits<double>::infinity();
    else if (const auto v = r.number(*n, "scene.snr_db", "an SNR in dB, or inf / off for no sensor noise"))
      sc.snr_db = *v;
  }
  const std::string base_dir =
      file_name.empty() ? std::string() : std::filesystem::path(file_name).parent_path().string();
  if (const auto it = e.blocks.find("source"); it != e.blocks.end()) {
    for (const auto& [index, node] : it->second)
      read_source(r, *node, "scene." + node->name, index, base_dir, sc.duration_s, sc);
  }
  if (!r.problems().empty()) {
    std::vector<diagnostic> problems = r.problems();
    std::stable_sort(problems.begin(), problems.end(), [](const diagnostic& a, const diagnostic& b) {
      return a.line != b.line ? a.line < b.line : a.column < b.column;
    });
    throw input_error(std::move(problems));
  }
  return sc;
}

scene load_scene(const std::string& path) { return scene_from_tree(config::parse_file(path), path); }

vec3 position_at(const source_spec& src, double t_s) {
  if (src.positions.empty()) return {};
  const auto& p = src.positions;
  switch (src.motion) {
    case motion_kind::fixed:
      return p.front().position_m;
    case motion_kind::hop: {
      if (t_s < src.start_s || src.hop_s <= 0.0) return p.front().position_m;
      const auto k = static_cast<std::size_t>(std::floor((t_s - src.start_s) / src.hop_s));
      return p[k % p.size()].position_m;
    }
    case motion_kind::path: {
      if (t_s <= p.front().t_s) return p.front().position_m;
      if (t_s >= p.back().t_s) return p.back().position_m;
      const auto it = std::upper_bound(p.begin(), p.end(), t_s, [](double t, const waypoint& w) { return t < w.t_s; });
      const auto& b = *it;
      const auto& a = *(it - 1);
      const double u = (t_s - a.t_s) / (b.t_s - a.t_s);
      return a.position_m + u * (b.position_m - a.position_m);
    }
  }
  return p.front().position_m;
}

scene demo_scene() {
  // The paper's third experiment (section 4): a transistor radio playing speech, moved every 2.5 s to one of 13
  // marked positions around the robot head, on a pole at varied heights, in a cluttered office. The exact marks are
  // not published; these spread over all azimuths, horizontal ranges 0.5-2.9 m (distances 0.5-3 m) and heights
  // -0.4 to +0.6 m, in an order that walks around the robot with jumps across it. The office (issue 6): a 7 x 6 x
  // 3 m room with RT60 0.5 s, the robot's head at 1.2 m near the middle, and a PC fan under a desk.
  struct mark {
    double azimuth_deg, range_m, height_m;
  };
  constexpr mark marks[] = {
      {0, 1.0, 0.0},    {35, 1.5, 0.2},    {70, 0.8, -0.3},  {100, 2.0, 0.4}, {135, 1.2, 0.0},
      {170, 2.5, 0.6},  {-160, 1.0, -0.4}, {-125, 2.9, 0.3}, {-95, 0.6, 0.1}, {-60, 1.8, -0.2},
      {-30, 0.5, 0.25}, {-5, 2.2, -0.1},   {20, 2.8, 0.5},
  };
  scene sc;
  sc.source_file = "<demo>";
  sc.duration_s = 13 * 2.5;
  sc.seed = 20090513;
  sc.snr_db = 25.0;
  sc.room.enabled = true;
  sc.room.size_m = {7.0, 6.0, 3.0};
  sc.room.rt60_s = 0.5;
  sc.room.array_position_m = {3.6, 3.1, 1.2};
  sc.room.array_yaw_deg = 15.0;
  source_spec src;
  src.id = 1;
  src.signal = signal_kind::speech;
  src.level_db = -26.0;  // keeps peaks below full scale at 0.5 m, so that the rendering fits a FLAC/PCM file
  src.motion = motion_kind::hop;
  src.hop_s = 2.5;
  for (const auto& m : marks) {
    const double a = deg_to_rad(m.azimuth_deg);
    src.positions.push_back({0.0, {m.range_m * std::cos(a), m.range_m * std::sin(a), m.height_m}});
  }
  sc.sources.push_back(std::move(src));
  source_spec fan;
  fan.id = 2;
  fan.signal = signal_kind::fan;
  fan.noise = true;
  fan.level_db = demo_fan_level_db;
  fan.positions.push_back({0.0, from_spherical_deg(-70.0, -25.0, 2.0)});
  sc.sources.push_back(std::move(fan));
  return sc;
}

}  // namespace earshot::sim
