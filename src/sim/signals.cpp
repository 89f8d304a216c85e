// SPDX-License-Identifier: MIT
// Source signals of the simulator: seeded white and pink noise, the deterministic speech-like signal, the
// energy-based activity detector used for the truth, and reading the first channel of an audio file.
#include <samplerate.h>
#include <sndfile.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <numbers>
#include <random>

#include "earshot/core/error.hpp"
#include "earshot/dsp/biquad.hpp"
#include "earshot/sim/scene.hpp"

namespace earshot::sim {

namespace {

constexpr double two_pi = 2.0 * std::numbers::pi;

/// Uniform and Gaussian variates from raw mt19937_64 bits, so that a seed gives the same signal with every
/// standard library (the std distributions are implementation-defined).
class rng {
 public:
  explicit rng(std::uint64_t seed) : engine_(seed) {}
  /// [0, 1)
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// An integer in [lo, hi].
  int integer(int lo, int hi) {
    return lo + static_cast<int>(std::floor(uniform() * static_cast<double>(hi - lo + 1)));
  }
  bool chance(double p) { return uniform() < p; }
  double gaussian() {
    // Marsaglia's polar method: two variates per accepted pair, no trigonometry.
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u = 0.0, v = 0.0, s = 0.0;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

void normalize_rms(std::vector<float>& x) {
  double sum = 0.0;
  for (float v : x) sum += static_cast<double>(v) * v;
  if (sum <= 0.0) return;
  const double g = 1.0 / std::sqrt(sum / static_cast<double>(x.size()));
  for (float& v : x) v = static_cast<float>(v * g);
}

/// Two-pole resonator (Klatt 1980): unity gain at DC, peak at freq_hz with the given bandwidth.
struct resonator {
  double a = 1.0, b = 0.0, c = 0.0, y1 = 0.0, y2 = 0.0;
  void set(double freq_hz, double bandwidth_hz, double fs) {
    const double r = std::exp(-std::numbers::pi * bandwidth_hz / fs);
    c = -r * r;
    b = 2.0 * r * std::cos(two_pi * freq_hz / fs);
    a = 1.0 - b - c;
  }
  double step(double x) {
    const double y = a * x + b * y1 + c * y2;
    y2 = y1;
    y1 = y;
    return y;
  }
};

/// Second-order Butterworth high-pass or low-pass (dsp/biquad.hpp); set() keeps the state.
struct biquad {
  biquad_filter f;
  void set(double cutoff_hz, double fs, bool high) {
    f.set(design_biquad(high ? biquad_kind::high_pass : biquad_kind::low_pass, cutoff_hz, fs));
  }
  double step(double x) { return f.step(x); }
};

/// Raised-cosine ramp: 0 at u <= 0, 1 at u >= 1.
double ramp(double u) {
  if (u <= 0.0) return 0.0;
  if (u >= 1.0) return 1.0;
  return 0.5 - 0.5 * std::cos(std::numbers::pi * u);
}

struct vowel {
  std::array<double, 4> formant_hz;
};

// Formants of a few vowels (adult male averages after Peterson & Barney 1952, F4 added).
constexpr std::array<vowel, 8> vowels{{
    {{730, 1090, 2440, 3400}},  // a
    {{530, 1840, 2480, 3500}},  // e
    {{270, 2290, 3010, 3700}},  // i
    {{570, 840, 2410, 3300}},   // o
    {{300, 870, 2240, 3300}},   // u
    {{660, 1720, 2410, 3400}},  // ae
    {{640, 1190, 2390, 3350}},  // uh
    {{390, 1990, 2550, 3600}},  // ih
}};
constexpr std::array<double, 4> formant_bandwidth_hz{80, 100, 140, 200};

struct voiced_segment {
  std::size_t begin = 0, end = 0;
  int vowel = 0;
  double f0_begin_hz = 120, f0_end_hz = 120, gain = 1.0;
};

struct fricative_segment {
  std::size_t begin = 0, end = 0;
  double cutoff_hz = 4000, gain = 1.0;
};

}  // namespace

std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) noexcept {
  // splitmix64 of the pair.
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::vector<float> white_noise(std::size_t num_samples, std::uint64_t seed) {
  rng r(seed);
  std::vector<float> x(num_samples);
  for (float& v : x) v = static_cast<float>(r.gaussian());
  return x;
}

std::vector<float> pink_noise(std::size_t num_samples, double sample_rate_hz, std::uint64_t seed) {
  // Voss-McCartney: row j is redrawn every 2^(j+1) samples (at the samples whose index has j trailing zeros), and
  // a fresh white value is added per sample; each row adds one octave of 1/f power. Rows down to about 20 Hz.
  rng r(seed);
  const int num_rows = std::clamp(static_cast<int>(std::floor(std::log2(sample_rate_hz / 20.0))), 1, 30);
  std::vector<double> rows(static_cast<std::size_t>(num_rows));
  double sum = 0.0;
  for (double& v : rows) {
    v = r.gaussian();
    sum += v;
  }
  std::vector<float> x(num_samples);
  for (std::size_t n = 0; n < num_samples; ++n) {
    const std::uint64_t k = n + 1;
    const int j = std::countr_zero(k);
    if (j < num_rows) {
      const double fresh = r.gaussian();
      sum += fresh - rows[static_cast<std::size_t>(j)];
      rows[static_cast<std::size_t>(j)] = fresh;
    }
    x[n] = static_cast<float>(sum + r.gaussian());
  }
  // Remove the mean so that the slowest rows do not leave an offset, then normalise.
  double mean = 0.0;
  for (float v : x) mean += v;
  if (num_samples > 0) mean /= static_cast<double>(num_samples);
  for (float& v : x) v = static_cast<float>(v - mean);
  normalize_rms(x);
  return x;
}

std::vector<float> fan_noise(std::size_t num_samples, double sample_rate_hz, std::uint64_t seed) {
  // Broadband part: pink noise through a second-order Butterworth low-pass (bilinear transform, 2 kHz), the
  // rushing of the air; tonal part: the blade-pass frequency (100 Hz) and harmonics, random phases.
  std::vector<float> x = pink_noise(num_samples, sample_rate_hz, derive_seed(seed, 1));
  const double fc = std::min(2000.0, 0.4 * sample_rate_hz);
  biquad_filter low_pass(design_biquad(biquad_kind::low_pass, fc, sample_rate_hz));
  low_pass.process(x.data(), x.size());
  normalize_rms(x);
  rng r(derive_seed(seed, 2));
  const double tonal_rms = std::pow(10.0, -6.0 / 20.0);
  double sum_sq = 0.0;
  for (int h = 1; h <= 6; ++h) sum_sq += 1.0 / (h * h);
  const double a0 = tonal_rms * std::numbers::sqrt2 / std::sqrt(sum_sq);
  for (int h = 1; h <= 6; ++h) {
    const double f = 100.0 * h;
    if (f >= sample_rate_hz / 2.0) break;
    const double phase = 2.0 * std::numbers::pi * r.uniform();
    const double w = 2.0 * std::numbers::pi * f / sample_rate_hz;
    for (std::size_t n = 0; n < num_samples; ++n)
      x[n] += static_cast<float>(a0 / h * std::sin(w * static_cast<double>(n) + phase));
  }
  normalize_rms(x);
  return x;
}

namespace {
constexpr double slam_attack_s = 0.001;
}  // namespace

double slam_active_s(double decay_s) noexcept { return slam_attack_s + decay_s * 40.0 / 60.0; }

std::vector<float> slam_burst(std::size_t num_samples, double sample_rate_hz, double decay_s, std::uint64_t seed) {
  // A door slam: the impact excites the panel and the frame broadly (a noise burst whose spectrum falls above
  // about 1.5 kHz, as a heavy panel's does) and rings in a few low plate modes; both decay together, 60 dB in
  // decay_s. The attack is 1 ms (raised cosine): an impact, not a click of one sample.
  const double fs = sample_rate_hz;
  std::vector<float> x(num_samples, 0.0f);
  const double tau = decay_s / std::log(1000.0);  // amplitude e-folding time: 60 dB in decay_s
  const auto length = std::min(num_samples, static_cast<std::size_t>(std::ceil((slam_attack_s + decay_s * 80.0 / 60.0) * fs)));
  rng r(seed);
  biquad_filter tilt(design_biquad(biquad_kind::low_pass, std::min(1500.0, 0.4 * fs), fs, 0.5));
  constexpr double mode_hz[3] = {95.0, 160.0, 260.0};
  constexpr double mode_gain[3] = {0.35, 0.25, 0.15};
  double mode_phase[3];
  for (double& p : mode_phase) p = two_pi * r.uniform();
  const double attack = slam_attack_s * fs;
  for (std::size_t n = 0; n < length; ++n) {
    const double t = static_cast<double>(n) / fs;
    const double env = ramp((static_cast<double>(n) + 0.5) / attack) * std::exp(-std::max(0.0, t - slam_attack_s) / tau);
    const double white = r.gaussian();
    double v = 0.5 * white + tilt.step(white) * 1.5;
    for (int k = 0; k < 3; ++k)
      if (mode_hz[k] < fs / 2.0) v += mode_gain[k] * std::numbers::sqrt2 * std::sin(two_pi * mode_hz[k] * t + mode_phase[k]);
    x[n] = static_cast<float>(env * v);
  }
  // Unit RMS over the active part (envelope within 40 dB of its peak).
  const auto active = std::min(length, static_cast<std::size_t>(std::ceil(slam_active_s(decay_s) * fs)));
  double sum = 0.0;
  for (std::size_t n = 0; n < active; ++n) sum += static_cast<double>(x[n]) * x[n];
  if (sum > 0.0) {
    const double g = 1.0 / std::sqrt(sum / static_cast<double>(active));
    for (float& v : x) v = static_cast<float>(v * g);
  }
  return x;
}

std::vector<float> speech_like(std::size_t num_samples, double sample_rate_hz, std::uint64_t seed) {
  const double fs = sample_rate_hz;
  rng r(seed);
  auto to_samples = [fs](double t_s) { return static_cast<std::size_t>(std::llround(std::max(0.0, t_s) * fs)); };

  // 1. The plan: phrases of 1-4 words, words of 1-3 syllables of 150-300 ms, 30-80 ms between words and
  //    0.3-0.8 s between phrases. A syllable is a vowel, often with a fricative onset, sometimes a fricative coda.
  std::vector<voiced_segment> voiced;
  std::vector<fricative_segment> fricatives;
  const double duration_s = static_cast<double>(num_samples) / fs;
  double t = r.uniform(0.05, 0.25);
  int last_vowel = -1;
  while (t < duration_s) {
    const int num_words = r.integer(1, 4);
    std::vector<int> syllables_per_word;
    int num_syllables = 0;
    for (int w = 0; w < num_words; ++w) {
      syllables_per_word.push_back(r.integer(1, 3));
      num_syllables += syllables_per_word.back();
    }
    // Pitch: a declining line over the phrase, with an accent on the first syllable of each word.
    const double f0_top = r.uniform(130.0, 220.0);
    const double f0_bottom = std::max(90.0, f0_top * r.uniform(0.6, 0.8));
    int syllable_index = 0;
    for (int w = 0; w < num_words; ++w) {
      for (int s = 0; s < syllables_per_word[static_cast<std::size_t>(w)]; ++s, ++syllable_index) {
        const double length = r.uniform(0.15, 0.30);
        double vowel_begin = t, vowel_end = t + length;
        const double fricative_cutoffs[] = {4500.0, 2800.0, 1600.0, 5500.0};  // s, sh, f, a sharp s
        if (r.chance(0.45)) {
          const double fl = r.uniform(0.04, 0.09);
          fricatives.push_back({to_samples(t), to_samples(t + fl + 0.01),
                                std::min(fricative_cutoffs[r.integer(0, 3)], 0.35 * fs), r.uniform(0.7, 1.0)});
          vowel_begin = t + fl;
        } else if (r.chance(0.25)) {
          const double fl = r.uniform(0.04, 0.08);
          fricatives.push_back({to_samples(vowel_end - fl - 0.01), to_samples(vowel_end),
                                std::min(fricative_cutoffs[r.integer(0, 3)], 0.35 * fs), r.uniform(0.6, 0.9)});
          vowel_end -= fl;
        }
        int v = r.integer(0, static_cast<int>(vowels.size()) - 1);
        if (v == last_vowel) v = (v + 1) % static_cast<int>(vowels.size());
        last_vowel = v;
        const double u0 = static_cast<double>(syllable_index) / num_syllables;
        const double u1 = static_cast<double>(syllable_index + 1) / num_syllables;
        const double accent = s == 0 ? r.uniform(1.05, 1.2) : r.uniform(0.95, 1.05);
        auto contour = [&](double u) { return std::clamp((f0_top + (f0_bottom - f0_top) * u) * accent, 90.0, 250.0); };
        const double gain = (syllable_index == num_syllables - 1 ? 0.6 : 1.0) * r.uniform(0.6, 1.0);
        voiced.push_back({to_samples(vowel_begin), to_samples(vowel_end), v, contour(u0), contour(u1), gain});
        t += length;
      }
      if (w + 1 < num_words) t += r.uniform(0.03, 0.08);
    }
    t += r.uniform(0.3, 0.8);
  }

  // 2. Synthesis. Voiced: a glottal pulse train (one impulse per period, -6 dB/octave tilt) through four cascaded
  //    formant resonators that glide towards each syllable's vowel, plus a little high-passed aspiration noise.
  //    Unvoiced: white noise through a second-order high-pass at the fricative's cutoff (1.6-5.5 kHz) and a
  //    low-pass at 2.2 times that (at most 11 kHz).
  std::vector<float> voiced_out(num_samples, 0.0f), fricative_out(num_samples, 0.0f), aspiration_out(num_samples, 0.0f);
  std::vector<char> speech_mask(num_samples, 0);
  std::array<resonator, 4> formants;
  std::array<double, 4> formant_hz = vowels[0].formant_hz;
  for (std::size_t i = 0; i < 4; ++i) formants[i].set(formant_hz[i], formant_bandwidth_hz[i], fs);
  biquad fricative_high, fricative_low, aspiration_filter;
  aspiration_filter.set(std::min(2000.0, 0.3 * fs), fs, true);
  double fricative_cutoff = -1.0;
  const double formant_smooth = 1.0 - std::exp(-1.0 / (0.02 * fs));  // 20 ms glide
  const double pitch_smooth = 1.0 - std::exp(-1.0 / (0.04 * fs));
  const double tilt_pole = std::exp(-two_pi * 300.0 / fs);
  double f0 = 120.0, phase = 0.0, tilt = 0.0, jitter = 1.0;
  const std::size_t attack = to_samples(0.015), release = to_samples(0.03), fricative_ramp = to_samples(0.01);
  std::size_t vi = 0, fi = 0;
  std::array<double, 4> target_hz = formant_hz;
  double target_f0 = 120.0;
  for (std::size_t n = 0; n < num_samples; ++n) {
    while (vi < voiced.size() && voiced[vi].end <= n) ++vi;
    while (fi < fricatives.size() && fricatives[fi].end <= n) ++fi;
    double voiced_gain = 0.0, fricative_gain = 0.0;
    if (vi < voiced.size() && voiced[vi].begin <= n) {
      const auto& seg = voiced[vi];
      const double len = static_cast<double>(seg.end - seg.begin);
      const double u = static_cast<double>(n - seg.begin) / std::max(1.0, len);
      target_f0 = seg.f0_begin_hz + (seg.f0_end_hz - seg.f0_begin_hz) * u;
      target_hz = vowels[static_cast<std::size_t>(seg.vowel)].formant_hz;
      voiced_gain = seg.gain * ramp(static_cast<double>(n - seg.begin) / static_cast<double>(attack)) *
                    ramp(static_cast<double>(seg.end - n) / static_cast<double>(release));
      speech_mask[n] = 1;
    }
    if (fi < fricatives.size() && fricatives[fi].begin <= n) {
      const auto& seg = fricatives[fi];
      if (seg.cutoff_hz != fricative_cutoff) {
        fricative_cutoff = seg.cutoff_hz;
        fricative_high.set(fricative_cutoff, fs, true);
        fricative_low.set(std::min({2.2 * fricative_cutoff, 11000.0, 0.42 * fs}), fs, false);
      }
      fricative_gain = seg.gain * ramp(static_cast<double>(n - seg.begin) / static_cast<double>(fricative_ramp)) *
                       ramp(static_cast<double>(seg.end - n) / static_cast<double>(fricative_ramp));
      speech_mask[n] = 1;
    }
    f0 += (target_f0 - f0) * pitch_smooth;
    for (std::size_t i = 0; i < 4; ++i) formant_hz[i] += (target_hz[i] - formant_hz[i]) * formant_smooth;
    if (n % 16 == 0) {
      for (std::size_t i = 0; i < 4; ++i)
        formants[i].set(std::min(formant_hz[i], 0.45 * fs), formant_bandwidth_hz[i], fs);
    }
    phase += f0 * jitter / fs;
    double pulse = 0.0;
    if (phase >= 1.0) {
      phase -= 1.0;
      pulse = 1.0;
      jitter = 1.0 + 0.01 * r.gaussian();
    }
    tilt = pulse + tilt_pole * tilt;
    double v = tilt;
    for (auto& f : formants) v = f.step(v);
    const double aspiration = aspiration_filter.step(r.gaussian());
    const double noise = fricative_low.step(fricative_high.step(r.gaussian()));
    voiced_out[n] = static_cast<float>(voiced_gain * v);
    aspiration_out[n] = static_cast<float>(voiced_gain * aspiration);
    fricative_out[n] = static_cast<float>(fricative_gain * noise);
  }

  // 3. Levels: vowels at unit RMS, aspiration 26 dB and fricatives 10 dB below them, then the whole at unit RMS
  //    over the speech parts.
  auto rms_where = [&](const std::vector<float>& x) {
    double sum = 0.0;
    std::size_t count = 0;
    for (std::size_t n = 0; n < num_samples; ++n)
      if (x[n] != 0.0f) {
        sum += static_cast<double>(x[n]) * x[n];
        ++count;
      }
    return count > 0 ? std::sqrt(sum / static_cast<double>(count)) : 1.0;
  };
  const double voiced_scale = 1.0 / rms_where(voiced_out);
  const double fricative_scale = 0.32 / rms_where(fricative_out);
  const double aspiration_scale = 0.05 / rms_where(aspiration_out);
  std::vector<float> out(num_samples);
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t n = 0; n < num_samples; ++n) {
    out[n] = static_cast<float>(voiced_scale * voiced_out[n] + aspiration_scale * aspiration_out[n] +
                                fricative_scale * fricative_out[n]);
    if (speech_mask[n]) {
      sum += static_cast<double>(out[n]) * out[n];
      ++count;
    }
  }
  if (count > 0 && sum > 0.0) {
    const double g = 1.0 / std::sqrt(sum / static_cast<double>(count));
    for (float& v : out) v = static_cast<float>(v * g);
  }
  return out;
}

std::vector<std::pair<double, double>> active_intervals(const std::vector<float>& x, double sample_rate_hz) {
  std::vector<std::pair<double, double>> out;
  const auto window = static_cast<std::size_t>(std::llround(0.02 * sample_rate_hz));
  const auto hop = static_cast<std::size_t>(std::llround(0.01 * sample_rate_hz));
  if (window == 0 || hop == 0 || x.empty()) return out;
  std::vector<double> energy;
  for (std::size_t begin = 0; begin < x.size(); begin += hop) {
    const std::size_t end = std::min(x.size(), begin + window);
    double e = 0.0;
    for (std::size_t n = begin; n < end; ++n) e += static_cast<double>(x[n]) * x[n];
    energy.push_back(e / static_cast<double>(window));
    if (end == x.size()) break;
  }
  std::vector<double> sorted = energy;
  const auto k = static_cast<std::size_t>(std::floor(0.95 * static_cast<double>(sorted.size() - 1)));
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end());
  double reference = sorted[k];
  if (reference <= 0.0) reference = *std::max_element(energy.begin(), energy.end());
  if (reference <= 0.0) return out;
  const double threshold = reference * 1e-4;  // -40 dB
  const double total_s = static_cast<double>(x.size()) / sample_rate_hz;
  for (std::size_t i = 0; i < energy.size(); ++i) {
    if (energy[i] <= threshold) continue;
    const double begin_s = static_cast<double>(i * hop) / sample_rate_hz;
    const double end_s = std::min(total_s, static_cast<double>(i * hop + window) / sample_rate_hz);
    if (!out.empty() && begin_s - out.back().second < 0.1) {
      out.back().second = std::max(out.back().second, end_s);
    } else {
      out.emplace_back(begin_s, end_s);
    }
  }
  return out;
}

std::vector<float> read_first_channel(const std::string& path, double sample_rate_hz) {
  auto fail = [&](const std::string& why) {
    diagnostic d;
    d.file = path;
    d.message = why;
    return input_error(std::move(d));
  };
  SF_INFO info{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (f == nullptr) throw fail(std::string("cannot open the audio file: ") + sf_strerror(nullptr));
  if (info.channels < 1 || info.frames < 1) {
    sf_close(f);
    throw fail("the audio file holds no samples");
  }
  std::vector<float> all(static_cast<std::size_t>(info.frames) * static_cast<std::size_t>(info.channels));
  const sf_count_t got = sf_readf_float(f, all.data(), info.frames);
  sf_close(f);
  if (got <= 0) throw fail("cannot read the audio file");
  std::vector<float> x(static_cast<std::size_t>(got));
  for (std::size_t n = 0; n < x.size(); ++n) x[n] = all[n * static_cast<std::size_t>(info.channels)];
  if (std::abs(static_cast<double>(info.samplerate) - sample_rate_hz) < 1e-9) return x;

  const double ratio = sample_rate_hz / static_cast<double>(info.samplerate);
  std::vector<float> y(static_cast<std::size_t>(std::ceil(static_cast<double>(x.size()) * ratio)) + 16);
  SRC_DATA data{};
  data.data_in = x.data();
  data.input_frames = static_cast<long>(x.size());
  data.data_out = y.data();
  data.output_frames = static_cast<long>(y.size());
  data.src_ratio = ratio;
  const int err = src_simple(&data, SRC_SINC_BEST_QUALITY, 1);
  if (err != 0) throw fail(std::string("cannot resample the audio file: ") + src_strerror(err));
  y.resize(static_cast<std::size_t>(data.output_frames_gen));
  return y;
}

}  // namespace earshot::sim
