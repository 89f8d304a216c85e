// SPDX-License-Identifier: MIT
// Scene files (docs/scene.md): the brace-syntax tree checked and turned into a sim::scene, with every problem of
// the file collected into one input_error; the paper's demo scene; source positions over time.
#include <sndfile.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <optional>

#include "earshot/config/schema.hpp"
#include "earshot/config/tree.hpp"
#include "earshot/core/diagnostics.hpp"
#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"

namespace earshot::sim {

namespace {

constexpr double max_duration_s = 3600.0;
constexpr double demo_fan_level_db = -46.0;

/// A number as a person writes it (0.5, 12, 1e-05).
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

using config::checked_block;
using config::entry_kind;

/// A block of keys and, optionally, numbered blocks PREFIX_N{ ... } and plain blocks.
checked_block check(config::checker& ck, const config::node& block, const std::string& path,
                    std::vector<std::string> keys, std::vector<std::string> numbered_blocks = {},
                    std::vector<std::string> plain_blocks = {}) {
  config::block_rule rule{std::move(keys), std::move(plain_blocks), {}};
  for (auto& prefix : numbered_blocks) rule.numbered.push_back({std::move(prefix), entry_kind::block, 1});
  return ck.check(block, path, rule);
}

/// The numbered blocks of the first family of `e`, by N.
const std::map<int, const config::node*>& numbered(const checked_block& e) { return e.numbered.front(); }

/// An SNR key that also takes inf, off or none (no such noise); true when absent or valid.
bool snr_value(config::checker& ck, const checked_block& e, const std::string& name, double& out,
               const std::string& expected) {
  const auto* n = e.get(name);
  if (n == nullptr) return !e.present(name);
  if (n->value == "inf" || n->value == "off" || n->value == "none") {
    out = std::numeric_limits<double>::infinity();
    return true;
  }
  const auto v = ck.number_value(*n, e.child_path(name), expected);
  if (v) out = *v;
  return v.has_value();
}

struct parsed_position {
  waypoint point;
  bool t_given = false;  ///< t: present
  bool has_t = false;    ///< t: present and valid
  const config::node* t_node = nullptr;
};

parsed_position read_position(config::checker& ck, const config::node& block, const std::string& path) {
  parsed_position out;
  const auto e = check(ck, block, path, {"x", "y", "z", "azimuth", "elevation", "distance", "t"});
  const bool cartesian = e.get("x") || e.get("y") || e.get("z");
  const bool spherical = e.get("azimuth") || e.get("elevation") || e.get("distance");
  // A coordinate: required, a number passing ok; nullopt when missing or invalid (reported).
  auto coordinate = [&](const std::string& name, const std::string& what,
                        const std::function<bool(double)>& ok = config::any_number()) -> std::optional<double> {
    const auto* n = e.get(name);
    if (n == nullptr) {
      ck.missing(e, name, what);
      return std::nullopt;
    }
    return ck.number_value(*n, e.child_path(name), what, ok);
  };
  if (const auto* t = e.get("t")) {
    out.t_given = true;
    out.t_node = t;
    if (const auto v = ck.number_value(*t, path + ".t", "a time in s, >= 0", config::at_least(0.0))) {
      out.point.t_s = *v;
      out.has_t = true;
    }
  }
  if (cartesian && spherical) {
    ck.entry_error(block, path, "give either x, y, z or azimuth, elevation, distance, not both");
  } else if (cartesian) {
    const auto x = coordinate("x", "a coordinate in m (array frame, x forward)");
    const auto y = coordinate("y", "a coordinate in m (array frame, y left)");
    const auto z = coordinate("z", "a coordinate in m (array frame, z up)");
    if (x && y && z) out.point.position_m = {*x, *y, *z};
  } else if (spherical) {
    const auto az = coordinate("azimuth", "an angle in degrees (0 forward, 90 left)");
    std::optional<double> el = 0.0;
    if (const auto* n = e.get("elevation"))
      el = ck.number_value(*n, path + ".elevation", "an angle in degrees in [-90, 90]", config::in_range(-90.0, 90.0));
    const auto dist = coordinate("distance", "a distance in m, > 0", config::positive());
    if (az && el && dist) out.point.position_m = from_spherical_deg(*az, *el, *dist);
  } else {
    ck.entry_error(block, path, "no position; expected x, y, z (m) or azimuth, elevation (degrees), distance (m)");
  }
  return out;
}

void read_source(config::checker& ck, const config::node& block, const std::string& path, int id,
                 const std::string& base_dir, double duration_s, scene& sc) {
  const auto e = check(ck, block, path,
                       {"signal", "tone_hz", "file", "level_db", "motion", "hop_s", "start_s", "stop_s", "role",
                        "decay_s", "text", "voice", "words_per_minute"},
                       {"position_"});
  source_spec src;
  src.id = id;
  src.line = block.line;
  src.column = block.column;
  auto sub = [&](const std::string& name) { return path + "." + name; };
  if (const auto* n = e.get("signal")) {
    src.line = n->line;
    src.column = n->column;
  }
  ck.word<signal_kind>(e, "signal",
                       {{"white", signal_kind::white},
                        {"pink", signal_kind::pink},
                        {"tone", signal_kind::tone},
                        {"speech", signal_kind::speech},
                        {"file", signal_kind::file},
                        {"fan", signal_kind::fan},
                        {"slam", signal_kind::slam},
                        {"tts", signal_kind::tts}},
                       src.signal);
  ck.number(e, "decay_s", src.decay_s, config::in_range(0.005, 1.0), "a decay time in s (60 dB), in [0.005, 1]");
  if (const auto* n = e.get("voice")) {
    const bool ok = !n->value.empty() && std::all_of(n->value.begin(), n->value.end(), [](char c) {
      return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' ||
             c == '+' || c == '/';
    });
    if (ok)
      src.voice = n->value;
    else
      ck.value_error(*n, sub("voice"), "not a voice name; expected an espeak-ng voice such as en, en-us or en-gb+f3");
  }
  ck.number(e, "words_per_minute", src.words_per_minute, config::in_range(80.0, 450.0),
            "a speaking rate in words per minute, in [80, 450]");
  if (const auto* n = e.get("text")) {
    src.text = n->value;
    if (src.signal == signal_kind::tts) {
      src.line = n->line;
      src.column = n->column;
      if (std::all_of(n->value.begin(), n->value.end(), [](char c) { return c == ' ' || c == '\t'; }))
        ck.value_error(*n, sub("text"), "empty; expected the words to speak, e.g. text: \"Good morning.\"");
    }
  } else if (src.signal == signal_kind::tts && !e.present("text")) {
    ck.missing_entry(e, "text", "missing; signal: tts needs text: \"words to speak\" (espeak-ng)");
  }
  ck.word<bool>(e, "role", {{"talker", false}, {"noise", true}}, src.noise);
  ck.number(e, "tone_hz", src.tone_hz, config::positive(), "a frequency in Hz, > 0");
  ck.number(e, "level_db", src.level_db, config::in_range(-200.0, 100.0),
            "a level in dB (0 = unit RMS at 1 m), in [-200, 100]");
  ck.word<motion_kind>(
      e, "motion", {{"fixed", motion_kind::fixed}, {"hop", motion_kind::hop}, {"path", motion_kind::path}}, src.motion);
  ck.number(e, "hop_s", src.hop_s, config::at_least(0.01), "seconds per position, >= 0.01");
  const config::node* start_node = e.get("start_s");
  if (ck.number(e, "start_s", src.start_s, config::at_least(0.0), "a time in s, >= 0") && start_node &&
      src.start_s >= duration_s)
    ck.value_error(*start_node, sub("start_s"),
                   "at or after the end of the scene; expected a time before duration (" + num(duration_s) + " s)");
  ck.number(
      e, "stop_s", src.stop_s, [&](double x) { return x > src.start_s; }, "a time in s, > start_s");

  if (src.signal == signal_kind::file) {
    const auto* n = e.get("file");
    if (!n) {
      if (!e.present("file"))
        ck.missing_entry(e, "file", "missing; signal: file needs file: \"path.wav\" (WAV or FLAC)");
    } else {
      std::filesystem::path p(n->value);
      if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
      src.file = p.string();
      SF_INFO info{};
      SNDFILE* f = sf_open(src.file.c_str(), SFM_READ, &info);
      if (f == nullptr) {
        ck.value_error(*n, sub("file"),
                       std::string("cannot open ") + src.file + ": " + sf_strerror(nullptr) +
                           "; expected a readable WAV or FLAC file");
      } else {
        if (info.frames < 1) ck.value_error(*n, sub("file"), src.file + " holds no samples");
        sf_close(f);
      }
    }
  } else if (const auto* n = e.get("file")) {
    src.file = n->value;  // unused unless signal: file
  }

  // Positions, in index order; numbering must be 1..N.
  std::vector<parsed_position> positions;
  const auto& position_blocks = numbered(e);
  if (position_blocks.empty()) {
    ck.missing_entry(e, "position_1",
                     "missing required block 'position_1{ ... }' in " + path +
                         ": a source needs at least one position_N{ x: y: z: } block");
  } else {
    int expected_index = 1;
    for (const auto& [index, node] : position_blocks) {
      if (index != expected_index) {
        ck.entry_error(*node, sub(node->name),
                       "numbered out of sequence; expected position_" + std::to_string(expected_index) +
                           " (positions are numbered 1, 2, 3, ...)");
      }
      expected_index = index + 1;
      positions.push_back(read_position(ck, *node, sub(node->name)));
    }
  }
  if (src.motion == motion_kind::fixed && positions.size() > 1) {
    const std::string message = "motion: fixed takes one position, got " + std::to_string(positions.size()) +
                                "; expected motion: hop or motion: path for several";
    if (const config::node* motion_node = e.get("motion"))
      ck.value_error(*motion_node, sub("motion"), message);
    else
      ck.entry_error(block, sub("motion"), message);
  }
  if (src.motion == motion_kind::path) {
    // Every waypoint needs t, and t must increase (compared between waypoints whose t was read).
    std::optional<double> previous_t;
    std::string previous_name;
    std::size_t i = 0;
    for (const auto& [index, node] : position_blocks) {
      const auto& p = positions[i++];
      const std::string t_path = sub(node->name) + ".t";
      if (!p.t_given) {
        ck.entry_error(*node, t_path, "missing; motion: path needs t: (s) in every position");
        continue;
      }
      if (!p.has_t) continue;  // already reported
      if (previous_t && p.point.t_s <= *previous_t)
        ck.value_error(
            *p.t_node, t_path,
            "waypoint times must increase; expected more than " + num(*previous_t) + " (t of " + previous_name + ")");
      previous_t = p.point.t_s;
      previous_name = node->name;
    }
  }
  for (const auto& p : positions) src.positions.push_back(p.point);
  sc.sources.push_back(std::move(src));
}

/// Reads room{}; returns the room.array_* entry that was given, if any (not allowed with array_N blocks).
const config::node* read_room(config::checker& ck, const config::node& block, room_spec& room) {
  const auto e = check(ck, block, "scene.room",
                       {"size_x", "size_y", "size_z", "rt60", "rt60_formula", "absorption", "max_order", "tail_db",
                        "highpass_hz", "array_x", "array_y", "array_z", "array_yaw_deg", "motion_block_s"});
  room.enabled = true;
  const auto positive = config::positive();
  const auto any = config::any_number();
  ck.number(e, "size_x", room.size_m.x, positive, "a length in m, > 0");
  ck.number(e, "size_y", room.size_m.y, positive, "a length in m, > 0");
  ck.number(e, "size_z", room.size_m.z, positive, "a length in m, > 0");
  ck.number(
      e, "rt60", room.rt60_s, [](double x) { return x > 0.0 && x <= 10.0; }, "a reverberation time in s, in (0, 10]");
  ck.word<room_spec::formula>(e, "rt60_formula",
                              {{"image", room_spec::formula::image},
                               {"eyring", room_spec::formula::eyring},
                               {"sabine", room_spec::formula::sabine}},
                              room.rt60_formula);
  ck.number(
      e, "absorption", room.absorption, [](double x) { return x > 0.0 && x <= 1.0; },
      "an energy absorption coefficient in (0, 1]");
  if (e.get("absorption") && e.get("rt60"))
    ck.entry_error(*e.get("absorption"), e.child_path("absorption"), "give either rt60 or absorption, not both");
  ck.integer(e, "max_order", room.max_order, config::in_range(-1, 1000), "a whole number >= 0, or -1 for no cap");
  ck.number(e, "highpass_hz", room.highpass_hz, config::in_range(0.0, 1000.0),
            "a frequency in Hz in [0, 1000] (0: off)");
  ck.number(e, "tail_db", room.tail_db, config::in_range(10.0, 120.0), "a level in dB in [10, 120]");
  room.array_position_m = {room.size_m.x * 0.4, room.size_m.y * 0.4, std::min(1.2, room.size_m.z / 2.0)};
  ck.number(e, "array_x", room.array_position_m.x, any, "a coordinate in m (room, from the corner)");
  ck.number(e, "array_y", room.array_position_m.y, any, "a coordinate in m (room, from the corner)");
  ck.number(e, "array_z", room.array_position_m.z, any, "a coordinate in m (room, from the floor)");
  ck.number(e, "array_yaw_deg", room.array_yaw_deg, any, "an angle in degrees");
  ck.number(e, "motion_block_s", room.motion_block_s, config::in_range(0.005, 1.0), "a time in s in [0.005, 1]");
  for (const char* k : {"array_x", "array_y", "array_z", "array_yaw_deg"})
    if (const auto* n = e.get(k)) return n;
  return nullptr;
}

bool is_name(const std::string& v) {
  return !v.empty() && std::all_of(v.begin(), v.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  });
}

/// array_N{ name posx posy posz yaw pitch roll config }: one array of a several-array scene.
void read_array(config::checker& ck, const config::node& block, const std::string& path, int id,
                const std::string& base_dir, scene& sc) {
  const auto e = check(ck, block, path, {"name", "posx", "posy", "posz", "yaw", "pitch", "roll", "config"});
  array_placement a;
  a.id = id;
  a.name = "array_" + std::to_string(id);
  if (const auto* n = e.get("name")) {
    if (is_name(n->value))
      a.name = n->value;
    else
      ck.value_error(*n, path + ".name", "not a name; expected letters, digits, _ and - (the config's array.name)");
    for (const auto& other : sc.arrays)
      if (other.name == a.name)
        ck.value_error(*n, path + ".name",
                       "the name of array_" + std::to_string(other.id) + " too; expected a name of its own");
  }
  const std::string metres = "a coordinate in m (world frame)", degrees = "an angle in degrees, within +-360";
  const auto any = config::any_number();
  ck.number(e, "posx", a.position_m.x, any, metres);
  ck.number(e, "posy", a.position_m.y, any, metres);
  ck.number(e, "posz", a.position_m.z, any, metres);
  ck.number(e, "yaw", a.yaw_deg, config::in_range(-360.0, 360.0), degrees);
  ck.number(e, "pitch", a.pitch_deg, config::in_range(-360.0, 360.0), degrees);
  ck.number(e, "roll", a.roll_deg, config::in_range(-360.0, 360.0), degrees);
  if (const auto* n = e.get("config")) {
    std::filesystem::path p(n->value);
    if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
    a.config = p.string();
    if (!std::filesystem::is_regular_file(p))
      ck.value_error(*n, path + ".config", "no such file " + a.config + "; expected a config file (docs/config.md)");
  }
  sc.arrays.push_back(std::move(a));
}

void read_diffuse(config::checker& ck, const config::node& block, diffuse_spec& d) {
  const auto e = check(ck, block, "scene.diffuse", {"snr_db", "signal", "directions"});
  d.snr_db = 20.0;
  snr_value(ck, e, "snr_db", d.snr_db, "an SNR in dB, or off");
  ck.word<signal_kind>(
      e, "signal", {{"white", signal_kind::white}, {"pink", signal_kind::pink}, {"fan", signal_kind::fan}}, d.signal);
  ck.integer(e, "directions", d.num_directions, config::in_range(1, 4096), "a whole number in [1, 4096]");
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
  diagnostics problems(file_name);
  config::checker ck(problems);
  scene sc;
  sc.source_file = file_name;
  const auto top = ck.check(root, "", {{}, {"scene"}, {}});
  const config::node* scene_block = top.get("scene");
  if (!scene_block) {
    if (!top.present("scene"))
      ck.missing_entry(top, "scene",
                       "missing required block 'scene{ ... }': a scene file holds one block scene{ ... }");
    throw input_error(problems.take());  // `scene` missing or written as a key: reported either way
  }
  const auto e =
      check(ck, *scene_block, "scene", {"duration", "seed", "snr_db"}, {"source_", "array_"}, {"room", "diffuse"});
  const config::node* room_array_key = nullptr;
  if (const auto* n = e.get("room")) room_array_key = read_room(ck, *n, sc.room);
  if (const auto* n = e.get("diffuse")) read_diffuse(ck, *n, sc.diffuse);
  ck.number(
      e, "duration", sc.duration_s, [](double x) { return x > 0.0 && x <= max_duration_s; },
      "a duration in s, > 0 and <= 3600");
  if (const auto* n = e.get("seed")) {
    std::uint64_t v = 0;
    const char* first = n->value.data();
    const char* last = first + n->value.size();
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (n->value.empty() || ec != std::errc() || ptr != last)
      ck.value_error(*n, "scene.seed", "not an integer; expected a seed, a whole number >= 0");
    else
      sc.seed = v;
  }
  snr_value(ck, e, "snr_db", sc.snr_db, "an SNR in dB, or inf / off for no sensor noise");
  const std::string base_dir =
      file_name.empty() ? std::string() : std::filesystem::path(file_name).parent_path().string();
  for (const auto& [index, node] : numbered(e))
    read_source(ck, *node, "scene." + node->name, index, base_dir, sc.duration_s, sc);
  int expected_array = 1;
  for (const auto& [index, node] : e.numbered[1]) {
    if (index != expected_array)
      ck.entry_error(*node, "scene." + node->name,
                     "numbered out of sequence; expected array_" + std::to_string(expected_array) +
                         " (arrays are numbered 1, 2, 3, ...)");
    expected_array = index + 1;
    read_array(ck, *node, "scene." + node->name, index, base_dir, sc);
  }
  if (!sc.arrays.empty() && room_array_key != nullptr)
    ck.entry_error(*room_array_key, "scene.room." + room_array_key->name,
                   "with array_N blocks each array's place is its array_N{ posx posy posz yaw }; expected no "
                   "room.array_x/y/z/yaw_deg");
  problems.throw_if_any();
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
