// SPDX-License-Identifier: MIT
// Data for the speech probability (docs/speech.md "Data"), shared by the fitting tool (tests/tools/fit_speech.cpp)
// and the tests (tests/unit/test_speech.cpp): espeak-ng voices, synthesised music, fans, white and pink noise,
// door slams and a TV-like mix, rendered by the project's simulator in free field or a room at 10-30 dB SNR.
// Two sets kept apart: `fit` and `eval` use different texts, voices, seeds, rooms and positions.
#pragma once

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/dsp/stft.hpp"
#include "earshot/pipeline/pipeline.hpp"
#include "earshot/sim/scene.hpp"
#include "earshot/speech/speech.hpp"

namespace earshot::speech_data {

enum class kind { speech, music, fan, white, pink, slam, tv, count };
inline const char* name(kind k) {
  static const char* n[] = {"speech", "music", "fan", "white", "pink", "slam", "tv"};
  return n[static_cast<int>(k)];
}

enum class set { fit, eval };

/// espeak-ng speaking `text` (voice, words per minute, pitch 0-99) at fs; throws naming the command when it fails.
inline std::vector<float> espeak(const std::string& text, const std::string& voice, int wpm, int pitch, double fs,
                                 const std::string& tmp_dir) {
  const std::string wav = tmp_dir + "/espeak_" + std::to_string(::getpid()) + ".wav";
  const std::string cmd = "espeak-ng -v " + voice + " -s " + std::to_string(wpm) + " -p " + std::to_string(pitch) +
                          " -w '" + wav + "' \"" + text + "\" 2>/dev/null";
  if (std::system(cmd.c_str()) != 0)
    throw std::runtime_error("speech_data: `" + cmd + "` failed (install espeak-ng: scripts/setup.sh full)");
  std::vector<float> x = sim::read_first_channel(wav, fs);
  std::filesystem::remove(wav);
  return x;
}

/// Music: a melody of harmonic notes (1/h partials, attack-decay envelope, a little vibrato) over chords, with
/// kick, snare and hi-hat on a beat of 90-140 bpm; unit RMS.
inline std::vector<float> music(std::size_t n, double fs, std::uint64_t seed, bool drums = true) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g;
  std::vector<float> x(n, 0.0f);
  const double bpm = 90 + 50 * u(rng), beat = 60.0 / bpm;
  const int scale[] = {0, 2, 4, 5, 7, 9, 11, 12};
  const double root = 110.0 * std::pow(2.0, std::floor(u(rng) * 12) / 12.0);
  auto note = [&](double t0, double dur, double f, double amp, int partials, double decay) {
    const auto b = static_cast<std::size_t>(t0 * fs), e = std::min(n, static_cast<std::size_t>((t0 + dur) * fs));
    const double vib = 5 + 2 * u(rng);
    for (std::size_t i = b; i < e; ++i) {
      const double t = (i - b) / fs;
      const double env = std::min(1.0, t / 0.01) * std::exp(-t / decay) * std::min(1.0, (dur - t) / 0.02);
      const double ph = 2 * std::numbers::pi * f * (t + 0.002 * std::sin(2 * std::numbers::pi * vib * t) / vib);
      double s = 0;
      for (int h = 1; h <= partials && h * f < fs / 2; ++h) s += std::sin(h * ph) / h;
      x[i] += static_cast<float>(amp * env * s);
    }
  };
  const double len = n / fs;
  for (double t = 0; t < len; t += beat * 4) {  // a chord per bar
    const int deg = static_cast<int>(u(rng) * 6);
    for (int k : {0, 2, 4}) note(t, beat * 4, root * std::pow(2.0, scale[(deg + k) % 8] / 12.0), 0.25, 8, 1.5);
  }
  for (double t = 0; t < len;) {  // melody: eighths and quarters
    const double dur = beat * (u(rng) < 0.5 ? 0.5 : 1.0);
    note(t, dur, 2 * root * std::pow(2.0, (scale[static_cast<int>(u(rng) * 8)] + 12 * (u(rng) < 0.3)) / 12.0), 0.6, 12,
         0.4);
    t += dur;
  }
  if (drums) {
    for (double t = 0; t < len; t += beat / 2) {
      const auto b = static_cast<std::size_t>(t * fs);
      const int pos = static_cast<int>(std::lround(t / (beat / 2))) % 8;
      const bool kick = pos == 0 || pos == 4, snare = pos == 2 || pos == 6;
      for (std::size_t i = b; i < std::min(n, b + static_cast<std::size_t>(0.25 * fs)); ++i) {
        const double tt = (i - b) / fs;
        double s = 0.4 * g(rng) * std::exp(-tt / 0.01);  // hi-hat (bright noise click)
        if (kick)
          s += 1.2 * std::sin(2 * std::numbers::pi * (50 * tt + 100 * 0.03 * (1 - std::exp(-tt / 0.03)))) *
               std::exp(-tt / 0.12);
        if (snare) s += 0.6 * g(rng) * std::exp(-tt / 0.06);
        x[i] += static_cast<float>(s);
      }
    }
  }
  double e = 0;
  for (float v : x) e += static_cast<double>(v) * v;
  const float k = e > 0 ? static_cast<float>(1.0 / std::sqrt(e / static_cast<double>(n))) : 1.0f;
  for (float& v : x) v *= k;
  return x;
}

/// Door slams: one every 1.2-2 s (sim::slam_burst, decay 0.1-0.3 s).
inline std::vector<float> slams(std::size_t n, double fs, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<float> x(n, 0.0f);
  for (double t = 0.2 + 0.3 * u(rng); t < n / fs - 0.3; t += 1.2 + 0.8 * u(rng)) {
    const std::vector<float> b = sim::slam_burst(static_cast<std::size_t>(0.6 * fs), fs, 0.1 + 0.2 * u(rng), rng());
    const auto at = static_cast<std::size_t>(t * fs);
    for (std::size_t i = 0; i < b.size() && at + i < n; ++i) x[at + i] += b[i];
  }
  return x;
}

/// A TV-like mix without a talker: music (no drums), applause-like crackle (pink noise chopped into 5-30 ms
/// claps) whose density swells, and a jingle of swept tones. A TV that shows a person talking is speech to the
/// estimator (docs/speech.md); this class is the rest of a programme.
inline std::vector<float> tv(std::size_t n, double fs, std::uint64_t seed) {
  std::vector<float> x = music(n, fs, sim::derive_seed(seed, 1), false);
  const std::vector<float> p = sim::pink_noise(n, fs, sim::derive_seed(seed, 2));
  std::mt19937_64 rng(sim::derive_seed(seed, 3));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<float> clap(n, 0.0f);
  for (std::size_t i = 0; i < n;) {
    const double density = 0.5 + 0.5 * std::sin(2 * std::numbers::pi * 0.3 * i / fs);
    const auto len = static_cast<std::size_t>((0.005 + 0.025 * u(rng)) * fs);
    for (std::size_t j = i; j < std::min(n, i + len); ++j)
      clap[j] = p[j] * static_cast<float>(std::exp(-static_cast<double>(j - i) / (0.3 * static_cast<double>(len))));
    i += len + static_cast<std::size_t>((0.002 + 0.03 * (1 - density) * u(rng)) * fs);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const double t = i / fs;
    const double f = 600 + 400 * std::sin(2 * std::numbers::pi * 0.5 * t);
    x[i] = 0.6f * x[i] + 0.8f * clap[i] + 0.2f * static_cast<float>(std::sin(2 * std::numbers::pi * f * t));
  }
  return x;
}

struct example {
  kind k = kind::speech;
  std::string label;  ///< what it is, for reports
  std::vector<float> signal;
  std::uint64_t seed = 1;
};

inline const std::vector<std::string>& texts(set s) {
  static const std::vector<std::string> fit = {"the weather will be sunny tomorrow with a light breeze from the west",
                                               "please bring the red box to the kitchen and put it on the table",
                                               "one two three four five six seven eight nine ten",
                                               "we have been waiting for the train for almost half an hour now",
                                               "could you tell me the way to the station and the next bus",
                                               "the quick brown fox jumps over the lazy dog near the river bank"};
  static const std::vector<std::string> eval = {"turn left at the corner and stop in front of the blue door",
                                                "my sister bought a new bicycle last summer in the city",
                                                "how many apples are left in the basket on the shelf",
                                                "the meeting starts at nine and ends before lunch today"};
  return s == set::fit ? fit : eval;
}

inline const std::vector<std::string>& voices(set s) {
  static const std::vector<std::string> fit = {"en", "de", "fr", "es", "it", "nl", "en+f3", "de+f2"};
  static const std::vector<std::string> eval = {"en-us", "pt", "pl", "sv", "en+f4", "cs"};
  return s == set::fit ? fit : eval;
}

/// The examples of a set: `per_class` of each non-speech class and per_class * speech_factor talkers, each
/// `seconds` long (speech: the whole utterance, at least that long, repeated).
inline std::vector<example> examples(set which, int per_class, int speech_factor, double seconds, double fs,
                                     const std::string& tmp_dir) {
  std::vector<example> out;
  const std::uint64_t base = which == set::fit ? 1000 : 9000;
  const auto n = static_cast<std::size_t>(seconds * fs);
  const auto& tx = texts(which);
  const auto& vo = voices(which);
  std::mt19937_64 rng(base);
  for (int i = 0; i < per_class * speech_factor; ++i) {
    const std::string& v = vo[static_cast<std::size_t>(i) % vo.size()];
    const std::string& t = tx[static_cast<std::size_t>(i) % tx.size()];
    const int wpm = 120 + static_cast<int>(rng() % 81), pitch = 25 + static_cast<int>(rng() % 51);
    std::vector<float> s = espeak(t, v, wpm, pitch, fs, tmp_dir);
    std::vector<float> x(n, 0.0f);
    for (std::size_t j = 0; j < n && !s.empty(); ++j) x[j] = s[j % s.size()];
    out.push_back({kind::speech, v + " -s " + std::to_string(wpm) + " -p " + std::to_string(pitch), std::move(x),
                   base + static_cast<std::uint64_t>(i)});
  }
  for (int c = 1; c < static_cast<int>(kind::count); ++c)
    for (int i = 0; i < per_class; ++i) {
      const std::uint64_t seed = base + 100 * static_cast<std::uint64_t>(c) + static_cast<std::uint64_t>(i);
      example e{static_cast<kind>(c), name(static_cast<kind>(c)), {}, seed};
      switch (e.k) {
        case kind::music:
          e.signal = music(n, fs, seed);
          break;
        case kind::fan:
          e.signal = sim::fan_noise(n, fs, seed);
          break;
        case kind::white:
          e.signal = sim::white_noise(n, seed);
          break;
        case kind::pink:
          e.signal = sim::pink_noise(n, fs, seed);
          break;
        case kind::slam:
          e.signal = slams(n, fs, seed);
          break;
        case kind::tv:
          e.signal = tv(n, fs, seed);
          break;
        default:
          break;
      }
      out.push_back(std::move(e));
    }
  return out;
}

/// The scene an example is rendered in: a fixed source 1-3 m away in a direction drawn from the seed, free field
/// or one of the set's rooms (fit: three rooms, RT60 0.25-0.5 s; eval: two others, 0.3 and 0.45 s), sensor
/// noise at 10-30 dB SNR. The signal is given as a WAV file written into tmp_dir.
inline sim::scene scene_for(const example& e, set which, int variant, double fs, const std::string& tmp_dir,
                            double snr_db = -1) {
  std::mt19937_64 rng(sim::derive_seed(e.seed, 77 + static_cast<std::uint64_t>(variant)));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  sim::scene sc;
  sc.seed = e.seed * 31 + static_cast<std::uint64_t>(variant);
  sc.duration_s = static_cast<double>(e.signal.size()) / fs;
  sc.snr_db = snr_db > 0 ? snr_db : 10 + 20 * u(rng);
  sim::source_spec src;
  src.id = 1;
  src.signal = sim::signal_kind::file;
  src.file = tmp_dir + "/example_" + std::to_string(::getpid()) + "_" + std::to_string(e.seed) + ".wav";
  sim::write_audio(src.file, e.signal, 1, fs);
  const double az = 2 * std::numbers::pi * u(rng), el = (u(rng) - 0.3) * 0.6, r = 1.0 + 2.0 * u(rng);
  src.positions.push_back({0, {r * std::cos(el) * std::cos(az), r * std::cos(el) * std::sin(az), r * std::sin(el)}});
  sc.sources.push_back(src);
  const int room = variant % (which == set::fit ? 4 : 3);  // 0: free field
  if (room > 0) {
    sc.room.enabled = true;
    if (which == set::fit) {
      const vec3 sizes[] = {{5, 4, 3}, {7, 5, 2.8}, {4, 3.5, 2.6}};
      const double rt[] = {0.3, 0.5, 0.25};
      sc.room.size_m = sizes[room - 1];
      sc.room.rt60_s = rt[room - 1];
    } else {
      const vec3 sizes[] = {{6, 4.5, 3}, {4.5, 4, 2.7}};
      const double rt[] = {0.45, 0.3};
      sc.room.size_m = sizes[room - 1];
      sc.room.rt60_s = rt[room - 1];
    }
    sc.room.array_position_m = {sc.room.size_m.x / 2, sc.room.size_m.y / 2, 1.2};
    // keep the source inside the room: at most 0.4 m from a wall
    const double lim = std::min(sc.room.size_m.x, sc.room.size_m.y) / 2 - 0.4;
    vec3& p = sc.sources[0].positions[0].position_m;
    const double d = std::hypot(p.x, p.y);
    if (d > lim) p = {p.x * lim / d, p.y * lim / d, std::clamp(p.z, -0.8, 1.0)};
  }
  return sc;
}

/// `a` and `b` at once: a's scene (scene_for) with b added 60-120 degrees away in azimuth at the same distance,
/// b_level_db relative to a (source 2). Files in tmp_dir.
inline sim::scene mixture_for(const example& a, const example& b, set which, int variant, double fs,
                              const std::string& tmp_dir, double b_level_db, double snr_db = -1) {
  sim::scene sc = scene_for(a, which, variant, fs, tmp_dir, snr_db);
  std::mt19937_64 rng(sim::derive_seed(b.seed, 991 + static_cast<std::uint64_t>(variant)));
  const double turn = (60.0 + 60.0 * std::uniform_real_distribution<double>(0.0, 1.0)(rng)) * std::numbers::pi / 180 *
                      (rng() % 2 ? 1 : -1);
  sim::source_spec src = sc.sources[0];
  src.id = 2;
  src.level_db = b_level_db;
  src.file = tmp_dir + "/example_" + std::to_string(::getpid()) + "_" + std::to_string(b.seed) + "_b.wav";
  std::vector<float> sig(a.signal.size(), 0.0f);
  for (std::size_t i = 0; i < sig.size() && !b.signal.empty(); ++i) sig[i] = b.signal[i % b.signal.size()];
  sim::write_audio(src.file, sig, 1, fs);
  const vec3 p = src.positions[0].position_m;
  src.positions[0].position_m = {p.x * std::cos(turn) - p.y * std::sin(turn),
                                 p.x * std::sin(turn) + p.y * std::cos(turn), p.z};
  sc.sources.push_back(src);
  return sc;
}

/// The features of every frame of a rendering, steered to `target` (array frame), from the frame where the
/// window is full (frames before are skipped); `active`: frames whose window holds the source (its signal's
/// energy within 30 dB of its loudest over the window).
struct frame_features {
  std::vector<std::array<float, speech_num_features>> f;
  std::vector<double> t_s;
};

inline frame_features features_of(const sim::rendering& r, const settings& s, vec3 target,
                                  const std::vector<float>& dry) {
  frame_features out;
  const int ch = r.num_channels;
  stft tr(ch, s.frame_samples);
  spectra sp(ch, s.frame_samples / 2 + 1);
  audio_frame fr(ch, s.frame_samples);
  speech_features feats(s.sample_rate_hz, s.frame_samples, s.hop_samples);
  const delay_model model(s);
  const int kb = feats.bin_begin(), ke = feats.bin_end(), w = ke - kb;
  std::vector<cfloat> bins(static_cast<std::size_t>(ch * w));
  std::vector<float> power(static_cast<std::size_t>(w));
  const std::size_t frames = r.interleaved.size() / static_cast<std::size_t>(ch);
  // energy of the dry signal per hop, for "the window holds the source"
  std::vector<double> hop_db;
  for (std::size_t start = 0; start + static_cast<std::size_t>(s.frame_samples) <= frames;
       start += static_cast<std::size_t>(s.hop_samples)) {
    for (int c = 0; c < ch; ++c)
      for (int i = 0; i < s.frame_samples; ++i)
        fr.channel(c)[i] = r.interleaved[(start + static_cast<std::size_t>(i)) * ch + c];
    tr.process(fr, sp);
    for (int c = 0; c < ch; ++c)
      for (int k = 0; k < w; ++k) bins[static_cast<std::size_t>(c * w + k)] = sp.channel(c)[kb + k];
    steer_power(bins.data(), ch, kb, ke, s.frame_samples, model, target, power.data());
    feats.push(power.data());
    double e = 0;
    for (int i = 0; i < s.frame_samples && start + static_cast<std::size_t>(i) < dry.size(); ++i)
      e += static_cast<double>(dry[start + static_cast<std::size_t>(i)]) * dry[start + static_cast<std::size_t>(i)];
    hop_db.push_back(10 * std::log10(e + 1e-20));
    if (feats.size() < feats.capacity()) continue;
    double mx = -1e9, peak_all = -1e9;
    for (std::size_t j = hop_db.size() - static_cast<std::size_t>(feats.capacity()); j < hop_db.size(); ++j)
      mx = std::max(mx, hop_db[j]);
    for (double v : hop_db) peak_all = std::max(peak_all, v);
    if (mx < peak_all - 30) continue;  // the source is silent over the whole window
    std::array<float, speech_num_features> f{};
    feats.compute(f.data());
    out.f.push_back(f);
    out.t_s.push_back((static_cast<double>(start) + 0.5 * s.frame_samples) / s.sample_rate_hz);
  }
  return out;
}

/// Area under the ROC curve of scores of positives vs negatives (ties count one half).
inline double auc(const std::vector<float>& pos, const std::vector<float>& neg) {
  if (pos.empty() || neg.empty()) return 0.0;
  std::vector<float> n = neg;
  std::sort(n.begin(), n.end());
  double a = 0;
  for (float p : pos) {
    const auto lo = std::lower_bound(n.begin(), n.end(), p), hi = std::upper_bound(n.begin(), n.end(), p);
    a += static_cast<double>(lo - n.begin()) + 0.5 * static_cast<double>(hi - lo);
  }
  return a / (static_cast<double>(pos.size()) * static_cast<double>(n.size()));
}

/// Every frame's pipeline result for a rendering.
inline std::vector<frame_result> run_pipeline(const sim::rendering& r, const settings& s) {
  pipeline p(s);
  std::vector<frame_result> out;
  audio_frame fr(r.num_channels, s.frame_samples);
  const std::size_t frames = r.interleaved.size() / static_cast<std::size_t>(r.num_channels);
  std::int64_t index = 0;
  for (std::size_t start = 0; start + static_cast<std::size_t>(s.frame_samples) <= frames;
       start += static_cast<std::size_t>(s.hop_samples)) {
    for (int c = 0; c < r.num_channels; ++c)
      for (int i = 0; i < s.frame_samples; ++i)
        fr.channel(c)[i] = r.interleaved[(start + static_cast<std::size_t>(i)) * r.num_channels + c];
    fr.index = index++;
    fr.first_sample = static_cast<std::int64_t>(start);
    frame_result res;
    p.process(fr, res);
    out.push_back(res);
  }
  return out;
}

/// Mean speech over each track id's life, with its mean direction's angle to `target`.
struct track_life {
  double speech_sum = 0;
  int frames = 0;
  vec3 dir_sum;
  double mean() const { return frames ? speech_sum / frames : 0; }
};
inline std::map<std::int64_t, track_life> lives(const std::vector<frame_result>& rs) {
  std::map<std::int64_t, track_life> m;
  for (const frame_result& r : rs)
    for (int i = 0; i < r.tracks.count; ++i) {
      const track& t = r.tracks.items[static_cast<std::size_t>(i)];
      track_life& l = m[t.id];
      l.speech_sum += t.speech;
      ++l.frames;
      l.dir_sum = l.dir_sum + t.position.position * (1.0 / std::max(1e-9, t.position.distance_m));
    }
  return m;
}
inline double angle_deg(vec3 a, vec3 b) {
  const double c = dot(a, b) / std::max(1e-12, norm(a) * norm(b));
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / std::numbers::pi;
}

}  // namespace earshot::speech_data
