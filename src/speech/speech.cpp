// SPDX-License-Identifier: MIT
#include "earshot/speech/speech.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "speech_weights.hpp"

namespace earshot {

namespace {
constexpr float tiny = 1e-12f;
constexpr float voiced_db = 4.0f;  // harmonic contrast above which a frame counts as voiced (pitch features)
constexpr float harmonics_up_to_hz = 2500.0f;
constexpr float f0_low_hz = 80.0f, f0_high_hz = 400.0f, f0_step = 1.02f;
constexpr float envelope_hz = 150.0f;  // half-width of the moving average removed before the harmonic sieve
constexpr float onset_db = 4.0f;       // rise of the total energy over one hop that counts as an onset
constexpr float pause_db = 20.0f;      // frames this far below the window's loudest count as pauses

float db(double x) noexcept { return static_cast<float>(10.0 * std::log10(x + tiny)); }
float sigmoid(float z) noexcept { return 1.0f / (1.0f + std::exp(-z)); }
}  // namespace

void steer_power(const cfloat* bins, int num_channels, int k_begin, int k_end, int frame_samples,
                 const delay_model& model, vec3 p, float* power) noexcept {
  const int n = k_end - k_begin;
  std::array<double, delay_model::max_mics> d{};
  model.delays(p, d.data());
  double d0 = d[0];
  for (int c = 1; c < num_channels; ++c) d0 = std::min(d0, d[static_cast<std::size_t>(c)]);
  for (int k = 0; k < n; ++k) power[k] = 0.0f;
  // Blocks of bins: the real and imaginary parts of the sum and the channels' power, the phasor advanced by a
  // constant rotation per bin.
  constexpr int block = 64;
  std::array<float, block> re{}, im{}, sum_sq{};
  const float inv_m = 1.0f / static_cast<float>(num_channels);
  for (int k0 = 0; k0 < n; k0 += block) {
    const int kn = std::min(block, n - k0);
    for (int j = 0; j < kn; ++j) re[static_cast<std::size_t>(j)] = im[static_cast<std::size_t>(j)] = 0.0f;
    for (int j = 0; j < kn; ++j) sum_sq[static_cast<std::size_t>(j)] = 0.0f;
    for (int c = 0; c < num_channels; ++c) {
      // The phasor at the block's first bin exactly, then advanced by a constant rotation (float, 64 steps).
      const double w = 2.0 * std::numbers::pi * (d[static_cast<std::size_t>(c)] - d0) / frame_samples;
      const cfloat step(static_cast<float>(std::cos(w)), static_cast<float>(std::sin(w)));
      const double a0 = w * (k_begin + k0);
      float pr = static_cast<float>(std::cos(a0)), pi = static_cast<float>(std::sin(a0));
      const cfloat* x = bins + static_cast<std::size_t>(c) * n + k0;
      for (int j = 0; j < kn; ++j) {
        const float xr = x[j].real(), xi = x[j].imag();
        re[static_cast<std::size_t>(j)] += xr * pr - xi * pi;
        im[static_cast<std::size_t>(j)] += xr * pi + xi * pr;
        sum_sq[static_cast<std::size_t>(j)] += xr * xr + xi * xi;
        const float t = pr * step.real() - pi * step.imag();
        pi = pr * step.imag() + pi * step.real();
        pr = t;
      }
    }
    for (int j = 0; j < kn; ++j) {
      const float a = re[static_cast<std::size_t>(j)] * inv_m, b = im[static_cast<std::size_t>(j)] * inv_m;
      const float beam = a * a + b * b;
      // Post-filter: the share of the bin's power that comes from p's direction, |Y|^2 / mean |X_m|^2 in
      // [0, 1] (1 for a bin that holds only a source at p), squared.
      const float share = std::min(1.0f, beam / (sum_sq[static_cast<std::size_t>(j)] * inv_m + tiny));
      power[k0 + j] = beam * share * share;
    }
  }
}

speech_features::speech_features(double sample_rate_hz, int frame_samples, int hop_samples)
    : bin_hz_(sample_rate_hz / frame_samples), frame_rate_hz_(sample_rate_hz / hop_samples) {
  const int nyquist = frame_samples / 2;
  k_begin_ = std::clamp(static_cast<int>(std::floor(speech_low_hz / bin_hz_)), 1, nyquist);
  k_end_ = std::clamp(static_cast<int>(std::ceil(speech_high_hz / bin_hz_)) + 1, k_begin_ + 1, nyquist + 1);
  capacity_ = std::max(4, static_cast<int>(std::lround(speech_history_s * frame_rate_hz_)));
  ring_.resize(static_cast<std::size_t>(capacity_));
  const int n = k_end_ - k_begin_;
  for (int b = 0; b <= speech_bands; ++b) {
    const double hz = 100.0 * std::pow(40.0, static_cast<double>(b) / speech_bands);
    band_edge_[static_cast<std::size_t>(b)] = std::clamp(static_cast<int>(std::lround(hz / bin_hz_)) - k_begin_, 0, n);
  }
  for (int b = 1; b <= speech_bands; ++b)  // every band at least one bin
    band_edge_[static_cast<std::size_t>(b)] =
        std::min(n, std::max(band_edge_[static_cast<std::size_t>(b)], band_edge_[static_cast<std::size_t>(b - 1)] + 1));
  smooth_half_ = std::max(2, static_cast<int>(std::lround(envelope_hz / bin_hz_)));
  db_.resize(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k)
    octave_.push_back(static_cast<float>(std::log2(std::max(1.0, (k_begin_ + k) * bin_hz_ / 100.0))));
  prefix_.resize(static_cast<std::size_t>(n) + 1);
  residual_.resize(static_cast<std::size_t>(n));
  for (float f = f0_low_hz; f <= f0_high_hz; f *= f0_step) f0s_.push_back(f);
  tap_begin_.push_back(0);
  for (float f0 : f0s_) {
    int count = 0;
    for (float h = 1; h * f0 <= harmonics_up_to_hz; h += 1) {
      ++count;
      for (const auto& [hz, sign] : {std::pair{h * f0, 1.0f}, std::pair{(h - 0.5f) * f0, -1.0f}}) {
        const double x = hz / bin_hz_ - k_begin_;
        const int i = static_cast<int>(std::floor(x));
        if (i < 0 || i + 1 >= n) continue;  // outside the analysed band: counts as 0
        taps_.push_back({i, static_cast<float>(x - i), sign});
      }
    }
    harmonics_.push_back(count);
    tap_begin_.push_back(static_cast<int>(taps_.size()));
  }
  for (int i = 0; i < capacity_; ++i) {
    cos_.push_back(static_cast<float>(std::cos(2.0 * std::numbers::pi * i / capacity_)));
    sin_.push_back(static_cast<float>(std::sin(2.0 * std::numbers::pi * i / capacity_)));
  }
}

const speech_frame& speech_features::at(int i) const noexcept {
  return ring_[static_cast<std::size_t>((head_ - count_ + i + capacity_) % capacity_)];
}

const speech_frame& speech_features::last() const noexcept { return at(std::max(0, count_ - 1)); }

void speech_features::analyse(const float* power, speech_frame& out) noexcept {
  const int n = k_end_ - k_begin_;
  double total = 0, log_sum = 0, weighted = 0;
  for (int k = 0; k < n; ++k) {
    const double pk = power[k];
    total += pk;
    const float ln = std::log(static_cast<float>(pk) + tiny);
    log_sum += ln;
    weighted += pk * octave_[static_cast<std::size_t>(k)];
    db_[static_cast<std::size_t>(k)] = ln * (10.0f / std::numbers::ln10_v<float>);
  }
  out.total_db = db(total);
  const double mean = total / n;
  out.flatness_db = static_cast<float>(10.0 * (log_sum / n - std::log(mean + tiny)) / std::numbers::ln10);
  out.centroid_oct = total > 0 ? static_cast<float>(weighted / total) : 0.0f;
  for (int b = 0; b < speech_bands; ++b) {
    double e = 0;
    const int lo = band_edge_[static_cast<std::size_t>(b)], hi = band_edge_[static_cast<std::size_t>(b + 1)];
    for (int k = lo; k < hi; ++k) e += power[k];
    out.band_db[static_cast<std::size_t>(b)] = db(e / std::max(1, hi - lo));
  }
  // Harmonic sieve on the spectrum in dB minus its envelope (a moving average): for each f0 candidate the mean
  // of the residual at the harmonics h f0 minus at the midpoints (h - 1/2) f0, harmonics up to 2.5 kHz.
  prefix_[0] = 0;
  for (int k = 0; k < n; ++k)
    prefix_[static_cast<std::size_t>(k) + 1] = prefix_[static_cast<std::size_t>(k)] + db_[static_cast<std::size_t>(k)];
  for (int k = 0; k < n; ++k) {
    const int lo = std::max(0, k - smooth_half_), hi = std::min(n, k + smooth_half_ + 1);
    const float env = (prefix_[static_cast<std::size_t>(hi)] - prefix_[static_cast<std::size_t>(lo)]) / (hi - lo);
    residual_[static_cast<std::size_t>(k)] = std::clamp(db_[static_cast<std::size_t>(k)] - env, -30.0f, 30.0f);
  }
  // The sieve's taps (precomputed: bin and interpolation weight of every h f0 and (h - 1/2) f0).
  // Four candidates at a time: four independent sums (one alone waits on each float add's latency), each over
  // its own taps in order with the same operations, so every candidate's sum is what it was one at a time; the
  // candidates are then compared in their order.
  float best = -1e9f, best_f0 = 0;
  const float* r = residual_.data();
  const std::size_t candidates = f0s_.size();
  for (std::size_t c0 = 0; c0 < candidates; c0 += 4) {
    const int m = static_cast<int>(std::min<std::size_t>(4, candidates - c0));
    float sum[4] = {0.0f, 0.0f, 0.0f, 0.0f};
    int begin[4] = {0, 0, 0, 0}, count[4] = {0, 0, 0, 0}, longest = 0;
    for (int k = 0; k < m; ++k) {
      begin[k] = tap_begin_[c0 + static_cast<std::size_t>(k)];
      count[k] = tap_begin_[c0 + static_cast<std::size_t>(k) + 1] - begin[k];
      longest = std::max(longest, count[k]);
    }
    for (int i = 0; i < longest; ++i)
      for (int k = 0; k < m; ++k) {
        if (i >= count[k]) continue;
        const tap& tp = taps_[static_cast<std::size_t>(begin[k] + i)];
        sum[k] += tp.sign * (r[tp.bin] + tp.frac * (r[tp.bin + 1] - r[tp.bin]));
      }
    for (int k = 0; k < m; ++k) {
      const std::size_t c = c0 + static_cast<std::size_t>(k);
      const float mean = harmonics_[c] > 0 ? sum[k] / static_cast<float>(harmonics_[c]) : -1e9f;
      if (mean > best) {
        best = mean;
        best_f0 = f0s_[c];
      }
    }
  }
  out.harmonicity = std::max(0.0f, best);
  out.f0_hz = best_f0;
}

void speech_features::push(const float* power) noexcept {
  analyse(power, ring_[static_cast<std::size_t>(head_)]);
  head_ = (head_ + 1) % capacity_;
  count_ = std::min(count_ + 1, capacity_);
}

void speech_features::compute(float* f) const noexcept {
  for (int i = 0; i < speech_num_features; ++i) f[i] = 0.0f;
  const int n = count_;
  if (n < 2) return;
  // 0-2: harmonic contrast (mean, standard deviation, largest); 3-4: pitch movement of voiced frames (mean
  // |change| between consecutive voiced frames and standard deviation of f0, semitones).
  double hs = 0, hs2 = 0, hmax = 0;
  double st_sum = 0, st_sum2 = 0, dst = 0;
  int voiced = 0, pairs = 0;
  double e_sum = 0, e_sum2 = 0, e_max = -1e9, flat = 0, flux = 0, c_sum = 0, c_sum2 = 0;
  int onsets = 0;
  for (int i = 0; i < n; ++i) {
    const speech_frame& fr = at(i);
    hs += fr.harmonicity;
    hs2 += static_cast<double>(fr.harmonicity) * fr.harmonicity;
    hmax = std::max(hmax, static_cast<double>(fr.harmonicity));
    if (fr.harmonicity > voiced_db) {
      const double st = 12.0 * std::log2(fr.f0_hz / 100.0);
      st_sum += st;
      st_sum2 += st * st;
      ++voiced;
      if (i > 0 && at(i - 1).harmonicity > voiced_db) {
        dst += std::min(2.0, std::abs(st - 12.0 * std::log2(at(i - 1).f0_hz / 100.0)));
        ++pairs;
      }
    }
    e_sum += fr.total_db;
    e_sum2 += static_cast<double>(fr.total_db) * fr.total_db;
    e_max = std::max(e_max, static_cast<double>(fr.total_db));
    flat += fr.flatness_db;
    c_sum += fr.centroid_oct;
    c_sum2 += static_cast<double>(fr.centroid_oct) * fr.centroid_oct;
    if (i > 0) {
      const speech_frame& pr = at(i - 1);
      double fx = 0;
      for (int b = 0; b < speech_bands; ++b)
        fx += std::abs(fr.band_db[static_cast<std::size_t>(b)] - pr.band_db[static_cast<std::size_t>(b)]);
      flux += fx / speech_bands;
      if (fr.total_db - pr.total_db > onset_db) ++onsets;
    }
  }
  auto sd = [](double s, double s2, int m) {
    return m > 1 ? std::sqrt(std::max(0.0, s2 / m - (s / m) * (s / m))) : 0.0;
  };
  f[0] = static_cast<float>(hs / n);
  f[1] = static_cast<float>(sd(hs, hs2, n));
  f[2] = static_cast<float>(hmax);
  f[3] = pairs > 0 ? static_cast<float>(dst / pairs) : 0.0f;
  f[4] = static_cast<float>(sd(st_sum, st_sum2, voiced));
  // 5-6: modulation of the band envelopes (dB) between 2 and 8 Hz: its power (dB re 1 dB^2, mean over bands)
  // and its share of all the envelopes' variation (DC aside).
  double mod = 0, all = 0;
  for (int b = 0; b < speech_bands; ++b) {
    const auto bb = static_cast<std::size_t>(b);
    double mean = 0;
    for (int i = 0; i < n; ++i) mean += at(i).band_db[bb];
    mean /= n;
    for (int i = 0; i < n; ++i) all += (at(i).band_db[bb] - mean) * (at(i).band_db[bb] - mean) / n;
    // Power of the bins j in 2-8 Hz and their mirrors (Parseval: all the bins but DC sum to the variance).
    for (int j = 1; 2 * j <= n; ++j) {
      const double hz = j * frame_rate_hz_ / n;
      if (hz < 2.0 || hz > 8.0) continue;
      double re = 0, im = 0;
      for (int i = 0; i < n; ++i) {
        const double v = at(i).band_db[bb] - mean;
        const int phase = (j * i) % n;
        if (n == capacity_) {
          re += v * cos_[static_cast<std::size_t>(phase)];
          im -= v * sin_[static_cast<std::size_t>(phase)];
        } else {
          const double a = 2.0 * std::numbers::pi * phase / n;
          re += v * std::cos(a);
          im -= v * std::sin(a);
        }
      }
      mod += (2 * j == n ? 1.0 : 2.0) * (re * re + im * im) / (static_cast<double>(n) * n);
    }
  }
  f[5] = static_cast<float>(10.0 * std::log10(mod / speech_bands + 1e-3));
  f[6] = all > 0 ? static_cast<float>(mod / all) : 0.0f;
  // 7: spectral flux (mean |change| of the band energies per hop, dB); 8: flatness (dB); 9: onsets per second;
  // 10: standard deviation of the energy (dB); 11: share of pauses; 12: standard deviation of the centroid (oct).
  f[7] = static_cast<float>(flux / (n - 1));
  f[8] = static_cast<float>(flat / n);
  f[9] = static_cast<float>(onsets * frame_rate_hz_ / n);
  f[10] = static_cast<float>(sd(e_sum, e_sum2, n));
  int pauses = 0;
  for (int i = 0; i < n; ++i)
    if (at(i).total_db < e_max - pause_db) ++pauses;
  f[11] = static_cast<float>(pauses) / static_cast<float>(n);
  f[12] = static_cast<float>(sd(c_sum, c_sum2, n));
}

float speech_logit(const float* features) noexcept {
  namespace w = speech_weights;
  static_assert(static_cast<int>(w::num_features) == speech_num_features);
  std::array<double, w::num_features> x{};
  double z = w::bias;
  for (std::size_t i = 0; i < x.size(); ++i) {
    x[i] = (features[i] - w::mean[i]) / w::scale[i];
    z += w::linear[i] * x[i];
  }
  for (std::size_t j = 0; j < w::num_hidden; ++j) {
    double a = w::hidden_bias[j];
    for (std::size_t i = 0; i < x.size(); ++i) a += w::hidden_weight[j * x.size() + i] * x[i];
    z += w::weight[j] * std::tanh(a);
  }
  return std::isfinite(z) ? static_cast<float>(std::clamp(z, -30.0, 30.0)) : -30.0f;
}

float speech_probability(const float* features) noexcept { return sigmoid(speech_logit(features)); }

speech_estimator::speech_estimator(const settings& s) : num_channels_(s.num_channels), frame_samples_(s.frame_samples) {
  const speech_features proto(s.sample_rate_hz, s.frame_samples, s.hop_samples);
  k_begin_ = proto.bin_begin();
  k_end_ = proto.bin_end();
  capacity_ = proto.capacity();
  slots_.assign(static_cast<std::size_t>(max_tracks), slot{0, false, 0.0f, proto});
  const auto width = static_cast<std::size_t>(k_end_ - k_begin_);
  past_.assign(static_cast<std::size_t>(capacity_) * static_cast<std::size_t>(num_channels_) * width, cfloat{});
  power_.resize(width);
  smoothing_ = static_cast<float>(1.0 - std::exp(-s.hop_ms / 1000.0 / speech_smoothing_s));
}

void speech_estimator::process(const spectra& in, const delay_model& model, track_set& tracks) noexcept {
  const auto width = static_cast<std::size_t>(k_end_ - k_begin_);
  const std::size_t frame_size = static_cast<std::size_t>(num_channels_) * width;
  // Keep this frame's bins (the ring's newest).
  cfloat* dst = past_.data() + static_cast<std::size_t>(past_head_) * frame_size;
  for (int c = 0; c < num_channels_; ++c) {
    const cfloat* src = in.channel(c) + k_begin_;
    std::copy(src, src + width, dst + static_cast<std::size_t>(c) * width);
  }
  past_head_ = (past_head_ + 1) % capacity_;
  past_count_ = std::min(past_count_ + 1, capacity_);
  for (slot& s : slots_) s.seen = false;
  for (int t = 0; t < tracks.count; ++t) {
    track& tr = tracks.items[static_cast<std::size_t>(t)];
    slot* mine = nullptr;
    for (slot& s : slots_)
      if (s.id == tr.id) mine = &s;
    const bool is_new = mine == nullptr;
    if (is_new) {
      for (slot& s : slots_)
        if (s.id == 0) {
          mine = &s;
          break;
        }
      if (mine == nullptr) {  // every slot held by a track of an earlier frame: take one not seen in this one
        for (slot& s : slots_)
          if (!s.seen) {
            mine = &s;
            break;
          }
      }
      mine->id = tr.id;
      mine->features.reset();
    }
    mine->seen = true;
    const vec3 p = tr.position.position;
    // A new track: its history from the frames kept (oldest first, this one last), steered to where it is now.
    const int first = is_new ? past_count_ : 1;
    for (int i = first; i >= 1; --i) {
      const int idx = (past_head_ - i + capacity_) % capacity_;
      steer_power(past_.data() + static_cast<std::size_t>(idx) * frame_size, num_channels_, k_begin_, k_end_,
                  frame_samples_, model, p, power_.data());
      mine->features.push(power_.data());
    }
    mine->features.compute(f_.data());
    const float z = speech_logit(f_.data());
    mine->logit = is_new ? z : mine->logit + smoothing_ * (z - mine->logit);
    tr.speech = sigmoid(mine->logit);
  }
  for (slot& s : slots_)
    if (!s.seen) s.id = 0;  // the track is gone: its id, if it comes back, starts afresh
}

void sector_speech(const sector_mapper& maps, const track_set& tracks, float* out) noexcept {
  const std::size_t cells = maps.values().size();
  for (std::size_t i = 0; i < cells; ++i) out[i] = 0.0f;
  for (int t = 0; t < tracks.count; ++t) {
    const track& tr = tracks.items[static_cast<std::size_t>(t)];
    int layer = 0, sector = 0, field = 0;
    maps.cell_of(tr.position.position, layer, sector, field);
    const std::size_t c = maps.cell_index(layer, sector, field);
    if (c < cells) out[c] = std::max(out[c], tr.speech);
  }
}

}  // namespace earshot
