// SPDX-License-Identifier: MIT
#include "earshot/separate/separator.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

namespace earshot {

struct separator::slot_state {
  bool used = false;
  std::int64_t id = 0;
  std::int64_t next_sample = 0;  // input sample index of this frame's output
  std::int64_t last_first = 0;   // first sample of the last frame synthesised
  std::vector<cfloat> d, w;      // nk x m: steering vector and weights (held over the frame's sub-frames)
  std::vector<cfloat> y;         // q x nk: beam output per sub-frame
  std::vector<float> gain;       // q x nk: post-filter gain per sub-frame
  std::vector<float> clean;      // nk: previous sub-frame's |G y|^2 (decision-directed SNR)
  std::vector<float> share;      // nk: the track's share of the bin among the tracks' directions
  std::vector<float> tail;       // nk: |y|^2 held and decaying as the room's reverberation does
  std::vector<float> dgain;      // nk: the beam's power gain for a diffuse field, w^H Gamma w
  std::vector<float> fit;        // nk: the fitted direct share of the beam's power
  std::vector<float> fine_p;     // fq x fnb: the beam's power in the short frames of the shares' STFT
  std::vector<float> fine_tail;  // fnb: ... held and decaying (the tail at that resolution)
  std::vector<float> fine_s;     // fnb: the shares of one short frame
  std::vector<float> fine_den;   // nk: the sum of the weights of the shares averaged into each bin
  std::vector<cfloat> r;         // nk x m x m: interference-plus-noise cross-spectra
  std::vector<float> acc;        // ns: overlap-add accumulator
  std::vector<float> out;        // this frame's output samples
  int count = 0;
  double agc_level = 0;
  float agc_gain = 1.0f;
  std::int64_t agc_hops = 0;
};

namespace {

/// Solves (A + delta I) v = b for a Hermitian positive definite A (m x m, row-major) by Cholesky; l: m x m scratch.
void solve_hpd(const cfloat* a, float delta, const cfloat* b, cfloat* v, cfloat* l, int m) noexcept {
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j <= i; ++j) {
      cfloat s = a[i * m + j];
      if (i == j) s += delta;
      for (int k = 0; k < j; ++k) s -= l[i * m + k] * std::conj(l[j * m + k]);
      if (i == j) {
        const float re = std::max(s.real(), 1e-30f);
        l[i * m + i] = std::sqrt(re);
      } else {
        l[i * m + j] = s / l[j * m + j].real();
      }
    }
  }
  for (int i = 0; i < m; ++i) {  // L z = b
    cfloat s = b[i];
    for (int k = 0; k < i; ++k) s -= l[i * m + k] * v[k];
    v[i] = s / l[i * m + i].real();
  }
  for (int i = m - 1; i >= 0; --i) {  // L^H v = z
    cfloat s = v[i];
    for (int k = i + 1; k < m; ++k) s -= std::conj(l[k * m + i]) * v[k];
    v[i] = s / l[i * m + i].real();
  }
}

/// a += rate (x x^H - a), m x m.
void average_outer(cfloat* a, const cfloat* x, std::size_t stride, int m, float rate) noexcept {
  for (int i = 0; i < m; ++i) {
    const cfloat xi = x[static_cast<std::size_t>(i) * stride];
    for (int j = 0; j < m; ++j) {
      cfloat& e = a[i * m + j];
      e += rate * (xi * std::conj(x[static_cast<std::size_t>(j) * stride]) - e);
    }
  }
}

/// Re(w^H A w), m x m.
float quadratic(const cfloat* a, const cfloat* w, int m) noexcept {
  cfloat s{};
  for (int i = 0; i < m; ++i) {
    cfloat t{};
    for (int j = 0; j < m; ++j) t += a[i * m + j] * w[j];
    s += std::conj(w[i]) * t;
  }
  return std::max(s.real(), 0.0f);
}

/// w^H x for the m channels of one bin of a sub-frame laid out channel by channel (x[i * stride]).
cfloat beam_at(const cfloat* w, const cfloat* x, std::size_t stride, int m) noexcept {
  cfloat y{};
  for (int i = 0; i < m; ++i) y += std::conj(w[i]) * x[static_cast<std::size_t>(i) * stride];
  return y;
}

/// The power of two nearest to x (at least 1).
int nearest_power_of_two(double x) noexcept {
  int p = 1;
  while (p * 2 <= x) p *= 2;
  return x - p > 2.0 * p - x ? 2 * p : p;
}

/// q short Hann windows of ns samples every hs from off, each over the long frame's window h (n samples) and the
/// inverse FFT's 1/n: what turns an inverse FFT of the long frame's spectrum into the short frames' windowed samples.
std::vector<float> short_over_long(const float* h, int n, int ns, int q, int hs, int off) {
  const auto hw = hann_window(static_cast<std::size_t>(ns));
  std::vector<float> u(static_cast<std::size_t>(q) * static_cast<std::size_t>(ns));
  for (int j = 0; j < q; ++j)
    for (int t = 0; t < ns; ++t)
      u[static_cast<std::size_t>(j * ns + t)] = static_cast<float>(
          hw[static_cast<std::size_t>(t)] / (static_cast<double>(n) * h[static_cast<std::size_t>(off + j * hs + t)]));
  return u;
}

/// One bin's shares among the used slots: each slot's power^beta against the others' powers or their held tails
/// (tail_weight x tail, where larger), then every tail held and decaying: tail = max(power, decay tail). power(b),
/// tail(b) (a float&) and share(b) (a float&) name the bin's values of slot b.
template <class Slots, class Power, class Tail, class Share>
void shares_against_tails(const Slots& slots, float beta, float tail_weight, float decay, Power power, Tail tail,
                          Share share) noexcept {
  for (const auto& a : slots) {
    if (!a->used) continue;
    const float own = std::pow(power(*a) + 1e-30f, beta);
    float others = 0;
    for (const auto& b : slots)
      if (b->used && b.get() != a.get()) others += std::pow(std::max(power(*b), tail_weight * tail(*b)) + 1e-30f, beta);
    share(*a) = own / (own + others);
  }
  for (const auto& b : slots)
    if (b->used) tail(*b) = std::max(power(*b), decay * tail(*b));
}

}  // namespace

separator::separator(const settings& s, const separate_options& o)
    : opt_(o),
      m_(s.num_channels),
      n_(s.frame_samples),
      hop_(s.hop_samples),
      fs_(s.sample_rate_hz),
      c_(s.speed_of_sound_m_s),
      mics_(s.mics_array_frame()) {
  // The separator's own STFT: ns-sample Hann frames every hs samples, q of them per pipeline hop, all inside the
  // pipeline's frame (starting at off_), so that every sub-frame is computed from one frame's samples. Without a
  // shorter frame that fits, the pipeline's own STFT (direct_).
  const auto h = hann_window(static_cast<std::size_t>(n_));
  ns_ = n_;
  hs_ = hop_;
  q_ = 1;
  off_ = 0;
  direct_ = true;
  if (o.stft_s > 0) {
    const int ns = nearest_power_of_two(o.stft_s * fs_);
    if (ns >= 16 && ns < n_) {
      int q = std::max(1, static_cast<int>(std::ceil(hop_ / (std::clamp(o.stft_hop_fraction, 0.05, 1.0) * ns))));
      while (hop_ % q != 0) ++q;
      const int hs = hop_ / q;
      const int span = hop_ - hs + ns;
      const int off = (n_ - span) / 2;
      if (span <= n_ && h[static_cast<std::size_t>(off)] > 1e-3f) {
        ns_ = ns;
        hs_ = hs;
        q_ = q;
        off_ = off;
        direct_ = false;
      }
    }
  }
  const int nb = ns_ / 2 + 1;
  k0_ = std::clamp(static_cast<int>(std::ceil(o.min_freq_hz * ns_ / fs_)), 1, nb - 1);
  k1_ = std::clamp(static_cast<int>(std::floor(o.max_freq_hz * ns_ / fs_)), k0_, nb - 1);
  nk_ = k1_ - k0_ + 1;
  preroll_ = std::max(0, static_cast<int>(std::lround(o.preroll_s * fs_ / hop_)));
  omega_.resize(static_cast<std::size_t>(nk_));
  for (int k = 0; k < nk_; ++k) omega_[static_cast<std::size_t>(k)] = 2.0 * std::numbers::pi * (k0_ + k) * fs_ / ns_;
  // Least-squares synthesis window: g = hs / sum_j hs(n + jH)^2 over the sub-frames that overlap sample n.
  const auto hw = hann_window(static_cast<std::size_t>(ns_));
  synth_.resize(static_cast<std::size_t>(ns_));
  for (int i = 0; i < ns_; ++i) {
    double den = 0;
    for (int j = i % hs_; j < ns_; j += hs_)
      den += static_cast<double>(hw[static_cast<std::size_t>(j)]) * hw[static_cast<std::size_t>(j)];
    synth_[static_cast<std::size_t>(i)] =
        den > 1e-12 ? static_cast<float>(hw[static_cast<std::size_t>(i)] / den) : 0.0f;
  }
  // Analysis: the pipeline frame's samples back from its spectra (the inverse FFT over its Hann window), each
  // sub-frame windowed by the sub-frame's Hann window: unwindow_[j x ns + t] = hw(t) / (n h(off + j hs + t)).
  const int nb_pipe = n_ / 2 + 1;
  if (!direct_) {
    recon_ = std::make_unique<inverse_real_fft>(static_cast<std::size_t>(n_), static_cast<std::size_t>(m_));
    sub_fft_ = std::make_unique<real_fft>(static_cast<std::size_t>(ns_),
                                          static_cast<std::size_t>(m_) * static_cast<std::size_t>(q_));
    unwindow_ = short_over_long(h.get(), n_, ns_, q_, hs_, off_);
  }
  // The noise reducer's presence (per pipeline bin) averaged over the pipeline bins of each sub-frame bin.
  presence_lo_.resize(static_cast<std::size_t>(nk_));
  presence_hi_.resize(static_cast<std::size_t>(nk_));
  for (int k = 0; k < nk_; ++k) {
    const double ratio = static_cast<double>(n_) / ns_;
    const double centre = (k0_ + k) * ratio;
    presence_lo_[static_cast<std::size_t>(k)] =
        std::clamp(static_cast<int>(std::ceil(centre - 0.5 * ratio)), 0, nb_pipe - 1);
    presence_hi_[static_cast<std::size_t>(k)] = std::clamp(
        std::max(presence_lo_[static_cast<std::size_t>(k)], static_cast<int>(std::ceil(centre + 0.5 * ratio)) - 1), 0,
        nb_pipe - 1);
  }
  ifft_ = std::make_unique<inverse_real_fft>(static_cast<std::size_t>(ns_), 1, true);
  const auto mm = static_cast<std::size_t>(m_) * static_cast<std::size_t>(m_);
  const auto sub_size = static_cast<std::size_t>(m_) * static_cast<std::size_t>(nk_);
  const auto frame_size = static_cast<std::size_t>(q_) * sub_size;
  const auto qnk = static_cast<std::size_t>(q_) * static_cast<std::size_t>(nk_);
  ring_.assign(static_cast<std::size_t>(preroll_ + 1) * frame_size, cfloat{});
  ring_p_.assign(static_cast<std::size_t>(preroll_ + 1) * static_cast<std::size_t>(nk_), 0.0f);
  shadow_x_.assign(frame_size, cfloat{});
  mix_r_.assign(static_cast<std::size_t>(nk_) * mm, cfloat{});
  noise_r_.assign(static_cast<std::size_t>(nk_) * mm, cfloat{});
  // The shares' own, shorter STFT (share_stft_s, with the pipeline's STFT only): fq Hann frames of fns samples
  // every fhs (about half a frame; fq fhs = the pipeline's hop) in the middle of the pipeline's frame, where its
  // window is well above 0; fine_win_ = the short window over the pipeline's (and the inverse FFT's 1/n).
  if (direct_ && o.share_stft_s > 0) {
    const int ns = nearest_power_of_two(o.share_stft_s * fs_);
    int fq = ns >= 64 && ns < n_ ? std::max(1, 2 * hop_ / ns) : 0;
    while (fq > 0 && hop_ % fq != 0) ++fq;
    const int fhs = fq > 0 ? hop_ / fq : 0, span = hop_ - fhs + ns, off = (n_ - span) / 2;
    if (fq > 0 && span <= n_ && h[static_cast<std::size_t>(off)] > 1e-3f) {
      fq_ = fq;
      fns_ = ns;
      fhs_ = fhs;
      foff_ = off;
      fnb_ = ns / 2 + 1;
      fine_inv_ = std::make_unique<inverse_real_fft>(static_cast<std::size_t>(n_), 1, true);
      fine_fft_ = std::make_unique<real_fft>(static_cast<std::size_t>(ns), static_cast<std::size_t>(fq_));
      fine_win_ = short_over_long(h.get(), n_, ns, fq_, fhs_, foff_);
      fine_decay_ = static_cast<float>(std::pow(10.0, -6.0 * fhs_ / (fs_ * std::max(o.tail_rt60_s, 1e-3))));
    }
  }
  tail_decay_ = static_cast<float>(std::pow(10.0, -6.0 * hs_ / (fs_ * std::max(o.tail_rt60_s, 1e-3))));
  rate_ = static_cast<float>(std::min(1.0, hs_ / (fs_ * std::max(o.interference_s, 1e-3))));
  for (int i = 0; i < max_tracks; ++i) {
    auto st = std::make_unique<slot_state>();
    st->d.assign(sub_size, cfloat{});
    st->w.assign(sub_size, cfloat{});
    st->y.assign(qnk, cfloat{});
    st->gain.assign(qnk, 1.0f);
    st->clean.assign(static_cast<std::size_t>(nk_), 0.0f);
    st->share.assign(static_cast<std::size_t>(nk_), 1.0f);
    st->tail.assign(static_cast<std::size_t>(nk_), 0.0f);
    st->dgain.assign(static_cast<std::size_t>(nk_), 1.0f);
    st->fit.assign(static_cast<std::size_t>(nk_), 1.0f);
    st->fine_p.assign(static_cast<std::size_t>(fq_) * static_cast<std::size_t>(fnb_), 0.0f);
    st->fine_tail.assign(static_cast<std::size_t>(fnb_), 0.0f);
    st->fine_s.assign(static_cast<std::size_t>(fnb_), 0.0f);
    st->fine_den.assign(static_cast<std::size_t>(nk_), 0.0f);
    st->r.assign(static_cast<std::size_t>(nk_) * mm, cfloat{});
    st->acc.assign(static_cast<std::size_t>(ns_), 0.0f);
    st->out.assign(static_cast<std::size_t>(preroll_ + 1) * hop_ + ns_, 0.0f);
    slots_.push_back(std::move(st));
  }
  out_.resize(max_tracks);
  chol_.assign(mm, cfloat{});
  model_.assign(mm, cfloat{});
  diffuse_.assign(static_cast<std::size_t>(nk_) * mm, 0.0f);
  for (int k = 0; k < nk_; ++k)
    for (int i = 0; i < m_; ++i)
      for (int j = 0; j < m_; ++j) {
        const double x = omega_[static_cast<std::size_t>(k)] *
                         norm(mics_[static_cast<std::size_t>(i)] - mics_[static_cast<std::size_t>(j)]) / c_;
        diffuse_[static_cast<std::size_t>(k) * mm + static_cast<std::size_t>(i * m_ + j)] =
            static_cast<float>(x < 1e-9 ? 1.0 : std::sin(x) / x);
      }
  solve_.assign(static_cast<std::size_t>(m_), cfloat{});
  if (opt_.diffuse_fit_s > 0) {
    fit_rate_ = static_cast<float>(std::min(1.0, hs_ / (fs_ * opt_.diffuse_fit_s)));
    fit_r_.assign(static_cast<std::size_t>(nk_) * mm, cfloat{});
    replay_r_.assign(static_cast<std::size_t>(nk_) * mm, cfloat{});
  }
}

separator::~separator() = default;

const cfloat* separator::ring_frame(int age) const noexcept {
  const int cap = preroll_ + 1;
  const int i = ((ring_head_ - age) % cap + cap) % cap;
  return ring_.data() + static_cast<std::size_t>(i) * q_ * m_ * nk_;
}

const float* separator::ring_presence(int age) const noexcept {
  const int cap = preroll_ + 1;
  const int i = ((ring_head_ - age) % cap + cap) % cap;
  return ring_p_.data() + static_cast<std::size_t>(i) * nk_;
}

void separator::analyse(const spectra& x, cfloat* out) const noexcept {
  const auto sub_size = static_cast<std::size_t>(m_) * static_cast<std::size_t>(nk_);
  if (direct_) {
    for (int c = 0; c < m_; ++c)
      std::memcpy(out + static_cast<std::size_t>(c) * nk_, x.channel(c) + k0_, sizeof(cfloat) * nk_);
    return;
  }
  const int nb = n_ / 2 + 1;
  cfloat* in = recon_->input();
  for (int c = 0; c < m_; ++c)
    std::memcpy(in + static_cast<std::size_t>(c) * nb, x.channel(c), sizeof(cfloat) * static_cast<std::size_t>(nb));
  recon_->execute();
  const float* t = recon_->output();
  float* sub = sub_fft_->input();
  for (int j = 0; j < q_; ++j)
    for (int c = 0; c < m_; ++c) {
      const float* src = t + static_cast<std::size_t>(c) * n_ + off_ + j * hs_;
      const float* u = unwindow_.data() + static_cast<std::size_t>(j) * ns_;
      float* d = sub + static_cast<std::size_t>(j * m_ + c) * ns_;
      for (int i = 0; i < ns_; ++i) d[i] = src[i] * u[i];
    }
  sub_fft_->execute();
  const cfloat* f = sub_fft_->output();
  const int nbs = ns_ / 2 + 1;
  for (int j = 0; j < q_; ++j)
    for (int c = 0; c < m_; ++c)
      std::memcpy(out + static_cast<std::size_t>(j) * sub_size + static_cast<std::size_t>(c) * nk_,
                  f + static_cast<std::size_t>(j * m_ + c) * nbs + k0_, sizeof(cfloat) * nk_);
}

void separator::steer(slot_state& st, vec3 p) noexcept {
  const double c = c_;
  const double r0 = norm(p);
  for (int mi = 0; mi < m_; ++mi) {
    const double dt = (norm(p - mics_[static_cast<std::size_t>(mi)]) - r0) / c;
    for (int k = 0; k < nk_; ++k) {
      const double ph = -omega_[static_cast<std::size_t>(k)] * dt;
      st.d[static_cast<std::size_t>(k) * m_ + mi] =
          cfloat(static_cast<float>(std::cos(ph)), static_cast<float>(std::sin(ph)));
    }
  }
}

void separator::weights(slot_state& st) noexcept {
  const auto mm = static_cast<std::size_t>(m_) * m_;
  const float inv_m = 1.0f / static_cast<float>(m_);
  for (int k = 0; k < nk_; ++k) {
    const cfloat* d = st.d.data() + static_cast<std::size_t>(k) * m_;
    cfloat* w = st.w.data() + static_cast<std::size_t>(k) * m_;
    if (opt_.method != separate_method::mvdr) {
      for (int i = 0; i < m_; ++i) w[i] = d[i] * inv_m;
      continue;
    }
    const cfloat* r = st.r.data() + static_cast<std::size_t>(k) * mm;
    float tr = 0, tr_mix = 0;
    for (int i = 0; i < m_; ++i) {
      tr += r[i * m_ + i].real();
      tr_mix += mix_r_[static_cast<std::size_t>(k) * mm + static_cast<std::size_t>(i) * m_ + i].real();
    }
    const float delta = opt_.loading * std::max(tr, 1e-3f * tr_mix) * inv_m + 1e-30f;
    // The learnt estimate plus a model: the other tracks' direct paths and a diffuse field, at the mixture's
    // mean power in this bin.
    const float p_mix = tr_mix * inv_m;
    const float* gam = diffuse_.data() + static_cast<std::size_t>(k) * mm;
    for (std::size_t e = 0; e < mm; ++e) model_[e] = r[e] + opt_.diffuse_weight * p_mix * gam[e];
    for (const auto& o : slots_) {
      if (!o->used || o.get() == &st) continue;
      const cfloat* db = o->d.data() + static_cast<std::size_t>(k) * m_;
      const float a = opt_.null_weight * p_mix;
      for (int i = 0; i < m_; ++i)
        for (int j = 0; j < m_; ++j) model_[static_cast<std::size_t>(i * m_ + j)] += a * db[i] * std::conj(db[j]);
    }
    solve_hpd(model_.data(), delta, d, solve_.data(), chol_.data(), m_);
    cfloat den{};
    for (int i = 0; i < m_; ++i) den += std::conj(d[i]) * solve_[static_cast<std::size_t>(i)];
    const float dr = den.real();
    if (dr > 0 && std::isfinite(dr)) {
      for (int i = 0; i < m_; ++i) w[i] = solve_[static_cast<std::size_t>(i)] / dr;
    } else {
      for (int i = 0; i < m_; ++i) w[i] = d[i] * inv_m;
    }
    const float* gd = diffuse_.data() + static_cast<std::size_t>(k) * mm;
    cfloat g{};
    for (int i = 0; i < m_; ++i)
      for (int j = 0; j < m_; ++j) g += std::conj(w[i]) * gd[i * m_ + j] * w[j];
    st.dgain[static_cast<std::size_t>(k)] = std::max(g.real(), 1e-6f);
  }
}

void separator::beam(slot_state& st, const cfloat* sub, int j) noexcept {
  cfloat* y = st.y.data() + static_cast<std::size_t>(j) * nk_;
  for (int k = 0; k < nk_; ++k) {
    const cfloat* w = st.w.data() + static_cast<std::size_t>(k) * m_;
    y[k] = beam_at(w, sub + k, static_cast<std::size_t>(nk_), m_);
  }
}

void separator::dominance(const cfloat* sub, int j) noexcept {
  const float beta = opt_.dominance_power;
  const auto base = static_cast<std::size_t>(j) * nk_;
  if (opt_.share_from_beams) {
    // A track's share against the others' beams now, or their reverberant tails (what their recent power leaves,
    // decaying as the room does) where those are larger.
    for (int k = 0; k < nk_; ++k) {
      const auto kk = static_cast<std::size_t>(k);
      shares_against_tails(
          slots_, beta, opt_.tail_weight, tail_decay_, [&](const slot_state& b) { return std::norm(b.y[base + kk]); },
          [&](slot_state& b) -> float& { return b.tail[kk]; }, [&](slot_state& b) -> float& { return b.share[kk]; });
    }
    return;
  }
  for (int k = 0; k < nk_; ++k) {
    float own = 0;
    for (int i = 0; i < m_; ++i) own += std::norm(sub[static_cast<std::size_t>(i) * nk_ + k]);
    const float norm_x = 1.0f / (static_cast<float>(m_) * own + 1e-30f);
    float sum = 0;
    for (auto& sp : slots_) {
      if (!sp->used) continue;
      const cfloat* d = sp->d.data() + static_cast<std::size_t>(k) * m_;
      const cfloat y = beam_at(d, sub + k, static_cast<std::size_t>(nk_), m_);
      const float v = std::pow(std::min(1.0f, std::norm(y) * norm_x), beta) + 1e-20f;
      sp->share[static_cast<std::size_t>(k)] = v;
      sum += v;
    }
    for (auto& sp : slots_)
      if (sp->used) sp->share[static_cast<std::size_t>(k)] /= sum;
  }
}

void separator::fine_shares() noexcept {
  // Each used beam at the shares' shorter STFT: its frame's samples back (inverse FFT over the pipeline's window),
  // fq short Hann frames, their powers; then each short bin's share per short frame (against the others' powers or
  // their tails, as in dominance()), averaged back to each pipeline bin from the short bin nearest its frequency,
  // weighted by the track's own power in that short frame (the part of the bin's energy the shares give it).
  for (auto& sp : slots_) {
    if (!sp->used) continue;
    cfloat* in = fine_inv_->input();
    for (int k = 0; k < nk_; ++k) in[k0_ + k] = sp->y[static_cast<std::size_t>(k)];
    fine_inv_->execute();
    const float* t = fine_inv_->output();
    float* sub = fine_fft_->input();
    for (int j = 0; j < fq_; ++j)
      for (int i = 0; i < fns_; ++i)
        sub[j * fns_ + i] = t[foff_ + j * fhs_ + i] * fine_win_[static_cast<std::size_t>(j * fns_ + i)];
    fine_fft_->execute();
    const cfloat* f = fine_fft_->output();
    for (int e = 0; e < fq_ * fnb_; ++e) sp->fine_p[static_cast<std::size_t>(e)] = std::norm(f[e]);
  }
  const float beta = opt_.dominance_power;
  for (auto& a : slots_)
    if (a->used) {
      std::fill(a->share.begin(), a->share.end(), 0.0f);
      std::fill(a->fine_den.begin(), a->fine_den.end(), 0.0f);
    }
  const double ratio = static_cast<double>(fns_) / n_;
  for (int j = 0; j < fq_; ++j) {
    for (int kf = 0; kf < fnb_; ++kf) {
      const auto e = static_cast<std::size_t>(j * fnb_ + kf), f = static_cast<std::size_t>(kf);
      shares_against_tails(
          slots_, beta, opt_.tail_weight, fine_decay_, [&](const slot_state& b) { return b.fine_p[e]; },
          [&](slot_state& b) -> float& { return b.fine_tail[f]; },
          [&](slot_state& b) -> float& { return b.fine_s[f]; });
    }
    for (auto& a : slots_) {
      if (!a->used) continue;
      for (int k = 0; k < nk_; ++k) {
        const int kf = std::clamp(static_cast<int>(std::lround((k0_ + k) * ratio)), 0, fnb_ - 1);
        const float wgt = a->fine_p[static_cast<std::size_t>(j * fnb_ + kf)] + 1e-30f;
        a->share[static_cast<std::size_t>(k)] += wgt * a->fine_s[static_cast<std::size_t>(kf)];
        a->fine_den[static_cast<std::size_t>(k)] += wgt;
      }
    }
  }
  for (auto& a : slots_)
    if (a->used)
      for (int k = 0; k < nk_; ++k) a->share[static_cast<std::size_t>(k)] /= a->fine_den[static_cast<std::size_t>(k)];
}

void separator::fit_psd(const cfloat* rs) noexcept {
  // Per bin: the short-time cross-spectra R fitted (least squares, Frobenius norm) by every track's direct path
  // phi_t d_t d_t^H plus a diffuse field phi_d Gamma; each beam's direct share = its own track's phi_t |w^H d_t|^2
  // over that plus the others' phi_b |w^H d_b|^2 and phi_d w^H Gamma w (what of each the beam passes).
  const auto mm = static_cast<std::size_t>(m_) * m_;
  constexpr int cap = max_tracks + 1;
  slot_state* used[max_tracks];
  int nu = 0;
  for (auto& sp : slots_)
    if (sp->used) used[nu++] = sp.get();
  const int nv = nu + 1;
  for (int k = 0; k < nk_; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    const cfloat* r = rs + kk * mm;
    const float* gam = diffuse_.data() + kk * mm;
    float a[cap][cap + 1];
    for (int i = 0; i < nu; ++i) {
      const cfloat* di = used[i]->d.data() + kk * m_;
      for (int j = 0; j < nu; ++j) {
        const cfloat* dj = used[j]->d.data() + kk * m_;
        cfloat s{};
        for (int e = 0; e < m_; ++e) s += std::conj(di[e]) * dj[e];
        a[i][j] = std::norm(s);
      }
      cfloat g{}, b{};
      for (int e = 0; e < m_; ++e)
        for (int f = 0; f < m_; ++f) {
          g += std::conj(di[e]) * gam[e * m_ + f] * di[f];
          b += std::conj(di[e]) * r[e * m_ + f] * di[f];
        }
      a[i][nu] = a[nu][i] = g.real();
      a[i][nv] = b.real();
    }
    float gg = 0, gb = 0;
    for (std::size_t e = 0; e < mm; ++e) {
      gg += gam[e] * gam[e];
      gb += gam[e] * r[e].real();
    }
    a[nu][nu] = gg;
    a[nu][nv] = gb;
    // The normal equations are symmetric positive definite: the file's Cholesky solve, regularised by 1e-3 of
    // the mean diagonal.
    cfloat sys[cap * cap], rhs[cap], sol[cap], scratch[cap * cap];
    float tr = 0;
    for (int i = 0; i < nv; ++i) {
      tr += a[i][i];
      rhs[i] = a[i][nv];
      for (int j = 0; j < nv; ++j) sys[i * nv + j] = a[i][j];
    }
    solve_hpd(sys, 1e-3f * tr / nv, rhs, sol, scratch, nv);
    float phi[cap];
    for (int i = 0; i < nv; ++i) phi[i] = sol[i].real();
    for (int i = 0; i < nv; ++i) phi[i] = std::max(phi[i], 0.0f);
    for (int i = 0; i < nu; ++i) {
      const cfloat* w = used[i]->w.data() + kk * m_;
      float others = phi[nu] * used[i]->dgain[kk];
      float own = 0;
      for (int j = 0; j < nu; ++j) {
        const cfloat* dj = used[j]->d.data() + kk * m_;
        cfloat s{};
        for (int e = 0; e < m_; ++e) s += std::conj(w[e]) * dj[e];
        if (j == i)
          own = phi[j] * std::norm(s);
        else
          others += phi[j] * std::norm(s);
      }
      used[i]->fit[kk] = own / (own + others + 1e-30f);
    }
  }
}

void separator::post(slot_state& st, int j, bool alone) noexcept {
  const auto mm = static_cast<std::size_t>(m_) * m_;
  const auto base = static_cast<std::size_t>(j) * nk_;
  for (int k = 0; k < nk_; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    const cfloat* w = st.w.data() + kk * m_;
    const float lambda = quadratic(noise_r_.data() + kk * mm, w, m_);
    const float py = std::norm(st.y[base + kk]);
    float g = 1.0f;
    if (opt_.post_filter) {
      if (lambda > 0) {
        const float xi = 0.5f * st.clean[kk] / lambda + 0.5f * std::max(py / lambda - 1.0f, 0.0f);
        g = xi / (1.0f + xi);
      }
      if (!alone) g *= st.share[kk];
      if (fit_rate_ > 0) g *= st.fit[kk];
      g = std::max(opt_.min_gain, g);
    }
    st.gain[base + kk] = g;
    st.clean[kk] = g * g * py;
  }
}

void separator::learn(slot_state& st, const cfloat* sub, const float* presence, bool alone) noexcept {
  const auto mm = static_cast<std::size_t>(m_) * m_;
  for (int k = 0; k < nk_; ++k) {
    const float share = alone ? 1.0f : st.share[static_cast<std::size_t>(k)];
    const float u = 1.0f - presence[k] * share;
    if (u > 0)
      average_outer(st.r.data() + static_cast<std::size_t>(k) * mm, sub + k, static_cast<std::size_t>(nk_), m_,
                    rate_ * u);
  }
}

void separator::synthesise(slot_state& st, int j, std::int64_t sub_first) noexcept {
  cfloat* in = ifft_->input();
  const auto base = static_cast<std::size_t>(j) * nk_;
  for (int k = 0; k < nk_; ++k)
    in[k0_ + k] = st.gain[base + static_cast<std::size_t>(k)] * st.y[base + static_cast<std::size_t>(k)];
  ifft_->execute();
  const float* t = ifft_->output();
  const float scale = 1.0f / static_cast<float>(ns_);
  for (int i = 0; i < ns_; ++i)
    st.acc[static_cast<std::size_t>(i)] += t[i] * scale * synth_[static_cast<std::size_t>(i)];
  if (st.count == 0) st.next_sample = sub_first;
  st.last_first = sub_first;
  std::memcpy(st.out.data() + st.count, st.acc.data(), sizeof(float) * static_cast<std::size_t>(hs_));
  st.count += hs_;
  std::memmove(st.acc.data(), st.acc.data() + hs_, sizeof(float) * static_cast<std::size_t>(ns_ - hs_));
  std::fill(st.acc.begin() + (ns_ - hs_), st.acc.end(), 0.0f);
}

namespace {
double hop_power(const float* x, int n) noexcept {
  double p = 0;
  for (int i = 0; i < n; ++i) p += static_cast<double>(x[i]) * x[i];
  return p / std::max(n, 1);
}
}  // namespace

void separator::level(slot_state& st, float* hop, int n) noexcept {
  if (!opt_.agc) return;
  const double p = hop_power(hop, n);
  float peak = 0;
  for (int i = 0; i < n; ++i) peak = std::max(peak, std::abs(hop[i]));
  if (p > 1e-14 && (st.agc_hops == 0 || p > 1e-3 * st.agc_level)) {
    const double a = std::max(1.0 / static_cast<double>(st.agc_hops + 1), n / (fs_ * opt_.agc_s));
    st.agc_level += a * (p - st.agc_level);
    ++st.agc_hops;
  }
  float target = st.agc_level > 0 ? static_cast<float>(opt_.target_rms / std::sqrt(st.agc_level)) : st.agc_gain;
  target = std::min(target, 1e4f);
  if (peak * target > 0.97f) target = 0.97f / peak;
  const float g0 = std::min(st.agc_hops <= 1 ? target : st.agc_gain, peak > 0 ? 0.97f / peak : 1e4f);
  for (int i = 0; i < n; ++i) {
    const float g = g0 + (target - g0) * static_cast<float>(i + 1) / static_cast<float>(n);
    hop[i] = std::clamp(hop[i] * g, -0.99f, 0.99f);
  }
  st.agc_gain = target;
}

void separator::shadow(int slot, const spectra& other, cfloat* out) const noexcept {
  const slot_state& st = *slots_[static_cast<std::size_t>(slot)];
  analyse(other, shadow_x_.data());
  const auto sub_size = static_cast<std::size_t>(m_) * static_cast<std::size_t>(nk_);
  for (int j = 0; j < q_; ++j) {
    const cfloat* sub = shadow_x_.data() + static_cast<std::size_t>(j) * sub_size;
    const auto base = static_cast<std::size_t>(j) * nk_;
    for (int k = 0; k < nk_; ++k) {
      const cfloat* w = st.w.data() + static_cast<std::size_t>(k) * m_;
      out[base + static_cast<std::size_t>(k)] =
          st.gain[base + static_cast<std::size_t>(k)] * beam_at(w, sub + k, static_cast<std::size_t>(nk_), m_);
    }
  }
}

void separator::run_frame(slot_state& st, const cfloat* frame, const float* presence,
                          std::int64_t frame_first) noexcept {
  // One frame of a track alone (its pre-roll, its first frame): weights, then each sub-frame.
  weights(st);
  const auto sub_size = static_cast<std::size_t>(m_) * static_cast<std::size_t>(nk_);
  for (int j = 0; j < q_; ++j) {
    const cfloat* sub = frame + static_cast<std::size_t>(j) * sub_size;
    beam(st, sub, j);
    if (fit_rate_ > 0) {
      for (int k = 0; k < nk_; ++k)
        average_outer(replay_r_.data() + static_cast<std::size_t>(k) * m_ * m_, sub + k, static_cast<std::size_t>(nk_),
                      m_, fit_rate_);
      fit_psd(replay_r_.data());
    }
    post(st, j, true);
    learn(st, sub, presence, true);
    synthesise(st, j, frame_first + off_ + static_cast<std::int64_t>(j) * hs_);
  }
}

void separator::start_level(slot_state& st) noexcept {
  // A new track's first output (the pre-roll and its first frame) at one gain, from the level of its loudest hops
  // (those within 10 dB of the loudest): the pre-roll is mostly the quiet before the talker's onset, and a level
  // learnt from it would lift that noise to the talker's level.
  if (!opt_.agc || st.count <= 0) return;
  const int hops = std::max(1, st.count / hop_);
  double loudest = 0;
  for (int h = 0; h < hops; ++h) loudest = std::max(loudest, hop_power(st.out.data() + h * hop_, hop_));
  double sum = 0;
  int counted = 0;
  for (int h = 0; h < hops; ++h) {
    const double p = hop_power(st.out.data() + h * hop_, hop_);
    if (p >= 0.1 * loudest) {
      sum += p;
      ++counted;
    }
  }
  if (loudest <= 1e-14) return;
  st.agc_level = sum / counted;
  st.agc_hops = counted;
  float peak = 0;
  for (int i = 0; i < st.count; ++i) peak = std::max(peak, std::abs(st.out[static_cast<std::size_t>(i)]));
  float g = std::min(static_cast<float>(opt_.target_rms / std::sqrt(st.agc_level)), 1e4f);
  if (peak * g > 0.97f) g = 0.97f / peak;
  for (int i = 0; i < st.count; ++i)
    st.out[static_cast<std::size_t>(i)] = std::clamp(st.out[static_cast<std::size_t>(i)] * g, -0.99f, 0.99f);
  st.agc_gain = g;
}

void separator::process(const spectra& x, const track_set& tracks, std::int64_t first_sample) noexcept {
  // The ring of recent frames (the sub-frames' band bins) and the mixture's and the noise's running cross-spectra.
  const int cap = preroll_ + 1;
  ring_head_ = (ring_head_ + 1) % cap;
  ring_count_ = std::min(ring_count_ + 1, cap);
  const auto sub_size = static_cast<std::size_t>(m_) * static_cast<std::size_t>(nk_);
  cfloat* f = ring_.data() + static_cast<std::size_t>(ring_head_) * q_ * sub_size;
  float* pr = ring_p_.data() + static_cast<std::size_t>(ring_head_) * nk_;
  analyse(x, f);
  for (int k = 0; k < nk_; ++k) {
    const int lo = presence_lo_[static_cast<std::size_t>(k)], hi = presence_hi_[static_cast<std::size_t>(k)];
    float sum = 0;
    for (int b = lo; b <= hi; ++b) sum += x.presence[static_cast<std::size_t>(b)];
    pr[k] = sum / static_cast<float>(hi - lo + 1);
  }
  const auto mm = static_cast<std::size_t>(m_) * m_;
  for (int j = 0; j < q_; ++j) {
    const cfloat* sub = f + static_cast<std::size_t>(j) * sub_size;
    for (int k = 0; k < nk_; ++k) {
      average_outer(mix_r_.data() + k * mm, sub + k, static_cast<std::size_t>(nk_), m_, rate_);
      if (fit_rate_ > 0) average_outer(fit_r_.data() + k * mm, sub + k, static_cast<std::size_t>(nk_), m_, fit_rate_);
      if (pr[k] < 1.0f)
        average_outer(noise_r_.data() + k * mm, sub + k, static_cast<std::size_t>(nk_), m_, rate_ * (1.0f - pr[k]));
    }
  }

  auto find = [&](std::int64_t id) -> const track* {
    for (int i = 0; i < tracks.count; ++i)
      if (tracks.items[static_cast<std::size_t>(i)].id == id) return &tracks.items[static_cast<std::size_t>(i)];
    return nullptr;
  };
  // Ended tracks: emit the overlap-add tail.
  for (int s = 0; s < max_tracks; ++s) {
    slot_state& st = *slots_[static_cast<std::size_t>(s)];
    separated_stream& o = out_[static_cast<std::size_t>(s)];
    o = separated_stream{};
    st.count = 0;
    if (!st.used || find(st.id) != nullptr) continue;
    const int tail = ns_ - hs_;
    std::memcpy(st.out.data(), st.acc.data(), sizeof(float) * static_cast<std::size_t>(tail));
    level(st, st.out.data(), tail);
    st.used = false;
    o = {st.id, st.last_first + hs_, st.out.data(), tail, false, true};
  }
  // Continuing tracks: the weights once per frame (the steering held over its sub-frames), then per sub-frame every
  // beam first (the post-filter and the interference estimates compare them).
  int num_used = 0;
  for (auto& sp : slots_)
    if (sp->used) {
      steer(*sp, find(sp->id)->position.position);
      ++num_used;
    }
  for (auto& sp : slots_)
    if (sp->used) weights(*sp);
  const bool alone = num_used < 2;
  for (int j = 0; j < q_; ++j) {
    const cfloat* sub = f + static_cast<std::size_t>(j) * sub_size;
    for (auto& sp : slots_)
      if (sp->used) beam(*sp, sub, j);
    if (!alone && fq_ > 0)
      fine_shares();
    else if (!alone)
      dominance(sub, j);
    if (fit_rate_ > 0) fit_psd(fit_r_.data());
    for (auto& sp : slots_)
      if (sp->used) post(*sp, j, alone);
    for (auto& sp : slots_)
      if (sp->used) learn(*sp, sub, pr, alone);
    for (auto& sp : slots_)
      if (sp->used) synthesise(*sp, j, first_sample + off_ + static_cast<std::int64_t>(j) * hs_);
  }
  for (int s = 0; s < max_tracks; ++s) {
    slot_state& st = *slots_[static_cast<std::size_t>(s)];
    if (!st.used) continue;
    level(st, st.out.data(), st.count);
    out_[static_cast<std::size_t>(s)] = {st.id, st.next_sample, st.out.data(), st.count, false, false};
  }
  // New tracks: a free slot, the pre-roll from the ring, then this frame.
  for (int i = 0; i < tracks.count; ++i) {
    const track& t = tracks.items[static_cast<std::size_t>(i)];
    bool held = false;
    for (const auto& sp : slots_) held = held || (sp->used && sp->id == t.id);
    if (held) continue;
    int s = 0;
    while (s < max_tracks && (slots_[static_cast<std::size_t>(s)]->used || out_[static_cast<std::size_t>(s)].ended))
      ++s;
    if (s == max_tracks) break;
    slot_state& st = *slots_[static_cast<std::size_t>(s)];
    st.used = true;
    st.id = t.id;
    st.count = 0;
    std::copy(noise_r_.begin(), noise_r_.end(), st.r.begin());
    std::fill(st.acc.begin(), st.acc.end(), 0.0f);
    std::fill(st.clean.begin(), st.clean.end(), 0.0f);
    std::fill(st.tail.begin(), st.tail.end(), 0.0f);
    std::fill(st.fine_tail.begin(), st.fine_tail.end(), 0.0f);
    st.agc_level = 0;
    st.agc_gain = 1.0f;
    st.agc_hops = 0;
    steer(st, t.position.position);
    std::fill(st.fit.begin(), st.fit.end(), 1.0f);
    std::fill(replay_r_.begin(), replay_r_.end(), cfloat{});
    for (int age = ring_count_ - 1; age >= 0; --age)
      run_frame(st, ring_frame(age), ring_presence(age), first_sample - static_cast<std::int64_t>(age) * hop_);
    start_level(st);
    out_[static_cast<std::size_t>(s)] = {st.id, st.next_sample, st.out.data(), st.count, true, false};
  }
}

}  // namespace earshot
