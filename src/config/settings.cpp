// SPDX-License-Identifier: MIT
#include "earshot/config/settings.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <climits>
#include <cmath>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "earshot/config/schema.hpp"
#include "earshot/core/diagnostics.hpp"
#include "earshot/core/fold.hpp"

namespace earshot {

std::vector<vec3> settings::mics_array_frame() const {
  if (!origin_is_centroid || mic_positions_m.empty()) return mic_positions_m;
  vec3 centre;
  for (const auto& p : mic_positions_m) centre = centre + p;
  centre = (1.0 / static_cast<double>(mic_positions_m.size())) * centre;
  std::vector<vec3> out;
  out.reserve(mic_positions_m.size());
  for (const auto& p : mic_positions_m) out.push_back(p - centre);
  return out;
}

namespace {

using config::any_number;
using config::in_range;
using config::node;
using config::positive;

constexpr double coincident_limit_m = 1e-3;  // two microphones closer than this are one microphone
constexpr double duplicate_limit_m = 1e-9;   // radii or heights closer than this are the same value

// Shortest text that reads back as exactly the same double.
std::string format_number(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// v rounded to 4 decimals, for messages (not for values that are read back).
std::string format_rounded(double v) { return format_number(std::round(v * 1e4) / 1e4); }

// Every settings block below the top level holds keys and numbered families only.
config::checked_block scan(config::checker& ck, const node& block, const std::string& path,
                           std::vector<std::string> keys, std::vector<config::numbered_rule> numbered) {
  return ck.check(block, path, {std::move(keys), {}, std::move(numbered)});
}

// Integer value of a key without reporting anything, for choosing "did you mean" candidates.
int quiet_count(const node& block, const std::string& key, int fallback) {
  if (const node* n = block.find(key); n != nullptr && !n->is_block)
    if (const auto v = config::parse_number(n->value); v && *v >= 1 && *v <= 64 && std::floor(*v) == *v)
      return static_cast<int>(*v);
  return fallback;
}

// One value read from a numbered block PREFIX_N{ KEY: value }.
struct numbered_value {
  double value = 0.0;
  const node* key = nullptr;
  std::string path;
};

// Numbered blocks PREFIX_N{ KEY: value }, N = 1..count (radii and heights). Reports missing, extra and malformed
// blocks.
struct numbered_values {
  std::map<int, numbered_value> values;  ///< by index
  bool complete = false;                 ///< count valid and every block 1..count read without error
};

template <class Pred>
numbered_values read_numbered(config::checker& ck, const config::checked_block& s, std::size_t fam,
                              const std::string& prefix, const std::string& key, bool count_ok, int count,
                              const std::string& count_key, Pred ok, const std::string& expected) {
  numbered_values out;
  bool all_ok = true;
  for (const auto& [idx, b] : s.numbered[fam]) {
    const std::string bpath = s.child_path(b->name);
    if (count_ok && idx > count) {
      ck.entry_error(*b, bpath,
                     "'" + b->name + "' is beyond " + count_key + " (" + std::to_string(count) + "): the blocks are " +
                         prefix + "1 ... " + prefix + std::to_string(count));
      continue;
    }
    const config::checked_block inner = scan(ck, *b, bpath, {key}, {});
    if (!inner.present(key)) {
      ck.missing(inner, key, expected);
      all_ok = false;
      continue;
    }
    double v = 0.0;
    if (inner.get(key) == nullptr || !ck.number(inner, key, v, ok, expected)) {
      all_ok = false;
      continue;
    }
    out.values[idx] = {v, inner.get(key), inner.child_path(key)};
  }
  if (count_ok) {
    for (int i = 1; i <= count; ++i) {
      const std::string name = prefix + std::to_string(i);
      if (s.numbered[fam].count(i) != 0) continue;
      all_ok = false;
      if (!s.present(name))
        ck.missing_entry(s, name,
                         "missing block '" + name + "{ " + key + ": ... }': " + count_key + " is " +
                             std::to_string(count) + ", so " + prefix + "1 ... " + prefix + std::to_string(count) +
                             " are needed");
    }
  }
  out.complete = count_ok && all_ok;
  return out;
}

// Reports a value equal to one of a lower index.
bool check_distinct(config::checker& ck, const numbered_values& nv, const std::string& prefix,
                    const std::string& what) {
  bool distinct = true;
  for (auto a = nv.values.begin(); a != nv.values.end(); ++a) {
    for (auto b = nv.values.begin(); b != a; ++b) {
      if (std::fabs(a->second.value - b->second.value) <= duplicate_limit_m) {
        ck.value_error(*a->second.key, a->second.path,
                       "duplicate " + what + ": " + prefix + std::to_string(b->first) + " has the same value; each " +
                           what + " must be different");
        distinct = false;
        break;
      }
    }
  }
  return distinct;
}

std::vector<double> values_in_order(const numbered_values& nv) {
  std::vector<double> out;
  for (const auto& [idx, v] : nv.values) out.push_back(v.value);
  return out;
}

const config::block_rule top_rule{{},
                                  {"jack", "refinement_count", "array", "frames", "grid", "propagation", "filter",
                                   "beamformer", "activity", "average", "sector_map", "jack_ports", "tracker"},
                                  {}};

int grid_points(std::size_t num_radii, int depth) {
  return static_cast<int>(num_radii) * (10 * (1 << (2 * depth)) + 2);
}

}  // namespace

settings settings_from_tree(const node& root, const std::string& file_name) {
  diagnostics problems(file_name);
  config::checker ck(problems);
  settings st;
  st.source_file = file_name;

  const config::checked_block top = ck.check(root, "", top_rule);
  // An absent block reads as an empty one, so every key takes its default.
  node empty_block;
  empty_block.is_block = true;
  auto open = [&](const std::string& name, std::vector<std::string> keys, std::vector<config::numbered_rule> numbered,
                  std::vector<std::string> blocks = {}) -> config::checked_block {
    const config::block_rule rule{std::move(keys), std::move(blocks), std::move(numbered)};
    if (const node* b = top.get(name)) return ck.check(*b, name, rule);
    return ck.absent(name, rule);
  };

  // --- jack{} (paper) ---
  bool channels_ok = false, rate_ok = true, frame_ok = true;
  bool mics_ok = false;
  if (!top.present("jack")) {
    ck.missing_entry(top, "jack",
                     "missing required block 'jack{ ... }': it holds max_number_of_channel, sample_rate and the "
                     "micro_N microphone blocks");
  } else if (const node* jb = top.get("jack")) {
    const int suggest = quiet_count(*jb, "max_number_of_channel", 8);
    const config::checked_block j =
        scan(ck, *jb, "jack", {"max_number_of_channel", "capture_buffer_size", "sample_rate"},
             {{"micro_", config::entry_kind::block, suggest}});
    const std::string channels_expected = "the number of microphones, an integer in [2, 64]";
    if (!j.present("max_number_of_channel")) {
      ck.missing(j, "max_number_of_channel", channels_expected);
    } else {
      channels_ok = j.get("max_number_of_channel") != nullptr &&
                    ck.integer(j, "max_number_of_channel", st.num_channels, in_range(2, 64), channels_expected);
    }
    frame_ok = ck.integer(
        j, "capture_buffer_size", st.frame_samples, [](int v) { return v >= 64 && v <= 65536 && (v & (v - 1)) == 0; },
        "a power of two in [64, 65536] (samples per analysis frame)");
    rate_ok = ck.number(j, "sample_rate", st.sample_rate_hz, in_range(1000.0, 384000.0), "Hz, in [1000, 384000]");

    std::map<int, vec3> mics;
    bool all_read = true;
    for (const auto& [idx, mb] : j.numbered[0]) {
      const std::string mpath = j.child_path(mb->name);
      if (channels_ok && idx > st.num_channels) {
        ck.entry_error(*mb, mpath,
                       "'" + mb->name + "' is beyond max_number_of_channel (" + std::to_string(st.num_channels) +
                           "): the microphones are micro_1 ... micro_" + std::to_string(st.num_channels));
        continue;
      }
      const config::checked_block m = scan(ck, *mb, mpath, {"posx", "posy", "posz"}, {});
      vec3 p;
      bool ok = true;
      const std::pair<const char*, double*> coords[] = {{"posx", &p.x}, {"posy", &p.y}, {"posz", &p.z}};
      for (const auto& [key, dst] : coords) {
        const std::string expected = "a coordinate in metres (a finite number)";
        if (!m.present(key)) {
          ck.missing(m, key, expected);
          ok = false;
        } else if (m.get(key) == nullptr || !ck.number(m, key, *dst, any_number(), expected)) {
          ok = false;
        }
      }
      if (!ok) {
        all_read = false;
        continue;
      }
      // Coincident microphones: reported on the later one.
      for (const auto& [other, q] : mics) {
        const double d = norm(p - q);
        if (d < coincident_limit_m) {
          ck.entry_error(*mb, mpath,
                         "microphone '" + mb->name + "' is " + format_rounded(d * 1000.0) + " mm from micro_" +
                             std::to_string(other) + "; microphones must be at least 1 mm apart");
          ok = false;
          break;
        }
      }
      if (ok)
        mics[idx] = p;
      else
        all_read = false;
    }
    if (channels_ok) {
      for (int i = 1; i <= st.num_channels; ++i) {
        const std::string name = "micro_" + std::to_string(i);
        if (j.numbered[0].count(i) != 0) continue;
        all_read = false;
        if (!j.present(name))
          ck.missing_entry(j, name,
                           "missing block '" + name + "{ posx: ... posy: ... posz: ... }': max_number_of_channel is " +
                               std::to_string(st.num_channels) + ", so micro_1 ... micro_" +
                               std::to_string(st.num_channels) + " are needed");
      }
      mics_ok = all_read && static_cast<int>(mics.size()) == st.num_channels;
      if (mics_ok)
        for (const auto& [idx, p] : mics) st.mic_positions_m.push_back(p);
    }
  }

  // --- array{} ---
  {
    const config::checked_block a = open("array", {"origin", "name", "hemisphere"}, {}, {"pose"});
    int origin = 0;
    ck.choice(a, "origin", {"centroid", "config"}, origin);
    st.origin_is_centroid = origin == 0;
    // hemisphere: which of the mirror-image positions a flat or straight array reports (core/fold.hpp).
    const std::vector<std::string> halves = {"auto", "none", "upper", "lower", "front", "back", "left", "right"};
    int half = 0;
    if (ck.choice(a, "hemisphere", halves, half)) {
      st.hemisphere = halves[static_cast<std::size_t>(half)];
      if (const node* n = a.get("hemisphere"); n != nullptr && st.num_channels >= 2 &&
                                               st.mic_positions_m.size() == static_cast<std::size_t>(st.num_channels)) {
        try {
          const ambiguity_fold fold(st.mics_array_frame(), st.hemisphere);
        } catch (const std::invalid_argument& e) {
          ck.value_error(*n, "array.hemisphere", e.what());
        }
      }
    }
    if (const node* n = a.get("name")) {
      const bool word = !n->value.empty() && std::all_of(n->value.begin(), n->value.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) != 0 || c == '_' || c == '-';
      });
      if (word)
        st.array_name = n->value;
      else
        ck.value_error(*n, "array.name", "expected a word of letters, digits, '_' and '-' (it names MQTT topics)");
    }
    // pose{}: a given block (even empty) is a pose, so the output carries world positions.
    if (const node* pb = a.get("pose")) {
      const config::checked_block p =
          scan(ck, *pb, a.child_path("pose"), {"posx", "posy", "posz", "yaw", "pitch", "roll"}, {});
      const std::string metres = "m, in [-1000, 1000]", degrees = "degrees, in [-360, 360]";
      bool ok = ck.number(p, "posx", st.pose_position_m.x, in_range(-1000.0, 1000.0), metres);
      ok = ck.number(p, "posy", st.pose_position_m.y, in_range(-1000.0, 1000.0), metres) && ok;
      ok = ck.number(p, "posz", st.pose_position_m.z, in_range(-1000.0, 1000.0), metres) && ok;
      ok = ck.number(p, "yaw", st.pose_yaw_deg, in_range(-360.0, 360.0), degrees) && ok;
      ok = ck.number(p, "pitch", st.pose_pitch_deg, in_range(-360.0, 360.0), degrees) && ok;
      ok = ck.number(p, "roll", st.pose_roll_deg, in_range(-360.0, 360.0), degrees) && ok;
      st.has_pose = ok;
      st.array_pose = pose::from_euler_deg(st.pose_position_m, st.pose_yaw_deg, st.pose_pitch_deg, st.pose_roll_deg);
    }
  }

  // --- refinement_count{} (paper) ---
  bool radii_ok = false;
  if (!top.present("refinement_count")) {
    ck.missing_entry(top, "refinement_count",
                     "missing required block 'refinement_count{ ... }': it holds refinement_distance_count and one "
                     "refinement_distance_N{ refinement_distance: ... } block per sphere radius");
  } else if (const node* rb = top.get("refinement_count")) {
    const int suggest = quiet_count(*rb, "refinement_distance_count", 8);
    const config::checked_block r = scan(ck, *rb, "refinement_count", {"refinement_distance_count"},
                                         {{"refinement_distance_", config::entry_kind::block, suggest}});
    const std::string count_expected = "the number of sphere radii, an integer in [1, 64]";
    int count = 0;
    bool count_ok = false;
    if (!r.present("refinement_distance_count")) {
      ck.missing(r, "refinement_distance_count", count_expected);
    } else {
      count_ok = r.get("refinement_distance_count") != nullptr &&
                 ck.integer(r, "refinement_distance_count", count, in_range(1, 64), count_expected);
    }
    const numbered_values radii = read_numbered(
        ck, r, 0, "refinement_distance_", "refinement_distance", count_ok, count, "refinement_distance_count",
        [](double v) { return v > 0.0 && v <= 100.0; }, "a radius in metres, > 0 and <= 100");
    const bool distinct = check_distinct(ck, radii, "refinement_distance_", "radius");
    // Every sphere must lie outside the array, or the near-field model around the origin breaks down.
    bool outside = true;
    if (mics_ok) {
      double reach = 0.0;
      for (const auto& p : st.mics_array_frame()) reach = std::max(reach, norm(p));
      for (const auto& [idx, v] : radii.values) {
        if (v.value <= reach) {
          ck.value_error(*v.key, v.path,
                         "radius inside the array: the farthest microphone is " + format_rounded(reach) +
                             " m from the array origin (" + (st.origin_is_centroid ? "centroid" : "config origin") +
                             "); each radius must be larger");
          outside = false;
        }
      }
    }
    radii_ok = radii.complete && distinct && outside;
    if (radii.complete) st.radii_m = values_in_order(radii);
  }

  // --- frames{} ---
  {
    const config::checked_block f = open("frames", {"hop_ms"}, {});
    const bool given = f.get("hop_ms") != nullptr;
    const bool hop_ok = ck.number(f, "hop_ms", st.hop_ms, positive(), "milliseconds between frames, > 0");
    if (rate_ok && frame_ok && hop_ok) {
      const double samples = std::round(st.hop_ms * st.sample_rate_hz / 1000.0);
      if (!given) {
        // The default hop never exceeds the frame: shorter frames get a hop of one frame.
        if (samples > st.frame_samples) st.hop_ms = st.frame_samples * 1000.0 / st.sample_rate_hz;
        st.hop_samples = static_cast<int>(std::min<double>(samples, st.frame_samples));
      } else if (samples < 1.0) {
        ck.value_error(*f.get("hop_ms"), "frames.hop_ms",
                       "shorter than one sample at " + format_number(st.sample_rate_hz) + " Hz; expected at least " +
                           format_number(std::ceil(1e6 / st.sample_rate_hz) / 1000.0) + " ms");
      } else if (samples > st.frame_samples) {
        ck.value_error(*f.get("hop_ms"), "frames.hop_ms",
                       "the hop of " + format_number(samples) + " samples is longer than capture_buffer_size (" +
                           std::to_string(st.frame_samples) + " samples); expected at most " +
                           format_number(std::floor(st.frame_samples * 1e6 / st.sample_rate_hz) / 1000.0) + " ms");
      } else {
        st.hop_samples = static_cast<int>(samples);
      }
    }
  }

  // --- grid{} ---
  bool depth_ok = true;
  {
    const config::checked_block g = open("grid", {"recursion_depth"}, {});
    depth_ok = ck.integer(g, "recursion_depth", st.recursion_depth, in_range(0, 6),
                          "icosahedron subdivisions, an integer in [0, 6]");
  }

  // --- propagation{} ---
  {
    const config::checked_block p = open("propagation", {"speed_of_sound"}, {});
    ck.number(p, "speed_of_sound", st.speed_of_sound_m_s, in_range(200.0, 500.0), "m/s, in [200, 500]");
  }

  // --- filter{} ---
  {
    const config::checked_block f =
        open("filter", {"band_low_hz", "band_high_hz", "noise_reduction", "noise_subtraction", "reverb_rt60_s"}, {});
    const bool low_ok = ck.number(
        f, "band_low_hz", st.band_low_hz, [](double v) { return v >= 0.0; }, "Hz, >= 0");
    const bool high_ok = ck.number(f, "band_high_hz", st.band_high_hz, positive(), "Hz, > 0");
    if (f.get("band_high_hz") == nullptr && rate_ok)
      st.band_high_hz = std::min(st.band_high_hz, st.sample_rate_hz / 2.0);  // the default, capped at Nyquist
    if (low_ok && high_ok && rate_ok) {
      const node* low = f.get("band_low_hz");
      const node* high = f.get("band_high_hz");
      if (high != nullptr && st.band_high_hz > st.sample_rate_hz / 2.0) {
        ck.value_error(
            *high, "filter.band_high_hz",
            "above half the sample rate; expected at most " + format_number(st.sample_rate_hz / 2.0) + " Hz");
      } else if (st.band_low_hz >= st.band_high_hz) {
        const std::string message = "band_low_hz (" + format_number(st.band_low_hz) +
                                    " Hz) must be below band_high_hz (" + format_number(st.band_high_hz) + " Hz)";
        if (low != nullptr)
          ck.value_error(*low, "filter.band_low_hz", message);
        else
          ck.value_error(*high, "filter.band_high_hz", message);
      }
    }
    int nr = st.noise_reduction ? 0 : 1, sub = st.noise_subtraction ? 0 : 1;
    ck.choice(f, "noise_reduction", {"on", "off"}, nr);
    st.noise_reduction = nr == 0;
    ck.choice(f, "noise_subtraction", {"on", "off"}, sub);
    st.noise_subtraction = sub == 0;
    ck.number(f, "reverb_rt60_s", st.reverb_rt60_s, in_range(0.0, 10.0), "s, in [0, 10] (0: no reverberation term)");
  }

  // --- beamformer{} ---
  {
    const config::checked_block b = open("beamformer", {"domain", "weighting", "phat_beta", "interpolation"}, {});
    int domain = 0, weighting = 0;
    ck.choice(b, "domain", {"frequency", "time"}, domain);
    st.domain = domain == 0 ? beam_domain::frequency : beam_domain::time;
    ck.choice(b, "weighting", {"phat", "none", "phat_beta"}, weighting);
    st.weighting = weighting == 0   ? weighting_kind::phat
                   : weighting == 1 ? weighting_kind::none
                                    : weighting_kind::phat_beta;
    ck.number(b, "phat_beta", st.phat_beta, in_range(0.0, 1.0), "an exponent in [0, 1]");
    ck.integer(b, "interpolation", st.interpolation, in_range(1, 16), "an upsampling factor, an integer in [1, 16]");
  }

  // --- activity{} ---
  {
    const config::checked_block a = open("activity", {"threshold_sigma", "floor_window_s", "floor_ratio"}, {});
    ck.number(a, "threshold_sigma", st.activity_threshold_sigma, positive(), "standard deviations, > 0");
    ck.number(a, "floor_window_s", st.activity_floor_window_s, positive(), "seconds, > 0");
    ck.number(
        a, "floor_ratio", st.activity_floor_ratio, [](double v) { return v >= 1.0; }, "a ratio >= 1");
  }

  // --- average{} ---
  {
    const config::checked_block a = open("average", {"n", "l"}, {});
    ck.integer(a, "n", st.average_frames, in_range(1, 1000), "frames, an integer in [1, 1000]");
    const bool l_ok = ck.integer(
        a, "l", st.average_points, [](int v) { return v >= 1; },
        "points, an integer >= 1 and at most the number of grid points");
    if (radii_ok && depth_ok && l_ok) {
      const int points = grid_points(st.radii_m.size(), st.recursion_depth);
      if (a.get("l") == nullptr) {
        st.average_points = std::min(st.average_points, points);  // the default, capped at the grid
      } else if (st.average_points > points) {
        ck.value_error(*a.get("l"), "average.l",
                       "more than the " + std::to_string(points) + " points of the grid (" +
                           std::to_string(st.radii_m.size()) + " spheres of " +
                           std::to_string(grid_points(1, st.recursion_depth)) + " points); expected at most " +
                           std::to_string(points));
      }
    }
  }

  // --- sector_map{} ---
  {
    const config::checked_block m =
        open("sector_map", {"sectors", "alpha", "height_count"},
             {{"height_", config::entry_kind::block,
               quiet_count(top.get("sector_map") ? *top.get("sector_map") : empty_block, "height_count", 3)}});
    ck.integer(m, "sectors", st.sectors, in_range(4, 360), "an integer in [4, 360]");
    ck.number(
        m, "alpha", st.sector_alpha, [](double v) { return v > 0.0 && v <= 1.0; }, "an update factor in (0, 1]");
    const std::string count_expected = "the number of sector maps, an integer in [1, 16]";
    int count = 0;
    bool count_ok = false;
    if (m.present("height_count")) {
      count_ok =
          m.get("height_count") != nullptr && ck.integer(m, "height_count", count, in_range(1, 16), count_expected);
    } else if (!m.numbered[0].empty()) {
      ck.missing(m, "height_count", count_expected + ", needed with height_N blocks");
    }
    if (m.present("height_count") || !m.numbered[0].empty()) {
      const numbered_values heights = read_numbered(ck, m, 0, "height_", "height", count_ok, count, "height_count",
                                                    in_range(-100.0, 100.0), "a height in metres, in [-100, 100]");
      const bool distinct = check_distinct(ck, heights, "height_", "height");
      if (heights.complete && distinct) st.sector_heights_m = values_in_order(heights);
    }
  }

  // --- tracker{} ---
  {
    const config::checked_block t =
        open("tracker",
             {"enabled", "potential_sources", "particles", "seed", "max_sources", "suppress_samples",
              "direction_sigma_deg", "inverse_distance_sigma", "new_source_prior", "confirm_frames", "remove_after_s",
              "reidentify_s", "reidentify_deg", "resample_threshold"},
             {});
    tracker_settings& tr = st.tracker;
    int enabled = tr.enabled ? 0 : 1;
    ck.choice(t, "enabled", {"on", "off"}, enabled);
    tr.enabled = enabled == 0;
    ck.integer(t, "potential_sources", tr.potential_sources, in_range(1, 8),
               "maxima searched per frame, an integer in [1, 8]");
    ck.integer(t, "particles", tr.particles, in_range(16, 20000), "particles per source, an integer in [16, 20000]");
    ck.integer(t, "seed", tr.seed, in_range(0, 1000000000), "a whole number in [0, 1000000000]");
    ck.integer(t, "max_sources", tr.max_sources, in_range(1, 16), "tracks held at once, an integer in [1, 16]");
    ck.number(t, "suppress_samples", tr.suppress_samples, in_range(0.0, 64.0), "samples, in [0, 64]");
    ck.number(t, "direction_sigma_deg", tr.direction_sigma_deg, in_range(0.1, 45.0), "degrees, in [0.1, 45]");
    ck.number(
        t, "inverse_distance_sigma", tr.inverse_distance_sigma, [](double v) { return v > 0.0 && v <= 100.0; },
        "1/m, > 0 and <= 100");
    ck.number(
        t, "new_source_prior", tr.new_source_prior, [](double v) { return v > 0.0 && v < 1.0; },
        "a probability, in (0, 1)");
    ck.integer(t, "confirm_frames", tr.confirm_frames, in_range(1, 100), "frames, an integer in [1, 100]");
    ck.number(t, "remove_after_s", tr.remove_after_s, in_range(0.0, 60.0), "seconds, in [0, 60]");
    ck.number(t, "reidentify_s", tr.reidentify_s, in_range(0.0, 60.0), "seconds, in [0, 60]");
    ck.number(
        t, "reidentify_deg", tr.reidentify_deg, [](double v) { return v > 0.0 && v <= 180.0; },
        "degrees, > 0 and <= 180");
    ck.number(t, "resample_threshold", tr.resample_threshold, in_range(0.0, 1.0), "a share of particles, in [0, 1]");
  }

  // --- jack_ports{} ---
  {
    const int n = channels_ok ? st.num_channels : 0;
    const config::checked_block p = open(
        "jack_ports", {"passthrough"},
        {{"input_", config::entry_kind::key, std::max(n, 1)}, {"output_", config::entry_kind::key, std::max(n, 1)}});
    int pass = 0;
    ck.choice(p, "passthrough", {"raw", "filtered"}, pass);
    st.passthrough_filtered = pass == 1;
    // Port names in use, with the entry that set each (nullptr for a default), to catch collisions.
    std::map<std::string, std::pair<std::string, const node*>> used;
    const std::pair<std::size_t, const char*> kinds[] = {{0, "input_"}, {1, "output_"}};
    for (const auto& [fam, prefix] : kinds) {
      auto& names = fam == 0 ? st.input_port_names : st.output_port_names;
      const std::string fallback = fam == 0 ? "in_" : "out_";
      for (const auto& [idx, k] : p.numbered[fam]) {
        const std::string kpath = p.child_path(k->name);
        if (channels_ok && idx > n)
          ck.entry_error(*k, kpath,
                         "'" + k->name + "' is beyond max_number_of_channel (" + std::to_string(n) +
                             "): the ports are " + prefix + "1 ... " + prefix + std::to_string(n));
        else if (k->value.empty())
          ck.value_error(*k, kpath, "empty port name; expected a JACK port name");
      }
      for (int i = 1; i <= n; ++i) {
        const auto it = p.numbered[fam].find(i);
        const node* k = it == p.numbered[fam].end() || it->second->value.empty() ? nullptr : it->second;
        const std::string name = k != nullptr ? k->value : fallback + std::to_string(i);
        const std::string label = prefix + std::to_string(i);
        if (const auto u = used.find(name); u != used.end()) {
          const node* blame = k != nullptr ? k : u->second.second;
          if (blame != nullptr)
            ck.value_error(*blame, p.child_path(blame->name),
                           "port name '" + name + "' is used by both " + u->second.first + " and " + label +
                               "; port names must be unique");
        } else {
          used[name] = {label, k};
        }
        names.push_back(name);
      }
    }
  }

  problems.throw_if_any();
  return st;
}

settings load_settings(const std::string& path) { return settings_from_tree(config::parse_file(path), path); }

std::string to_config_text(const settings& s) {
  std::ostringstream o;
  auto num = [](double v) { return format_number(v); };
  o << "# earshot configuration: the effective settings, every key written out (docs/config.md).\n";
  if (!s.source_file.empty()) o << "# Read from " << s.source_file << ".\n";
  o << "\n# The paper's blocks (docs/paper.md Fig. 2).\n";
  o << "jack{\n";
  o << "  max_number_of_channel: " << s.num_channels << "  # microphones\n";
  o << "  capture_buffer_size: " << s.frame_samples << "  # samples per analysis frame\n";
  o << "  sample_rate: " << num(s.sample_rate_hz) << "  # Hz\n";
  for (std::size_t i = 0; i < s.mic_positions_m.size(); ++i) {
    const vec3& p = s.mic_positions_m[i];
    o << "  micro_" << i + 1 << "{ posx: " << num(p.x) << " posy: " << num(p.y) << " posz: " << num(p.z)
      << " }  # m, config frame\n";
  }
  o << "}\n";
  o << "refinement_count{\n";
  o << "  refinement_distance_count: " << s.radii_m.size() << "  # spheres\n";
  for (std::size_t i = 0; i < s.radii_m.size(); ++i)
    o << "  refinement_distance_" << i + 1 << "{ refinement_distance: " << num(s.radii_m[i]) << " }  # m\n";
  o << "}\n";

  o << "\n# Everything else; each key may be left out for its default.\n";
  o << "array{\n  origin: " << (s.origin_is_centroid ? "centroid" : "config")
    << "  # centroid | config: where the array frame's origin is\n  name: " << s.array_name
    << "  # names the MQTT topics earshot/<name>/...\n";
  {
    const ambiguity_fold fold(s.mics_array_frame(), s.hemisphere);
    const char* shape = shape_name(fold.shape());
    o << "  hemisphere: " << s.hemisphere << "  # auto | none | upper | lower | front | back | left | right: the half "
      << "a flat or straight array reports (this array is " << shape << "; in effect: " << fold.assumed() << ")\n";
  }
  if (s.has_pose)
    o << "  pose{ posx: " << num(s.pose_position_m.x) << " posy: " << num(s.pose_position_m.y)
      << " posz: " << num(s.pose_position_m.z) << " yaw: " << num(s.pose_yaw_deg) << " pitch: " << num(s.pose_pitch_deg)
      << " roll: " << num(s.pose_roll_deg)
      << " }  # m, degrees: the array in the world, R = Rz(yaw) Ry(pitch) Rx(roll)\n";
  else
    o << "  # pose{ posx: 0 posy: 0 posz: 0 yaw: 0 pitch: 0 roll: 0 }  # m, degrees; absent: no world positions\n";
  o << "}\n";
  o << "frames{\n  hop_ms: " << num(s.hop_ms) << "  # ms between frames (" << s.hop_samples << " samples)\n}\n";
  o << "grid{\n  recursion_depth: " << s.recursion_depth << "  # icosahedron subdivisions: "
    << (s.recursion_depth >= 0 && s.recursion_depth <= 12 ? grid_points(1, s.recursion_depth) : 0)
    << " points per sphere\n}\n";
  o << "propagation{\n  speed_of_sound: " << num(s.speed_of_sound_m_s) << "  # m/s\n}\n";
  o << "filter{\n";
  o << "  band_low_hz: " << num(s.band_low_hz) << "  # Hz\n";
  o << "  band_high_hz: " << num(s.band_high_hz) << "  # Hz\n";
  o << "  noise_reduction: " << (s.noise_reduction ? "on" : "off") << "  # on | off\n";
  o << "  noise_subtraction: " << (s.noise_subtraction ? "on" : "off")
    << "  # on | off: the noise's cross-spectrum removed per pair (with noise_reduction)\n";
  o << "  reverb_rt60_s: " << num(s.reverb_rt60_s) << "  # s, decay of the reverberation estimate, 0 = none\n";
  o << "}\n";
  const char* weighting = s.weighting == weighting_kind::phat   ? "phat"
                          : s.weighting == weighting_kind::none ? "none"
                                                                : "phat_beta";
  o << "beamformer{\n";
  o << "  domain: " << (s.domain == beam_domain::frequency ? "frequency" : "time") << "  # frequency | time\n";
  o << "  weighting: " << weighting << "  # phat | none | phat_beta\n";
  o << "  phat_beta: " << num(s.phat_beta) << "  # exponent of the phat_beta weighting, 0 = none, 1 = phat\n";
  o << "  interpolation: " << s.interpolation << "  # upsampling of the cross-correlations\n";
  o << "}\n";
  o << "activity{\n";
  o << "  threshold_sigma: " << num(s.activity_threshold_sigma)
    << "  # peak over the uncorrelated-noise level, in standard deviations\n";
  o << "  floor_window_s: " << num(s.activity_floor_window_s) << "  # s, span of the adaptive noise floor\n";
  o << "  floor_ratio: " << num(s.activity_floor_ratio) << "  # the peak must exceed the noise floor times this\n";
  o << "}\n";
  o << "average{\n";
  o << "  n: " << s.average_frames << "  # frames averaged per grid point (paper n)\n";
  o << "  l: " << s.average_points << "  # best points in the weighted mean (paper l)\n";
  o << "}\n";
  o << "sector_map{\n";
  o << "  sectors: " << s.sectors << "  # around the vertical axis\n";
  o << "  alpha: " << num(s.sector_alpha) << "  # update factor (paper eq. 6)\n";
  o << "  height_count: " << s.sector_heights_m.size() << "  # sector maps\n";
  for (std::size_t i = 0; i < s.sector_heights_m.size(); ++i)
    o << "  height_" << i + 1 << "{ height: " << num(s.sector_heights_m[i]) << " }  # m\n";
  o << "}\n";
  const tracker_settings& tr = s.tracker;
  o << "tracker{\n";
  o << "  enabled: " << (tr.enabled ? "on" : "off") << "  # on | off: potential sources and tracks\n";
  o << "  potential_sources: " << tr.potential_sources << "  # maxima searched per frame\n";
  o << "  particles: " << tr.particles << "  # per tracked source\n";
  o << "  seed: " << tr.seed << "  # random numbers of the particle filter\n";
  o << "  max_sources: " << tr.max_sources << "  # tracks held at once, tentative ones included\n";
  o << "  suppress_samples: " << num(tr.suppress_samples) << "  # lags zeroed around a found source's delays\n";
  o << "  direction_sigma_deg: " << num(tr.direction_sigma_deg) << "  # degrees, observation model\n";
  o << "  inverse_distance_sigma: " << num(tr.inverse_distance_sigma) << "  # 1/m, observation model\n";
  o << "  new_source_prior: " << num(tr.new_source_prior) << "  # a real observation is a new source\n";
  o << "  confirm_frames: " << tr.confirm_frames << "  # observed frames before a track is reported\n";
  o << "  remove_after_s: " << num(tr.remove_after_s) << "  # s of low existence before a track is removed\n";
  o << "  reidentify_s: " << num(tr.reidentify_s) << "  # s a removed track's id waits for its source (0: off)\n";
  o << "  reidentify_deg: " << num(tr.reidentify_deg) << "  # degrees, a new track this close takes it\n";
  o << "  resample_threshold: " << num(tr.resample_threshold) << "  # share of particles (effective sample size)\n";
  o << "}\n";
  o << "jack_ports{\n";
  o << "  passthrough: " << (s.passthrough_filtered ? "filtered" : "raw") << "  # raw | filtered\n";
  for (std::size_t i = 0; i < s.input_port_names.size(); ++i)
    o << "  input_" << i + 1 << ": \"" << s.input_port_names[i] << "\"\n";
  for (std::size_t i = 0; i < s.output_port_names.size(); ++i)
    o << "  output_" << i + 1 << ": \"" << s.output_port_names[i] << "\"\n";
  o << "}\n";
  return o.str();
}

}  // namespace earshot
