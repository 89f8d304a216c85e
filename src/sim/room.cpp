// SPDX-License-Identifier: MIT
// Shoebox rooms by the image-source method (Allen & Berkley 1979) and diffuse background noise
// (docs/scene.md "Rooms"). The direct path is rendered by render.cpp (exact per-sample delays); this file adds
// the reflections: per position of a source, one impulse response per microphone holding every image of order
// >= 1 as a windowed-sinc fractional delay of amplitude beta^order / r, convolved (FFT) with the part of the
// signal emitted from there; hops crossfade as the direct path does, paths in Hann-windowed blocks.
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <numbers>

#include "earshot/dsp/biquad.hpp"
#include "earshot/dsp/fft.hpp"
#include "earshot/sim/scene.hpp"
#include "sim_detail.hpp"

namespace earshot::sim {

namespace {

constexpr double hop_crossfade_s = 0.005;  // the same as render.cpp's direct path

double ramp(double u) {
  if (u <= 0.0) return 0.0;
  if (u >= 1.0) return 1.0;
  return 0.5 - 0.5 * std::cos(std::numbers::pi * u);
}

std::size_t next_pow2(std::size_t n) {
  std::size_t p = 1;
  while (p < n) p <<= 1;
  return p;
}

/// Forward and inverse plans of one size, remade when the size changes.
struct convolver {
  std::size_t n = 0;
  std::unique_ptr<real_fft> fwd;
  std::unique_ptr<inverse_real_fft> inv;
  void resize(std::size_t size) {
    if (size == n) return;
    n = size;
    fwd = std::make_unique<real_fft>(n, 1);
    inv = std::make_unique<inverse_real_fft>(n, 1);
  }
};

struct segment {
  vec3 position;          // array frame
  std::size_t lo, hi;     // samples [lo, hi) of the emission
  int key;                // impulse responses are shared between segments with the same key (>= 0)
  double centre_s = 0.0;  // path blocks: the block's centre (Hann window of +-block around it)
};

}  // namespace

double image_method_t30(vec3 L, double absorption, double max_time_s) {
  if (absorption >= 1.0) return 0.0;
  const double c = 343.0;
  const double log_beta2 = std::log(1.0 - absorption);
  // A representative pair: the receiver at the room's centre, the source 1.3 m away (the decay hardly depends on
  // where they are); the images' energies beta^(2 order) / r^2 in 1 ms bins.
  const vec3 m{L.x / 2, L.y / 2, L.z / 2};
  const vec3 s = m + vec3{std::min(1.0, L.x / 4), std::min(0.7, L.y / 4), std::min(0.3, L.z / 4)};
  const double max_dist = c * max_time_s;
  std::vector<double> bins(static_cast<std::size_t>(max_time_s * 1000.0) + 2, 0.0);
  const int nx = static_cast<int>(std::ceil(max_dist / (2.0 * L.x))) + 1;
  const int ny = static_cast<int>(std::ceil(max_dist / (2.0 * L.y))) + 1;
  const int nz = static_cast<int>(std::ceil(max_dist / (2.0 * L.z))) + 1;
  for (int ix = -nx; ix <= nx; ++ix)
    for (int qx = 0; qx <= 1; ++qx) {
      const double dx = (1 - 2 * qx) * s.x + 2.0 * ix * L.x - m.x;
      const int ox = std::abs(ix - qx) + std::abs(ix);
      for (int iy = -ny; iy <= ny; ++iy)
        for (int qy = 0; qy <= 1; ++qy) {
          const double dy = (1 - 2 * qy) * s.y + 2.0 * iy * L.y - m.y;
          const int oy = ox + std::abs(iy - qy) + std::abs(iy);
          const double dxy2 = dx * dx + dy * dy;
          if (dxy2 > max_dist * max_dist) continue;
          for (int iz = -nz; iz <= nz; ++iz)
            for (int qz = 0; qz <= 1; ++qz) {
              const double dz = (1 - 2 * qz) * s.z + 2.0 * iz * L.z - m.z;
              const double d2 = dxy2 + dz * dz;
              if (d2 > max_dist * max_dist) continue;
              const int order = oy + std::abs(iz - qz) + std::abs(iz);
              bins[static_cast<std::size_t>(std::sqrt(d2) / c * 1000.0)] += std::exp(order * log_beta2) / d2;
            }
        }
    }
  for (std::size_t i = bins.size() - 1; i-- > 0;) bins[i] += bins[i + 1];  // Schroeder integral
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int count = 0;
  for (std::size_t i = 0; i < bins.size(); ++i) {
    const double db = 10.0 * std::log10(bins[i] / bins[0]);
    if (db > -5.0) continue;
    if (db < -35.0 || !std::isfinite(db)) break;
    const double t = static_cast<double>(i) / 1000.0;
    sx += t;
    sy += db;
    sxx += t * t;
    sxy += t * db;
    ++count;
  }
  if (count < 2) return 0.0;
  const double slope = (count * sxy - sx * sy) / (count * sxx - sx * sx);
  return -60.0 / slope;
}

double room_absorption(const room_spec& room) {
  if (room.absorption > 0.0) return std::min(1.0, room.absorption);
  const vec3 L = room.size_m;
  const double volume = L.x * L.y * L.z;
  const double surface = 2.0 * (L.x * L.y + L.x * L.z + L.y * L.z);
  const double rt60 = std::max(1e-3, room.rt60_s);
  // Sabine: T = 0.161 V / (S a); Eyring: T = 0.161 V / (-S ln(1 - a)).
  const double x = 0.161 * volume / (surface * rt60);
  switch (room.rt60_formula) {
    case room_spec::formula::sabine:
      return std::clamp(x, 1e-4, 1.0);
    case room_spec::formula::eyring:
      return std::clamp(1.0 - std::exp(-x), 1e-4, 1.0);
    case room_spec::formula::image:
      break;
  }
  // The T30 of the image method (its response cut where the target decay reaches -tail_db) falls with the
  // absorption: bisection on log(absorption), starting from Eyring's value.
  const double cut = rt60 * room.tail_db / 60.0;
  double lo = std::log(1e-4), hi = 0.0;
  for (int it = 0; it < 24; ++it) {
    const double mid = 0.5 * (lo + hi);
    (image_method_t30(L, std::exp(mid), cut) > rt60 ? lo : hi) = mid;
  }
  return std::exp(0.5 * (lo + hi));
}

room_spec resolve_room(const room_spec& room) {
  room_spec r = room;
  r.absorption = room_absorption(room);
  const bool calibrated = room.absorption <= 0.0 && room.rt60_formula == room_spec::formula::image;
  if (calibrated) {
    r.decay_rt60_s = room.rt60_s;
  } else {
    // The decay of a given absorption: Eyring's estimate, lengthened until the measured T30 stops growing.
    const vec3 L = room.size_m;
    const double eyring =
        r.absorption >= 1.0
            ? 0.0
            : 0.161 * L.x * L.y * L.z / (-2.0 * (L.x * L.y + L.x * L.z + L.y * L.z) * std::log(1.0 - r.absorption));
    r.decay_rt60_s = r.absorption >= 1.0 ? 0.0 : image_method_t30(L, r.absorption, 2.0 * eyring * room.tail_db / 60.0);
  }
  return r;
}

vec3 room_point(const room_spec& room, vec3 p) {
  if (room.array_pitch_deg != 0.0 || room.array_roll_deg != 0.0)
    return pose::from_euler_deg(room.array_position_m, room.array_yaw_deg, room.array_pitch_deg, room.array_roll_deg)
        .to_world(p);
  const double yaw = room.array_yaw_deg * std::numbers::pi / 180.0;
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  return room.array_position_m + vec3{cy * p.x - sy * p.y, sy * p.x + cy * p.y, p.z};
}

std::vector<float> room_impulse_response(const room_spec& given, vec3 s, vec3 m, double fs, double c,
                                         bool include_direct) {
  const room_spec room = given.absorption > 0.0 && given.decay_rt60_s >= 0.0 ? given : resolve_room(given);
  const vec3 L = room.size_m;
  const double a = room.absorption;
  const double beta = std::sqrt(std::max(0.0, 1.0 - a));
  const double direct_m = std::max(0.01, norm(s - m));
  const double rt60 = room.decay_rt60_s;
  const double max_dist = direct_m + c * rt60 * room.tail_db / 60.0;
  const std::size_t length = static_cast<std::size_t>(std::ceil(max_dist / c * fs)) + detail::half_taps + 2;
  std::vector<float> h(length, 0.0f);
  const int max_order = room.max_order < 0 ? 1 << 20 : room.max_order;
  if (beta <= 0.0 && !include_direct) return h;
  const int nx = static_cast<int>(std::ceil(max_dist / (2.0 * L.x))) + 1;
  const int ny = static_cast<int>(std::ceil(max_dist / (2.0 * L.y))) + 1;
  const int nz = static_cast<int>(std::ceil(max_dist / (2.0 * L.z))) + 1;
  const double log_beta = beta > 0.0 ? std::log(beta) : -1e300;
  for (int ix = -nx; ix <= nx; ++ix)
    for (int qx = 0; qx <= 1; ++qx) {
      const double dx = (1 - 2 * qx) * s.x + 2.0 * ix * L.x - m.x;
      const int ox = std::abs(ix - qx) + std::abs(ix);
      if (std::abs(dx) > max_dist || ox > max_order) continue;
      for (int iy = -ny; iy <= ny; ++iy)
        for (int qy = 0; qy <= 1; ++qy) {
          const double dy = (1 - 2 * qy) * s.y + 2.0 * iy * L.y - m.y;
          const int oy = ox + std::abs(iy - qy) + std::abs(iy);
          const double dxy2 = dx * dx + dy * dy;
          if (dxy2 > max_dist * max_dist || oy > max_order) continue;
          for (int iz = -nz; iz <= nz; ++iz)
            for (int qz = 0; qz <= 1; ++qz) {
              const double dz = (1 - 2 * qz) * s.z + 2.0 * iz * L.z - m.z;
              const int order = oy + std::abs(iz - qz) + std::abs(iz);
              if (order > max_order) continue;
              if (order == 0 && !include_direct) continue;
              if (order > 0 && beta <= 0.0) continue;
              const double d2 = dxy2 + dz * dz;
              if (d2 > max_dist * max_dist) continue;
              const double d = std::max(0.01, std::sqrt(d2));
              const double amplitude = std::exp(order * log_beta) / d;
              detail::add_fractional_impulse(h, fs * d / c, amplitude);
            }
        }
    }
  if (room.highpass_hz > 0.0) {
    biquad_filter high_pass(design_biquad(biquad_kind::high_pass, room.highpass_hz, fs));
    high_pass.process(h.data(), h.size());
  }
  return h;
}

namespace detail {

void add_reflections(const scene& sc, const source_spec& src, const std::vector<float>& emission, std::size_t begin,
                     std::size_t end, const std::vector<vec3>& mics, double fs, double c,
                     std::vector<std::vector<float>>& out) {
  if (end <= begin || src.positions.empty()) return;
  const room_spec room = resolve_room(sc.room);
  std::vector<vec3> mics_room;
  for (const auto& p : mics) mics_room.push_back(room_point(room, p));
  const std::size_t num_frames = emission.size();

  // The segments of the emission and the weight of each sample in its segment.
  std::vector<segment> segments;
  auto clip = [&](double t0, double t1) {
    const auto lo =
        static_cast<std::size_t>(std::clamp(std::floor(t0 * fs), static_cast<double>(begin), static_cast<double>(end)));
    const auto hi = static_cast<std::size_t>(
        std::clamp(std::ceil(t1 * fs) + 1.0, static_cast<double>(begin), static_cast<double>(end)));
    return std::pair{lo, hi};
  };
  const std::size_t k = src.positions.size();
  const double t_end = static_cast<double>(end) / fs;
  const double cf = std::min(hop_crossfade_s, src.hop_s / 2.0);
  const double block = std::max(0.005, room.motion_block_s);
  if (src.motion == motion_kind::hop && k > 1) {
    for (std::size_t j = 0;; ++j) {
      const double b0 = src.start_s + static_cast<double>(j) * src.hop_s;
      if (b0 - cf > t_end) break;
      const auto [lo, hi] = clip(j == 0 ? 0.0 : b0 - cf / 2.0, b0 + src.hop_s + cf / 2.0);
      if (hi > lo) segments.push_back({src.positions[j % k].position_m, lo, hi, static_cast<int>(j % k)});
    }
  } else if (src.motion == motion_kind::path && k > 1) {
    const double t_begin = static_cast<double>(begin) / fs;
    for (long j = static_cast<long>(std::floor(t_begin / block)) - 1;; ++j) {
      const double tj = static_cast<double>(j) * block;
      if (tj - block > t_end) break;
      const auto [lo, hi] = clip(tj - block, tj + block);
      if (hi > lo) segments.push_back({position_at(src, tj), lo, hi, -1, tj});
    }
  } else {
    segments.push_back({src.positions.front().position_m, begin, end, 0});
  }
  auto weight = [&](std::size_t si, double t) {
    if (src.motion == motion_kind::hop && k > 1) {
      const double b0 = src.start_s + static_cast<double>(si) * src.hop_s;
      const double b1 = b0 + src.hop_s;
      const double left = si == 0 ? 1.0 : ramp((t - b0 + cf / 2.0) / cf);
      return left * (1.0 - ramp((t - b1 + cf / 2.0) / cf));
    }
    return 1.0;
  };

  std::map<int, std::vector<std::vector<float>>> cached;
  convolver conv;
  std::vector<float> x;
  for (std::size_t si = 0; si < segments.size(); ++si) {
    const segment& seg = segments[si];
    std::vector<std::vector<float>> computed;
    const std::vector<std::vector<float>>* rirs = nullptr;
    if (seg.key >= 0 && cached.count(seg.key)) {
      rirs = &cached[seg.key];
    } else {
      const vec3 s_room = room_point(room, seg.position);
      for (const auto& m : mics_room) computed.push_back(room_impulse_response(room, s_room, m, fs, c, false));
      if (seg.key >= 0) {
        cached[seg.key] = std::move(computed);
        rirs = &cached[seg.key];
      } else {
        rirs = &computed;
      }
    }
    std::size_t rir_len = 0;
    for (const auto& h : *rirs) rir_len = std::max(rir_len, h.size());
    const std::size_t len = seg.hi - seg.lo;
    conv.resize(next_pow2(len + rir_len));
    const std::size_t n = conv.n;
    const std::size_t bins = n / 2 + 1;

    // The weighted part of the emission and its spectrum.
    x.assign(len, 0.0f);
    const bool is_path = src.motion == motion_kind::path && k > 1;
    for (std::size_t i = 0; i < len; ++i) {
      const double t = static_cast<double>(seg.lo + i) / fs;
      double w = 1.0;
      if (is_path) {
        const double u = (t - seg.centre_s) / block;
        w = std::abs(u) >= 1.0 ? 0.0 : std::pow(std::cos(std::numbers::pi * u / 2.0), 2);
      } else {
        w = weight(si, t);
      }
      x[i] = static_cast<float>(w * emission[seg.lo + i]);
    }
    std::fill(conv.fwd->input(), conv.fwd->input() + n, 0.0f);
    std::copy(x.begin(), x.end(), conv.fwd->input());
    conv.fwd->execute();
    std::vector<cfloat> spectrum(conv.fwd->output(), conv.fwd->output() + bins);
    const float scale = 1.0f / static_cast<float>(n);
    for (std::size_t mi = 0; mi < mics.size(); ++mi) {
      const auto& h = (*rirs)[mi];
      std::fill(conv.fwd->input(), conv.fwd->input() + n, 0.0f);
      std::copy(h.begin(), h.end(), conv.fwd->input());
      conv.fwd->execute();
      for (std::size_t b = 0; b < bins; ++b) conv.inv->input()[b] = conv.fwd->output()[b] * spectrum[b] * scale;
      conv.inv->execute();
      const std::size_t count = std::min(len + h.size(), num_frames - seg.lo);
      float* dst = out[mi].data() + seg.lo;
      const float* y = conv.inv->output();
      for (std::size_t i = 0; i < count; ++i) dst[i] += y[i];
    }
  }
}

std::vector<std::vector<float>> diffuse_noise(const scene& sc, const std::vector<vec3>& mics, double fs, double c,
                                              std::size_t num_frames) {
  const std::size_t num_mics = mics.size();
  std::vector<std::vector<float>> out(num_mics, std::vector<float>(num_frames, 0.0f));
  const int count = std::max(1, sc.diffuse.num_directions);
  const std::size_t n = next_pow2(num_frames + 64);
  const std::size_t bins = n / 2 + 1;
  real_fft fwd(n, 1);
  inverse_real_fft inv(n, 1);
  std::vector<std::vector<cfloat>> acc(num_mics, std::vector<cfloat>(bins, cfloat(0.0f, 0.0f)));
  double reach = 0.0;
  for (const auto& m : mics) reach = std::max(reach, norm(m));
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int d = 0; d < count; ++d) {
    // Fibonacci lattice: even coverage of the sphere.
    const double z = 1.0 - (2.0 * d + 1.0) / count;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const vec3 u{r * std::cos(golden * d), r * std::sin(golden * d), z};
    const std::uint64_t seed = derive_seed(sc.seed, 2000 + static_cast<std::uint64_t>(d));
    std::vector<float> sig = sc.diffuse.signal == signal_kind::white ? white_noise(n, seed)
                             : sc.diffuse.signal == signal_kind::fan ? fan_noise(n, fs, seed)
                                                                     : pink_noise(n, fs, seed);
    std::copy(sig.begin(), sig.end(), fwd.input());
    fwd.execute();
    for (std::size_t m = 0; m < num_mics; ++m) {
      // A plane wave from direction u reaches microphone m (u . m) / c earlier than the centre.
      const double delay = fs * (reach - dot(u, mics[m])) / c;
      const double w = -2.0 * std::numbers::pi * delay / static_cast<double>(n);
      for (std::size_t b = 0; b < bins; ++b) {
        const double ph = w * static_cast<double>(b);
        acc[m][b] += fwd.output()[b] * cfloat(static_cast<float>(std::cos(ph)), static_cast<float>(std::sin(ph)));
      }
    }
  }
  const float scale = 1.0f / (static_cast<float>(n) * std::sqrt(static_cast<float>(count)));
  for (std::size_t m = 0; m < num_mics; ++m) {
    for (std::size_t b = 0; b < bins; ++b) inv.input()[b] = acc[m][b] * scale;
    inv.execute();
    std::copy(inv.output(), inv.output() + num_frames, out[m].begin());
  }
  return out;
}

}  // namespace detail

}  // namespace earshot::sim
