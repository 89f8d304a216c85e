// SPDX-License-Identifier: MIT
#include "earshot/track/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "earshot/beam/peak.hpp"

namespace earshot {

namespace {

// Damping alpha (1/s) and excitation beta (here rad/s) of the three kinds of particle. Alphas and the stationary
// beta are ref. [6]'s; its beta of 0.2 for the moving kinds is raised to 0.3 and 0.8, which a source on a 30
// degree/s arc that turns back needs (measured: with 0.2 the track lags 20 degrees after the turn and is lost).
constexpr double kind_alpha[3] = {2.0, 0.05, 0.5};
constexpr double kind_beta[3] = {0.04, 0.3, 0.8};
// Kind of slot i: i % 5 == 0 stationary (20 %), 1-2 constant velocity (40 %), 3-4 accelerating (40 %).
constexpr std::uint8_t kind_pattern[5] = {0, 1, 1, 2, 2};

// Observation model in direction (tracker.hpp): a narrow and a wide (4 sigma) von Mises-Fisher component; the
// wide one keeps observations that the suppression of a stronger source has pulled aside. Later maxima get
// secondary_spread times sigma for the narrow one.
constexpr float uniform_share = 1e-3f;
constexpr float wide_ratio = 1.0f / 16.0f;  // kappa of the wide component over the narrow one's
constexpr float narrow_share = 0.8f;
constexpr float wide_share = 0.2f * wide_ratio;  // the wide density's peak is 1/16 of the narrow one's
constexpr float secondary_spread = 2.0f;
constexpr double min_probability = 1e-3;  // potential sources below this P_q are left out
constexpr double prune = 1e-7;            // association options below this share of the best one are left out
// Ref. [6]'s P0, the probability that a source that exists goes unobserved in a frame, and a cap on the existence:
// unobserved, its odds fall by P0 per frame, from 19 to below 1 in 11 frames (0.55 s at a 50 ms hop), so that a
// talker's pause between phrases (up to about 0.8 s) does not make the next phrase look like a new source.
constexpr double p0 = 0.75;
constexpr float max_existence = 0.95f;
// The existence's cap and the removal hold scale with the time a track's source has been observed, up to this
// (tracker.hpp, "Life of a track"): the evidence that a track is a lasting source, not a burst and its echoes.
constexpr double mature_s = 1.0;
constexpr float activity_stay = 0.9f;  // P(A^t | A^{t-1}) = P(not A^t | not A^{t-1})
constexpr double new_track_threshold = 0.5;
constexpr float tentative_drop = 0.25f;
constexpr float remove_level = 0.5f;
constexpr int max_unheard_frames = 1 << 30;  // the count saturates (years of frames)

}  // namespace

tracker::tracker(const settings& s)
    : n_(s.tracker.particles),
      q_max_(std::clamp(s.tracker.potential_sources, 1, max_potential_sources)),
      max_sources_(s.tracker.enabled ? std::clamp(s.tracker.max_sources, 1, max_tracks) : 0),
      dt_(s.hop_samples / s.sample_rate_hz),
      new_prior_(s.tracker.new_source_prior),
      confirm_frames_(std::max(1, s.tracker.confirm_frames)),
      remove_after_s_(s.tracker.remove_after_s),
      reidentify_s_(s.tracker.reidentify_s),
      cos_reidentify_(std::cos(deg_to_rad(s.tracker.reidentify_deg))),
      resample_threshold_(s.tracker.resample_threshold),
      rng_(static_cast<std::uint64_t>(s.tracker.seed)) {
  r_min_ = s.radii_m.empty() ? 0.3 : *std::min_element(s.radii_m.begin(), s.radii_m.end());
  r_max_ = s.radii_m.empty() ? 10.0 : *std::max_element(s.radii_m.begin(), s.radii_m.end());
  if (r_max_ <= r_min_) r_max_ = r_min_ * 1.5;
  rho_min_ = 1.0 / r_max_;
  rho_max_ = 1.0 / r_min_;
  const double sigma_dir = deg_to_rad(s.tracker.direction_sigma_deg);
  const double kappa = 1.0 / (sigma_dir * sigma_dir);
  const double sigma_rho = s.tracker.inverse_distance_sigma;
  sigma_dir_rad_ = static_cast<float>(sigma_dir);
  sigma_rho_ = static_cast<float>(sigma_rho);
  kappa_ = static_cast<float>(kappa);
  wide_kappa_ = kappa_ * wide_ratio;
  inv_two_var_rho_ = static_cast<float>(1.0 / (2.0 * sigma_rho * sigma_rho));
  // Peak of the model's density over the uniform density (1 / (4 pi) per steradian, uniform in 1/r).
  const double vmf_peak = kappa / (2.0 * std::numbers::pi * -std::expm1(-2.0 * kappa));
  const double rho_peak = 1.0 / (std::sqrt(2.0 * std::numbers::pi) * sigma_rho);
  peak_density_ =
      static_cast<float>((1.0 - uniform_share) * vmf_peak * rho_peak * 4.0 * std::numbers::pi * (rho_max_ - rho_min_));
  for (int k = 0; k < 3; ++k) {
    const double a = std::exp(-kind_alpha[k] * dt_);
    a_[static_cast<std::size_t>(k)] = static_cast<float>(a);
    b_[static_cast<std::size_t>(k)] = static_cast<float>(kind_beta[k] * std::sqrt(1.0 - a * a));
  }
  const auto n = static_cast<std::size_t>(n_);
  kind_.resize(n);
  for (std::size_t i = 0; i < n; ++i) kind_[i] = kind_pattern[i % 5];
  filters_.resize(static_cast<std::size_t>(max_sources_));
  for (auto& f : filters_) {
    for (auto* v : {&f.px, &f.py, &f.pz, &f.vx, &f.vy, &f.vz, &f.w, &f.ux, &f.uy, &f.uz, &f.rho}) v->assign(n, 0.0f);
    f.lik.assign(n * static_cast<std::size_t>(q_max_), 0.0f);
    f.distance = distance_average(s, r_min_, r_max_);
  }
  average_frames_ = std::max(1, s.average_frames);
  if (max_sources_ > 0) {
    scratch_.assign(6 * n, 0.0f);
    cumulative_.assign(n, 0.0);
  }
}

void tracker::spawn(filter& f, vec3 at) noexcept {
  const vec3 u0 = normalized(at);
  const double rho0 = std::clamp(1.0 / std::max(norm(at), 1e-6), rho_min_, rho_max_);
  const vec3 helper = std::abs(u0.z) < 0.9 ? vec3{0, 0, 1} : vec3{1, 0, 0};
  const vec3 e1 = normalized(cross(u0, helper)), e2 = cross(u0, e1);
  const float inv_n = 1.0f / static_cast<float>(n_);
  for (std::size_t i = 0; i < static_cast<std::size_t>(n_); ++i) {
    const double g1 = rng_.normal(), g2 = rng_.normal(), g3 = rng_.normal();
    const vec3 d = normalized(u0 + (sigma_dir_rad_ * g1) * e1 + (sigma_dir_rad_ * g2) * e2);
    const double rho = std::clamp(rho0 + sigma_rho_ * g3, rho_min_, rho_max_);
    const double r = 1.0 / rho;
    f.px[i] = static_cast<float>(r * d.x);
    f.py[i] = static_cast<float>(r * d.y);
    f.pz[i] = static_cast<float>(r * d.z);
    const double spread = kind_beta[kind_[i]] * r;
    f.vx[i] = static_cast<float>(spread * rng_.normal());
    f.vy[i] = static_cast<float>(spread * rng_.normal());
    f.vz[i] = static_cast<float>(spread * rng_.normal());
    f.ux[i] = static_cast<float>(d.x);
    f.uy[i] = static_cast<float>(d.y);
    f.uz[i] = static_cast<float>(d.z);
    f.rho[i] = static_cast<float>(rho);
    f.w[i] = inv_n;
  }
  f.used = true;
  f.confirmed = false;
  f.id = 0;
  f.observed_frames = 1;
  f.observed_s = dt_;
  f.low_s = 0;
  f.existence = 0.5f;
  f.activity = 0.5f;
  f.observed = 1.0f;
  f.heard = u0;
  f.unheard_frames = 0;
  f.distance.clear();
  f.measured = {};
  if (f.observed_frames >= confirm_frames_) confirm(f);
}

void tracker::confirm(filter& f) noexcept {
  f.confirmed = true;
  const vec3 u = direction(f);
  // The closest in angle, within reidentify_deg: a remembered track, or a confirmed one that has lost its source.
  removed_track* memory = nullptr;
  filter* lost = nullptr;
  double best_cos = cos_reidentify_;
  if (reidentify_s_ > 0) {
    for (auto& m : removed_) {
      if (m.id == 0) continue;
      const double c = dot(u, m.direction);
      if (c >= best_cos) best_cos = c, memory = &m, lost = nullptr;
    }
    for (auto& g : filters_) {
      if (!g.used || !g.confirmed || &g == &f || g.unheard_frames < f.observed_frames) continue;
      const double c = dot(u, g.heard);
      if (c >= best_cos) best_cos = c, lost = &g, memory = nullptr;
    }
  }
  if (memory != nullptr) {
    f.id = memory->id;
    memory->id = 0;
  } else if (lost != nullptr) {
    f.id = lost->id;
    lost->used = false;
  } else {
    f.id = next_id_++;
  }
}

void tracker::remember(const filter& f) noexcept {
  if (reidentify_s_ <= 0) return;
  removed_track* slot = &removed_[0];  // a free entry, or else the oldest
  for (auto& m : removed_) {
    if (m.id == 0) {
      slot = &m;
      break;
    }
    if (m.frame < slot->frame) slot = &m;
  }
  *slot = {f.id, f.heard, frame_};
}

vec3 tracker::direction(const filter& f) const noexcept {
  double dx = 0, dy = 0, dz = 0;
  for (std::size_t i = 0; i < static_cast<std::size_t>(n_); ++i) {
    dx += f.w[i] * f.ux[i];
    dy += f.w[i] * f.uy[i];
    dz += f.w[i] * f.uz[i];
  }
  return normalized(vec3{dx, dy, dz});
}

void tracker::predict(filter& f) noexcept {
  const auto dt = static_cast<float>(dt_);
  const auto r_lo = static_cast<float>(r_min_), r_hi = static_cast<float>(r_max_);
  for (std::size_t i = 0; i < static_cast<std::size_t>(n_); ++i) {
    const std::size_t k = kind_[i];
    float x = f.px[i], y = f.py[i], z = f.pz[i];
    const float r0 = std::sqrt(x * x + y * y + z * z);
    const float a = a_[k], s = b_[k] * r0;
    float vx = a * f.vx[i] + s * rng_.normal();
    float vy = a * f.vy[i] + s * rng_.normal();
    float vz = a * f.vz[i] + s * rng_.normal();
    x += dt * vx;
    y += dt * vy;
    z += dt * vz;
    float r = std::sqrt(x * x + y * y + z * z);
    float inv = r > 0.0f ? 1.0f / r : 0.0f;
    const float ux = x * inv, uy = y * inv, uz = z * inv;
    if (r < r_lo || r > r_hi) {
      // Keep the distance within the grid; the radial part of the velocity is lost at the wall.
      r = std::clamp(r, r_lo, r_hi);
      inv = 1.0f / r;
      x = ux * r;
      y = uy * r;
      z = uz * r;
      const float radial = vx * ux + vy * uy + vz * uz;
      vx -= radial * ux;
      vy -= radial * uy;
      vz -= radial * uz;
    }
    f.px[i] = x;
    f.py[i] = y;
    f.pz[i] = z;
    f.vx[i] = vx;
    f.vy[i] = vy;
    f.vz[i] = vz;
    f.ux[i] = ux;
    f.uy[i] = uy;
    f.uz[i] = uz;
    f.rho[i] = inv;
  }
}

void tracker::likelihoods(filter& f, const potential_set& obs) noexcept {
  const auto n = static_cast<std::size_t>(n_);
  for (int k = 0; k < num_obs_; ++k) {
    const vec3 o = obs.items[static_cast<std::size_t>(obs_index_[static_cast<std::size_t>(k)])].position;
    const vec3 u = normalized(o);
    const auto ox = static_cast<float>(u.x), oy = static_cast<float>(u.y), oz = static_cast<float>(u.z);
    const auto orho = static_cast<float>(std::clamp(1.0 / std::max(norm(o), 1e-6), rho_min_, rho_max_));
    // The maxima after the first are found in a map from which a stronger source was removed, and the removal
    // also cuts into their own lobes on the pairs where both sources' delays are close: their directions are
    // worse (measured: median 5 degrees, tail to 15, on two talkers) and get secondary_spread times the sigma.
    const bool first = obs_index_[static_cast<std::size_t>(k)] == 0;
    const float kappa = first ? kappa_ : kappa_ / (secondary_spread * secondary_spread);
    const float narrow = first ? narrow_share : narrow_share / (secondary_spread * secondary_spread);
    float* lik = f.lik.data() + static_cast<std::size_t>(k) * n;
    double sum = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const float c = f.ux[i] * ox + f.uy[i] * oy + f.uz[i] * oz;
      const float d = f.rho[i] - orho;
      const float g = -d * d * inv_two_var_rho_;
      const float l = peak_density_ * (narrow * std::exp(std::max(kappa * (c - 1.0f) + g, -80.0f)) +
                                       wide_share * std::exp(std::max(wide_kappa_ * (c - 1.0f) + g, -80.0f))) +
                      uniform_share;
      lik[i] = l;
      sum += static_cast<double>(f.w[i]) * l;
    }
    f.p_obs[static_cast<std::size_t>(k)] = sum;
  }
}

void tracker::enumerate(int k, double prob, std::uint32_t used) noexcept {
  if (k == num_obs_) {
    total_ += prob;
    for (int q = 0; q < num_obs_; ++q)
      marginal_[static_cast<std::size_t>(q)][static_cast<std::size_t>(choice_[static_cast<std::size_t>(q)])] += prob;
    return;
  }
  const auto kk = static_cast<std::size_t>(k);
  for (int j = 0; j < num_options_[kk]; ++j) {
    const int o = options_[kk][static_cast<std::size_t>(j)];
    std::uint32_t bit = 0;
    if (o >= 2) {
      bit = 1u << (o - 2);
      if ((used & bit) != 0) continue;
    }
    choice_[kk] = o;
    enumerate(k + 1, prob * factor_[kk][static_cast<std::size_t>(o)], used | bit);
  }
}

void tracker::associate(const potential_set& obs) noexcept {
  for (int k = 0; k < num_obs_; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    const potential_source& o = obs.items[static_cast<std::size_t>(obs_index_[kk])];
    const double pq = o.probability;
    auto& fac = factor_[kk];
    fac.fill(0.0);
    marginal_[kk].fill(0.0);
    // False detections include, for the maxima after the first, the residues of a stronger source: the share
    // 1 - novelty of P_q (track/potential.hpp). Residues may still be an observation of a tracked source.
    fac[0] = std::max(1.0 - pq * o.novelty, 1e-12);
    fac[1] = o.may_start ? pq * o.novelty * new_prior_ : 0.0;  // may_start: false for a slam's reflections
    double best = std::max(fac[0], fac[1]);
    for (int s = 0; s < max_sources_; ++s) {
      const filter& f = filters_[static_cast<std::size_t>(s)];
      if (!f.used) continue;
      const double v = pq * f.existence * f.activity * f.p_obs[kk];
      fac[static_cast<std::size_t>(2 + s)] = v;
      best = std::max(best, v);
    }
    int m = 0;
    for (int o = 0; o < 2 + max_sources_; ++o)
      if (o == 0 || fac[static_cast<std::size_t>(o)] > prune * best) options_[kk][static_cast<std::size_t>(m++)] = o;
    num_options_[kk] = m;
  }
  total_ = 0;
  enumerate(0, 1.0, 0);
  if (total_ > 0)
    for (int k = 0; k < num_obs_; ++k)
      for (auto& v : marginal_[static_cast<std::size_t>(k)]) v /= total_;
}

void tracker::update_weights(filter& f, int slot) noexcept {
  const auto n = static_cast<std::size_t>(n_);
  double pj = 0;
  std::array<float, max_potential_sources> gain{};
  for (int k = 0; k < num_obs_; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    const double pqj = marginal_[kk][static_cast<std::size_t>(2 + slot)];
    pj += pqj;
    gain[kk] = f.p_obs[kk] > 0 && pqj > 1e-9 ? static_cast<float>(pqj / f.p_obs[kk]) : 0.0f;
  }
  pj = std::clamp(pj, 0.0, 1.0);
  f.observed = static_cast<float>(pj);
  if (pj > 1e-9) {
    const auto base = static_cast<float>(1.0 - pj);
    double sum = 0;
    for (std::size_t i = 0; i < n; ++i) {
      float m = base;
      for (int k = 0; k < num_obs_; ++k) {
        const auto kk = static_cast<std::size_t>(k);
        if (gain[kk] != 0.0f) m += gain[kk] * f.lik[kk * n + i];
      }
      f.w[i] *= m;
      sum += f.w[i];
    }
    double sq = 0;
    if (sum > 0) {
      const auto inv = static_cast<float>(1.0 / sum);
      for (std::size_t i = 0; i < n; ++i) {
        f.w[i] *= inv;
        sq += static_cast<double>(f.w[i]) * f.w[i];
      }
    } else {
      for (std::size_t i = 0; i < n; ++i) f.w[i] = 1.0f / static_cast<float>(n_);
      sq = 1.0 / n_;
    }
    if (sq > 0 && 1.0 / sq < resample_threshold_ * n_) resample(f);
  }
  // Existence (eq. 23), activity (eqs. 24-25).
  const double e = f.existence;
  const double e_new = pj + (1.0 - pj) * p0 * e / (1.0 - (1.0 - p0) * e);
  if (pj > 0.5) {
    f.observed_s += dt_;
    f.heard = direction(f);
    f.unheard_frames = 0;
  } else if (f.unheard_frames < max_unheard_frames) {
    ++f.unheard_frames;
  }
  const double max_odds = max_existence / (1.0 - max_existence) * std::min(1.0, f.observed_s / mature_s);
  const double cap = std::max(static_cast<double>(remove_level), max_odds / (1.0 + max_odds));
  f.existence = static_cast<float>(std::min(e_new, cap));
  const double a_pred = f.activity;  // already predicted in process()
  const double pc = std::clamp(pj, 0.01, 0.99);
  f.activity = static_cast<float>(1.0 / (1.0 + (1.0 - a_pred) / a_pred * (1.0 - pc) / pc));
}

void tracker::resample(filter& f) noexcept {
  const auto n = static_cast<std::size_t>(n_);
  double c = 0;
  for (std::size_t i = 0; i < n; ++i) cumulative_[i] = (c += f.w[i]);
  float* s = scratch_.data();
  const double step = c / static_cast<double>(n);
  double u = rng_.uniform() * step;
  std::size_t j = 0;
  for (std::size_t i = 0; i < n; ++i, u += step) {
    while (j + 1 < n && cumulative_[j] < u) ++j;
    s[i] = f.px[j];
    s[n + i] = f.py[j];
    s[2 * n + i] = f.pz[j];
    s[3 * n + i] = f.vx[j];
    s[4 * n + i] = f.vy[j];
    s[5 * n + i] = f.vz[j];
  }
  std::copy(s, s + n, f.px.begin());
  std::copy(s + n, s + 2 * n, f.py.begin());
  std::copy(s + 2 * n, s + 3 * n, f.pz.begin());
  std::copy(s + 3 * n, s + 4 * n, f.vx.begin());
  std::copy(s + 4 * n, s + 5 * n, f.vy.begin());
  std::copy(s + 5 * n, s + 6 * n, f.vz.begin());
  std::fill(f.w.begin(), f.w.end(), 1.0f / static_cast<float>(n_));
  // Directions and distances follow the copied positions (estimate() reads them).
  for (std::size_t i = 0; i < n; ++i) {
    const float r = std::sqrt(f.px[i] * f.px[i] + f.py[i] * f.py[i] + f.pz[i] * f.pz[i]);
    const float inv = r > 0.0f ? 1.0f / r : 0.0f;
    f.ux[i] = f.px[i] * inv;
    f.uy[i] = f.py[i] * inv;
    f.uz[i] = f.pz[i] * inv;
    f.rho[i] = inv;
  }
}

void tracker::measure_distance(filter& f, int slot, const potential_set& obs) noexcept {
  int best = -1;
  double best_p = 0;
  for (int k = 0; k < num_obs_; ++k) {
    const double pqj = marginal_[static_cast<std::size_t>(k)][static_cast<std::size_t>(2 + slot)];
    if (pqj > best_p) best_p = pqj, best = k;
  }
  if (f.observed > 0.5f && best >= 0) {
    const potential_source& o = obs.items[static_cast<std::size_t>(obs_index_[static_cast<std::size_t>(best)])];
    const double sigma = o.inverse_distance_sigma > 0 ? o.inverse_distance_sigma : sigma_rho_;
    f.measured = f.distance.process(norm(o.position), sigma, true, average_frames_);
  } else {
    f.measured = f.distance.process(0.0, std::numeric_limits<double>::infinity(), false, average_frames_);
  }
}

void tracker::estimate(const filter& f, track& out) const noexcept {
  double rho = 0, vx = 0, vy = 0, vz = 0;
  for (std::size_t i = 0; i < static_cast<std::size_t>(n_); ++i) {
    const double w = f.w[i];
    rho += w * f.rho[i];
    vx += w * f.vx[i];
    vy += w * f.vy[i];
    vz += w * f.vz[i];
  }
  const double distance = rho > 0 ? 1.0 / rho : r_max_;
  out.id = f.id;
  if (f.measured.measured) {
    out.position = located_point::at(f.measured.distance_m * direction(f));
    out.distance_sigma_m = f.measured.sigma_m;
  } else {
    double var_rho = 0;  // the particles' spread in 1/r: the filter's own uncertainty of the distance
    for (std::size_t i = 0; i < static_cast<std::size_t>(n_); ++i)
      var_rho += f.w[i] * (f.rho[i] - rho) * (f.rho[i] - rho);
    out.position = located_point::at(distance * direction(f));
    out.distance_sigma_m =
        distance_sigma_from_inverse(1.0 / distance, std::sqrt(var_rho), rho_min_, rho_max_, distance);
  }
  out.velocity_m_s = {vx, vy, vz};
  out.activity = f.activity;
  out.existence = f.existence;
  out.observed = f.observed;
}

void tracker::process(const potential_set& obs, track_set& out) noexcept {
  out.count = 0;
  if (max_sources_ == 0) return;
  ++frame_;
  for (auto& m : removed_)
    if (m.id != 0 && static_cast<double>(frame_ - m.frame) * dt_ > reidentify_s_ + 1e-9) m.id = 0;
  num_obs_ = 0;
  const int count = std::min(obs.count, q_max_);
  for (int q = 0; q < count; ++q)
    if (obs.items[static_cast<std::size_t>(q)].probability >= min_probability)
      obs_index_[static_cast<std::size_t>(num_obs_++)] = q;

  for (auto& f : filters_) {
    if (!f.used) continue;
    predict(f);
    likelihoods(f, obs);
    // Activity prediction: P(A^t | O^{t-1}).
    f.activity = activity_stay * f.activity + (1.0f - activity_stay) * (1.0f - f.activity);
  }
  associate(obs);

  for (int s = 0; s < max_sources_; ++s) {
    filter& f = filters_[static_cast<std::size_t>(s)];
    if (!f.used) continue;
    update_weights(f, s);
    measure_distance(f, s, obs);
    if (!f.confirmed) {
      if (f.observed > 0.5f && ++f.observed_frames >= confirm_frames_) {
        confirm(f);
      } else if (f.existence < tentative_drop) {
        f.used = false;
      }
    } else {
      f.low_s = f.existence < remove_level ? f.low_s + dt_ : 0.0;
      const double hold = remove_after_s_ * std::min(1.0, f.observed_s / mature_s);
      if (f.low_s >= hold - 1e-9) {
        remember(f);
        f.used = false;
      }
    }
  }

  // New sources.
  for (int k = 0; k < num_obs_; ++k) {
    if (marginal_[static_cast<std::size_t>(k)][1] <= new_track_threshold) continue;
    for (auto& f : filters_) {
      if (f.used) continue;
      spawn(f, obs.items[static_cast<std::size_t>(obs_index_[static_cast<std::size_t>(k)])].position);
      break;
    }
  }

  num_active_ = 0;
  for (const auto& f : filters_) {
    if (!f.used) continue;
    ++num_active_;
    if (!f.confirmed) continue;
    // Insert in order of id.
    int i = out.count++;
    while (i > 0 && out.items[static_cast<std::size_t>(i - 1)].id > f.id) {
      out.items[static_cast<std::size_t>(i)] = out.items[static_cast<std::size_t>(i - 1)];
      --i;
    }
    estimate(f, out.items[static_cast<std::size_t>(i)]);
  }
}

}  // namespace earshot
