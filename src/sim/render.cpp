// SPDX-License-Identifier: MIT
// The renderer: every source's signal is placed on the scene's time line (silent outside [start_s, stop_s], 5 ms
// fades), delayed to every microphone by |p(t) - mic| / c with a Kaiser-windowed sinc (48 taps, delay recomputed
// per sample, so moving sources get their Doppler right), attenuated by 1/r, summed; then seeded white sensor
// noise at the scene's SNR. Also builds the truth JSON (docs/scene.md "Truth").
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <numbers>

#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"
#include "sim_detail.hpp"

namespace earshot::sim {

namespace {

using detail::half_taps;
using detail::num_phases;
using detail::num_taps;
using detail::table;

constexpr double hop_crossfade_s = 0.005;
constexpr double edge_fade_s = 0.005;
constexpr double min_distance_m = 0.01;
constexpr double truth_step_s = 0.01;

/// Dot product of 48 taps; x may be unaligned.
float dot_taps(const float* x, const float* c) {
#if defined(__GNUC__)
  using v4sf = float __attribute__((vector_size(16)));
  v4sf acc0{}, acc1{}, acc2{};
  for (int j = 0; j < num_taps; j += 12) {
    v4sf a0, a1, a2, b0, b1, b2;
    std::memcpy(&a0, x + j, sizeof a0);
    std::memcpy(&a1, x + j + 4, sizeof a1);
    std::memcpy(&a2, x + j + 8, sizeof a2);
    std::memcpy(&b0, c + j, sizeof b0);
    std::memcpy(&b1, c + j + 4, sizeof b1);
    std::memcpy(&b2, c + j + 8, sizeof b2);
    acc0 += a0 * b0;
    acc1 += a1 * b1;
    acc2 += a2 * b2;
  }
  const v4sf acc = acc0 + acc1 + acc2;
  return (acc[0] + acc[1]) + (acc[2] + acc[3]);
#else
  float acc0 = 0.0f, acc1 = 0.0f, acc2 = 0.0f, acc3 = 0.0f;
  for (int j = 0; j < num_taps; j += 4) {
    acc0 += x[j] * c[j];
    acc1 += x[j + 1] * c[j + 1];
    acc2 += x[j + 2] * c[j + 2];
    acc3 += x[j + 3] * c[j + 3];
  }
  return (acc0 + acc1) + (acc2 + acc3);
#endif
}
static_assert(num_taps % 12 == 0, "dot_taps works in steps of 12");

/// The filter for one delay: y[n] = sum_m e[n + shift - half_taps + 1 + m] * h_m, with h interpolated between
/// table rows p0 and p0 + 1 by weight a.
struct kernel {
  double delay = -1.0;
  long shift = 0;
  int p0 = 0;
  float a = 0.0f;
  alignas(16) std::array<float, num_taps> c;  ///< the interpolated taps (filled by set_taps)

  void set(double delay_samples) {
    delay = delay_samples;
    const double whole = std::floor(delay_samples);
    double f = 0.0;
    shift = -static_cast<long>(whole);
    if (delay_samples > whole) {
      shift -= 1;
      f = 1.0 - (delay_samples - whole);
      if (f >= 1.0) {
        f -= 1.0;
        shift += 1;
      }
    }
    const double fp = f * num_phases;
    p0 = std::min(static_cast<int>(fp), num_phases - 1);
    a = static_cast<float>(fp - p0);
  }
  void set_taps() {
    const float* r0 = table().row(p0);
    const float* r1 = table().row(p0 + 1);
    for (int m = 0; m < num_taps; ++m) c[static_cast<std::size_t>(m)] = r0[m] + a * (r1[m] - r0[m]);
  }
  /// The filter applied at x (the first tap's sample): interpolated taps, or two rows when not filled.
  float apply_cached(const float* x) const { return dot_taps(x, c.data()); }
  float apply_direct(const float* x) const {
    const float d0 = dot_taps(x, table().row(p0));
    const float d1 = dot_taps(x, table().row(p0 + 1));
    return d0 + a * (d1 - d0);
  }
};

/// Two cached kernels per microphone, for fixed sources and hops (a path's delay changes every sample).
struct kernel_cache {
  std::array<kernel, 2> k{};
  int last = 0;
  const kernel& get(double delay) {
    if (k[0].delay == delay) return k[0];
    if (k[1].delay == delay) return k[1];
    last = 1 - last;
    auto& slot = k[static_cast<std::size_t>(last)];
    slot.set(delay);
    slot.set_taps();
    return slot;
  }
};

double ramp(double u) {
  if (u <= 0.0) return 0.0;
  if (u >= 1.0) return 1.0;
  return 0.5 - 0.5 * std::cos(std::numbers::pi * u);
}

/// To 6 decimals, so that the JSON shows 0.3, not 0.30000000000000004.
double rounded(double v) { return std::round(v * 1e6) / 1e6; }

/// Where a source is at time t: one position, or two with crossfade weights around a hop.
struct motion_sample {
  int count = 1;
  std::array<vec3, 2> position;
  std::array<double, 2> weight{1.0, 0.0};
};

motion_sample sample_motion(const source_spec& src, double t_s) {
  motion_sample out;
  const std::size_t k = src.positions.size();
  if (src.motion == motion_kind::hop && k > 1 && t_s >= src.start_s) {
    const double crossfade = std::min(hop_crossfade_s, src.hop_s / 2.0);
    const double j = std::round((t_s - src.start_s) / src.hop_s);
    const double boundary = src.start_s + j * src.hop_s;
    if (j >= 1.0 && std::abs(t_s - boundary) < crossfade / 2.0) {
      const auto jj = static_cast<std::size_t>(j);
      const double w_new = ramp((t_s - boundary + crossfade / 2.0) / crossfade);
      out.count = 2;
      out.position = {src.positions[(jj - 1) % k].position_m, src.positions[jj % k].position_m};
      out.weight = {1.0 - w_new, w_new};
      return out;
    }
  }
  out.position[0] = position_at(src, t_s);
  return out;
}

bool same(vec3 a, vec3 b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

/// A number as a person writes it (0.5, 24000).
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string source_path(int id) { return "scene.source_" + std::to_string(id); }

[[noreturn]] void fail(const scene& sc, const std::string& key_path, const std::string& message) {
  throw input_error(diagnostic{sc.source_file, 0, 0, key_path, "", message});
}

/// The source's signal on the scene's time line (num_frames samples), level and fades applied, and its active
/// intervals in seconds.
struct emission {
  std::vector<float> samples;
  std::size_t begin = 0, end = 0;  // samples outside [begin, end) are zero
  std::vector<std::pair<double, double>> active;
};

emission make_emission(const scene& sc, const source_spec& src, int id, std::size_t num_frames, double fs) {
  emission em;
  em.samples.assign(num_frames, 0.0f);
  const double stop_s = src.stop_s < 0.0 ? sc.duration_s : std::min(src.stop_s, sc.duration_s);
  em.begin = std::min(num_frames, static_cast<std::size_t>(std::ceil(src.start_s * fs - 1e-9)));
  em.end = std::min(num_frames, static_cast<std::size_t>(std::ceil(stop_s * fs - 1e-9)));
  if (em.end <= em.begin) return em;
  const std::size_t len = em.end - em.begin;
  const std::uint64_t seed = derive_seed(sc.seed, static_cast<std::uint64_t>(id));

  std::vector<float> sig;
  switch (src.signal) {
    case signal_kind::white: {
      sig = white_noise(len, seed);
      double sum = 0.0;
      for (float v : sig) sum += static_cast<double>(v) * v;
      const double g = sum > 0.0 ? std::sqrt(static_cast<double>(len) / sum) : 1.0;
      for (float& v : sig) v = static_cast<float>(v * g);
      break;
    }
    case signal_kind::pink:
      sig = pink_noise(len, fs, seed);
      break;
    case signal_kind::tone: {
      sig.resize(len);
      const double w = 2.0 * std::numbers::pi * src.tone_hz / fs;
      for (std::size_t k = 0; k < len; ++k)
        sig[k] = static_cast<float>(std::numbers::sqrt2 * std::sin(w * static_cast<double>(k)));
      break;
    }
    case signal_kind::speech:
      sig = speech_like(len, fs, seed);
      break;
    case signal_kind::fan:
      sig = fan_noise(len, fs, seed);
      break;
    case signal_kind::slam:
      sig = slam_burst(len, fs, src.decay_s, seed);
      break;
    case signal_kind::tts:
    case signal_kind::file: {
      if (src.signal == signal_kind::tts) {
        const std::string shown = src.text.size() > 40 ? src.text.substr(0, 37) + "..." : src.text;
        sig = tts_speech(src.text, src.voice, src.words_per_minute, fs,
                         diagnostic{sc.source_file, src.line, src.column, source_path(id) + ".text", shown, ""});
      } else {
        try {
          sig = read_first_channel(src.file, fs);
        } catch (const input_error& e) {
          std::vector<diagnostic> problems = e.problems();
          for (auto& d : problems) {
            d.key_path = source_path(id) + ".file";
            d.value = src.file;
            if (d.file.empty() || d.file == src.file) d.file = sc.source_file;
          }
          throw input_error(std::move(problems));
        }
      }
      // Unit RMS over the file's (or the speech's) own active parts.
      double sum = 0.0;
      std::size_t count = 0;
      for (const auto& [a, b] : active_intervals(sig, fs)) {
        const auto n0 = static_cast<std::size_t>(a * fs);
        const auto n1 = std::min(sig.size(), static_cast<std::size_t>(b * fs));
        for (std::size_t n = n0; n < n1; ++n) sum += static_cast<double>(sig[n]) * sig[n];
        count += n1 > n0 ? n1 - n0 : 0;
      }
      if (count > 0 && sum > 0.0) {
        const double g = 1.0 / std::sqrt(sum / static_cast<double>(count));
        for (float& v : sig) v = static_cast<float>(v * g);
      }
      sig.resize(len, 0.0f);  // silent after the end of the file
      break;
    }
  }

  const double gain = std::pow(10.0, src.level_db / 20.0);
  const double fade = std::max(1.0, std::min(edge_fade_s * fs, static_cast<double>(len) / 2.0));
  // A slam starts from zero by its own 1 ms attack: no fade-in, which would soften the impact.
  const double fade_in = src.signal == signal_kind::slam ? 1.0 : fade;
  for (std::size_t k = 0; k < len; ++k) {
    const double kk = static_cast<double>(k) + 0.5;
    const double env = ramp(kk / fade_in) * ramp((static_cast<double>(len) - kk) / fade);
    em.samples[em.begin + k] = static_cast<float>(gain * env * sig[k]);
  }

  const double start_s = static_cast<double>(em.begin) / fs, end_s = static_cast<double>(em.end) / fs;
  if (src.signal == signal_kind::slam) {
    em.active.emplace_back(src.start_s, std::min(stop_s, src.start_s + slam_active_s(src.decay_s)));
  } else if (src.signal == signal_kind::speech || src.signal == signal_kind::file || src.signal == signal_kind::tts) {
    std::vector<float> part(em.samples.begin() + static_cast<std::ptrdiff_t>(em.begin),
                            em.samples.begin() + static_cast<std::ptrdiff_t>(em.end));
    for (auto [a, b] : active_intervals(part, fs)) {
      a = std::clamp(a + start_s, src.start_s, end_s);
      b = std::clamp(b + start_s, src.start_s, end_s);
      if (b > a) em.active.emplace_back(a, b);
    }
  } else {
    em.active.emplace_back(src.start_s, stop_s);
  }
  return em;
}

}  // namespace

rendering render(const scene& sc, const settings& s, bool keep_images) {
  const double fs = s.sample_rate_hz;
  const double c = s.speed_of_sound_m_s;
  const std::vector<vec3> mics = s.mics_array_frame();
  if (!(fs > 0.0) || !std::isfinite(fs)) fail(sc, "jack.sample_rate", "the sample rate must be > 0");
  if (!(c > 0.0) || !std::isfinite(c)) fail(sc, "propagation.speed_of_sound", "the speed of sound must be > 0");
  if (mics.empty() || static_cast<int>(mics.size()) != s.num_channels)
    fail(sc, "jack",
         "the array needs num_channels (" + std::to_string(s.num_channels) + ") microphones, got " +
             std::to_string(mics.size()));
  if (!(sc.duration_s > 0.0)) fail(sc, "scene.duration", "the duration must be > 0");

  // Checks that need the array or the sample rate, all reported together.
  std::vector<diagnostic> problems;
  for (std::size_t i = 0; i < sc.sources.size(); ++i) {
    const auto& src = sc.sources[i];
    const int id = src.id > 0 ? src.id : static_cast<int>(i) + 1;
    const std::string path = source_path(id);
    if (src.positions.empty()) problems.push_back({sc.source_file, 0, 0, path, "", "the source has no position"});
    if (src.signal == signal_kind::tone && !(src.tone_hz < fs / 2.0))
      problems.push_back({sc.source_file, 0, 0, path + ".tone_hz", num(src.tone_hz),
                          "expected a frequency below half the sample rate (" + num(fs / 2.0) + " Hz)"});
    for (std::size_t k = 0; k < src.positions.size(); ++k)
      for (std::size_t m = 0; m < mics.size(); ++m)
        if (norm(src.positions[k].position_m - mics[m]) < min_distance_m)
          problems.push_back({sc.source_file, 0, 0, path + ".position_" + std::to_string(k + 1), "",
                              "the source is at microphone " + std::to_string(m + 1) +
                                  "; expected a position at least 1 cm away from every microphone"});
  }
  if (sc.room.enabled) {
    const room_spec& room = sc.room;
    auto inside = [&](vec3 p) {
      return p.x > 0.0 && p.y > 0.0 && p.z > 0.0 && p.x < room.size_m.x && p.y < room.size_m.y && p.z < room.size_m.z;
    };
    for (std::size_t m = 0; m < mics.size(); ++m)
      if (!inside(room_point(room, mics[m])))
        problems.push_back({sc.source_file, 0, 0, "scene.room", "",
                            "microphone " + std::to_string(m + 1) +
                                " is outside the room; expected array_x/y/z and the array inside size_x/y/z"});
    for (std::size_t i = 0; i < sc.sources.size(); ++i) {
      const auto& src = sc.sources[i];
      const int id = src.id > 0 ? src.id : static_cast<int>(i) + 1;
      for (std::size_t k = 0; k < src.positions.size(); ++k)
        if (!inside(room_point(room, src.positions[k].position_m)))
          problems.push_back({sc.source_file, 0, 0, source_path(id) + ".position_" + std::to_string(k + 1), "",
                              "outside the room (positions are in the array frame, placed by the array pose); "
                              "expected a point inside the room"});
    }
  }
  if (!problems.empty()) throw input_error(std::move(problems));

  const auto num_frames = static_cast<std::size_t>(std::llround(sc.duration_s * fs));
  const std::size_t num_mics = mics.size();
  std::vector<std::vector<float>> clean(num_mics, std::vector<float>(num_frames, 0.0f));
  std::vector<char> active_mask(num_frames, 0);
  std::vector<std::vector<float>> noise_sum;  // sources with role: noise, added after the SNR reference is taken

  std::vector<std::pair<int, std::vector<float>>> images;
  nlohmann::json truth_sources = nlohmann::json::array();
  nlohmann::json truth_noise = nlohmann::json::array();
  for (std::size_t i = 0; i < sc.sources.size(); ++i) {
    const auto& src = sc.sources[i];
    const int id = src.id > 0 ? src.id : static_cast<int>(i) + 1;
    emission em = make_emission(sc, src, id, num_frames, fs);
    std::vector<char> own_mask(num_frames, 0);
    for (const auto& [a, b] : em.active) {
      const auto n0 = std::min(num_frames, static_cast<std::size_t>(std::max(0.0, a * fs)));
      const auto n1 = std::min(num_frames, static_cast<std::size_t>(std::ceil(b * fs)));
      std::fill(own_mask.begin() + static_cast<std::ptrdiff_t>(n0), own_mask.begin() + static_cast<std::ptrdiff_t>(n1),
                1);
      if (!src.noise)
        std::fill(active_mask.begin() + static_cast<std::ptrdiff_t>(n0),
                  active_mask.begin() + static_cast<std::ptrdiff_t>(n1), 1);
    }
    std::vector<std::vector<float>> own(num_mics, std::vector<float>(num_frames, 0.0f));
    if (sc.room.enabled) detail::add_reflections(sc, src, em.samples, em.begin, em.end, mics, fs, c, own);

    // Range of output samples that can hear the source: its emission span widened by the largest delay (the
    // distance along a straight path segment is convex, so the waypoints bound it) and the filter length.
    double max_delay = 0.0;
    for (const auto& w : src.positions)
      for (const auto& mic : mics) max_delay = std::max(max_delay, fs * norm(w.position_m - mic) / c);
    const std::size_t n_begin = em.begin > static_cast<std::size_t>(half_taps) ? em.begin - half_taps : 0;
    const std::size_t n_end =
        std::min(num_frames, em.end + static_cast<std::size_t>(std::ceil(max_delay)) + half_taps + 1);

    // Padded copy so that every tap of a non-negative delay reads inside the buffer except near the start.
    std::vector<float> padded(num_frames + 2 * half_taps, 0.0f);
    std::copy(em.samples.begin(), em.samples.end(), padded.begin() + half_taps);
    em.samples.clear();
    em.samples.shrink_to_fit();

    std::vector<kernel_cache> caches(num_mics);
    const bool moving = src.motion == motion_kind::path && src.positions.size() > 1;
    for (std::size_t n = n_begin; n < n_end; ++n) {
      const double t = static_cast<double>(n) / fs;
      const motion_sample ms = sample_motion(src, t);
      for (int slot = 0; slot < ms.count; ++slot) {
        const double weight = ms.weight[static_cast<std::size_t>(slot)];
        if (weight <= 0.0) continue;
        const vec3 p = ms.position[static_cast<std::size_t>(slot)];
        for (std::size_t m = 0; m < num_mics; ++m) {
          const double r = std::max(min_distance_m, norm(p - mics[m]));
          const double delay = fs * r / c;
          kernel direct;
          const kernel* k = nullptr;
          if (moving) {
            direct.set(delay);
            k = &direct;
          } else {
            k = &caches[m].get(delay);
          }
          const long first = static_cast<long>(n) + k->shift + 1;  // index into padded of tap 0
          float value = 0.0f;
          if (first >= 0) {
            const float* x = padded.data() + first;
            value = moving ? k->apply_direct(x) : k->apply_cached(x);
          } else {
            // Near the start: taps before the buffer read silence.
            std::array<float, num_taps> x{};
            for (long j = -first; j < num_taps; ++j)
              x[static_cast<std::size_t>(j)] = padded[static_cast<std::size_t>(first + j)];
            value = moving ? k->apply_direct(x.data()) : k->apply_cached(x.data());
          }
          own[m][n] += static_cast<float>(weight / r * value);
        }
      }
    }

    // Its level at the microphones over its active parts, then into the sum.
    double own_power = 0.0;
    std::size_t own_count = 0;
    for (std::size_t n = 0; n < num_frames; ++n) {
      if (!own_mask[n]) continue;
      for (std::size_t m = 0; m < num_mics; ++m) own_power += static_cast<double>(own[m][n]) * own[m][n];
      ++own_count;
    }
    const double mic_level_db =
        own_count > 0 && own_power > 0.0 ? 10.0 * std::log10(own_power / static_cast<double>(own_count * num_mics))
                                         : -300.0;
    if (src.noise && noise_sum.empty()) noise_sum.assign(num_mics, std::vector<float>(num_frames, 0.0f));
    auto& sum = src.noise ? noise_sum : clean;
    if (keep_images) {
      std::vector<float> image(num_frames * num_mics);
      for (std::size_t m = 0; m < num_mics; ++m)
        for (std::size_t n = 0; n < num_frames; ++n) image[n * num_mics + m] = own[m][n];
      images.emplace_back(id, std::move(image));
    }
    for (std::size_t m = 0; m < num_mics; ++m) {
      for (std::size_t n = 0; n < num_frames; ++n) sum[m][n] += own[m][n];
      own[m].clear();
      own[m].shrink_to_fit();
    }

    // Truth for this source.
    nlohmann::json positions = nlohmann::json::array();
    const auto num_steps = static_cast<std::size_t>(std::floor(sc.duration_s / truth_step_s + 1e-9)) + 1;
    for (std::size_t k = 0; k < num_steps; ++k) {
      const double tk = rounded(static_cast<double>(k) * truth_step_s);
      const vec3 p = position_at(src, tk);
      positions.push_back({{"t", tk}, {"x", rounded(p.x)}, {"y", rounded(p.y)}, {"z", rounded(p.z)}});
    }
    nlohmann::json changes = nlohmann::json::array();
    if (src.motion == motion_kind::hop && src.positions.size() > 1) {
      const double end_s = src.stop_s < 0.0 ? sc.duration_s : std::min(src.stop_s, sc.duration_s);
      const std::size_t kp = src.positions.size();
      for (std::size_t j = 1;; ++j) {
        const double tj = src.start_s + static_cast<double>(j) * src.hop_s;
        if (tj >= end_s - 1e-9) break;
        if (!same(src.positions[(j - 1) % kp].position_m, src.positions[j % kp].position_m))
          changes.push_back(rounded(tj));
      }
    }
    nlohmann::json active = nlohmann::json::array();
    for (const auto& [a, b] : em.active) active.push_back({rounded(a), rounded(b)});
    (src.noise ? truth_noise : truth_sources).push_back({{"id", id},
                             {"mic_level_db", rounded(mic_level_db)},
                             {"signal", to_string(src.signal)},
                             {"motion", to_string(src.motion)},
                             {"level_db", src.level_db},
                             {"start", rounded(src.start_s)},
                             {"stop", rounded(src.stop_s < 0.0 ? sc.duration_s : std::min(src.stop_s, sc.duration_s))},
                             {"positions", std::move(positions)},
                             {"changes", std::move(changes)},
                             {"active", std::move(active)}});
  }

  // Sensor noise relative to the mean power of the summed sources at the microphones over the active parts.
  double power = 0.0;
  std::size_t count = 0;
  for (std::size_t n = 0; n < num_frames; ++n) {
    if (!active_mask[n]) continue;
    for (std::size_t m = 0; m < num_mics; ++m) power += static_cast<double>(clean[m][n]) * clean[m][n];
    ++count;
  }
  power = count > 0 && power > 0.0 ? power / static_cast<double>(count * num_mics) : 1.0;
  const bool noisy = std::isfinite(sc.snr_db);
  const double sigma = noisy ? std::sqrt(power * std::pow(10.0, -sc.snr_db / 10.0)) : 0.0;
  for (std::size_t m = 0; m < noise_sum.size(); ++m)
    for (std::size_t n = 0; n < num_frames; ++n) clean[m][n] += noise_sum[m][n];
  noise_sum.clear();
  double diffuse_rms = 0.0;
  if (std::isfinite(sc.diffuse.snr_db)) {
    auto field = detail::diffuse_noise(sc, mics, fs, c, num_frames);
    double p = 0.0;
    for (const auto& ch : field)
      for (float v : ch) p += static_cast<double>(v) * v;
    p /= static_cast<double>(num_frames * num_mics);
    diffuse_rms = std::sqrt(power * std::pow(10.0, -sc.diffuse.snr_db / 10.0));
    const double g = p > 0.0 ? diffuse_rms / std::sqrt(p) : 0.0;
    for (std::size_t m = 0; m < num_mics; ++m)
      for (std::size_t n = 0; n < num_frames; ++n) clean[m][n] += static_cast<float>(g * field[m][n]);
  }

  rendering out;
  out.num_channels = static_cast<int>(num_mics);
  out.sample_rate_hz = fs;
  out.interleaved.assign(num_frames * num_mics, 0.0f);
  for (std::size_t m = 0; m < num_mics; ++m) {
    std::vector<float> noise;
    if (noisy) noise = white_noise(num_frames, derive_seed(sc.seed, sc.sensor_noise_stream + m));
    for (std::size_t n = 0; n < num_frames; ++n)
      out.interleaved[n * num_mics + m] = clean[m][n] + (noisy ? static_cast<float>(sigma * noise[n]) : 0.0f);
    clean[m].clear();
    clean[m].shrink_to_fit();
  }

  nlohmann::json mic_list = nlohmann::json::array();
  for (const auto& p : mics) mic_list.push_back({{"x", rounded(p.x)}, {"y", rounded(p.y)}, {"z", rounded(p.z)}});
  nlohmann::json truth;
  if (fs == std::round(fs))
    truth["sample_rate"] = static_cast<long long>(fs);
  else
    truth["sample_rate"] = fs;
  truth["duration"] = sc.duration_s;
  truth["num_channels"] = static_cast<int>(num_mics);
  truth["speed_of_sound"] = c;
  truth["seed"] = sc.seed;
  truth["snr_db"] = noisy ? nlohmann::json(sc.snr_db) : nlohmann::json(nullptr);
  truth["noise_rms"] = sigma;
  truth["mics"] = std::move(mic_list);
  truth["sources"] = std::move(truth_sources);
  truth["noise_sources"] = std::move(truth_noise);
  truth["diffuse_snr_db"] =
      std::isfinite(sc.diffuse.snr_db) ? nlohmann::json(sc.diffuse.snr_db) : nlohmann::json(nullptr);
  truth["diffuse_rms"] = diffuse_rms;
  if (sc.room.enabled) {
    const room_spec room = resolve_room(sc.room);
    truth["room"] = {{"size", {room.size_m.x, room.size_m.y, room.size_m.z}},
                     {"absorption", rounded(room.absorption)},
                     {"rt60", rounded(room.decay_rt60_s)},
                     {"max_order", room.max_order},
                     {"array", {room.array_position_m.x, room.array_position_m.y, room.array_position_m.z}},
                     {"array_yaw_deg", room.array_yaw_deg}};
  } else {
    truth["room"] = nullptr;
  }
  out.truth = std::move(truth);
  out.images = std::move(images);
  return out;
}

}  // namespace earshot::sim
