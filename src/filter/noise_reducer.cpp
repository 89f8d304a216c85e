// SPDX-License-Identifier: MIT
#include "earshot/filter/noise_reducer.hpp"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <type_traits>

#if defined(__GNUC__) && !defined(__clang__)
#define EARSHOT_IVDEP _Pragma("GCC ivdep")
#else
#define EARSHOT_IVDEP
#endif

namespace earshot {

namespace {

// At one frame per hop (50 ms by default); time constants are expressed in seconds and converted.
constexpr double smoothing_s = 0.07;         // power smoothing before the minimum search
constexpr double smoothing_hz = 70.0;        // and across frequency: a triangle of this half-width
constexpr double presence_s = 0.12;          // smoothing of the speech-presence indicator
constexpr double noise_s = 0.6;              // noise averaging when no speech is present
constexpr double minimum_window_s = 1.5;     // the minimum is searched over 1.5-3 s (two sub-windows)
constexpr float presence_ratio = 6.0f;       // S / S_min above this: speech present (MCRA's delta)
constexpr float noise_only_presence = 0.1f;  // a bin is noise (for cross-spectrum learning) with presence below
constexpr float noise_only_ratio = 2.0f;     // this and its smoothed power below this times lambda_n
constexpr float xi_min = 0.003f;             // -25 dB: the smallest a-priori SNR; every bin keeps a small vote
constexpr float decision_directed = 0.7f;    // share of the previous frame in the a-priori SNR
// What is fixed in place (issue 14 item 1; docs/decisions.md, "The chain" step 2).
constexpr double fast_s = 0.15;              // the frame's spatial signature, averaged over this
constexpr double slow_s = 1.0;               // the bin's own recent signature
constexpr double learnt_s = 2.0;             // the learnt noise's signature (as the noise cross-spectra's average)
constexpr double learnt_start_s = 0.5;       // each frame counts at most 1 / (this many frames) while it fills
constexpr double level_s = 0.5;              // the power an onset is measured against
constexpr float onset_ratio = 4.0f;          // 6 dB over the last level_s: an onset
constexpr float match_limit = 0.5f;          // mean |fast - other|^2 below this: the same signature
constexpr double steady_s = 5.0;             // matching its own average this long without an onset: noise
constexpr double holdoff_s = 0.05;           // no noise this long after an onset (one frame)
constexpr double floor_rise_db_per_s = 4.0;  // the floor (a minimum of the smoothed power) rises at most this fast
constexpr float floor_ratio = 1.5f;          // smoothed power below this times the floor: back near the floor

float coefficient(double tau_s, double hop_s) { return static_cast<float>(std::exp(-hop_s / tau_s)); }
// c ? a : b by bit masks: GCC turns a select (and std::max, std::min) back into a branch and moves into it what is
// computed only for one side, which then keeps the loop from vectorising.
inline float choose(bool c, float a, float b) noexcept {
  const std::uint32_t m = 0u - static_cast<std::uint32_t>(c);
  return std::bit_cast<float>((std::bit_cast<std::uint32_t>(a) & m) | (std::bit_cast<std::uint32_t>(b) & ~m));
}
// std::max and std::min by the same masks (std::max(a, b) is a < b ? b : a, std::min(a, b) is b < a ? b : a).
inline float larger(float a, float b) noexcept { return choose(a < b, b, a); }
inline float smaller(float a, float b) noexcept { return choose(b < a, b, a); }
int frames_of(double s, double hop_s) { return std::max(1, static_cast<int>(std::lround(s / hop_s))); }

// The loops below are laid out for the compiler's vectoriser (the bins in the inner loop, no branch in it, every
// select a choice between values already computed) and cloned for AVX2 (chosen once at load time; the avx2 target
// has no FMA, so nothing is contracted): the same IEEE operations per bin, in the same order, as the bin-by-bin
// loops they replaced, so the same values (scripts/output_digest.sh --check).

// The triangle's bins where it fits whole (lo = h, hi = bins - h): out[i] = (sum over d = -h..h, ascending, of
// (h + 1 - |d|) in[i + d]) / total, each sum in the bin-by-bin loop's order (acc from 0, j ascending).
__attribute__((target_clones("avx2", "default"))) void smooth_interior(const float* __restrict in,
                                                                       float* __restrict out, std::size_t lo,
                                                                       std::size_t hi, int h, float total) noexcept {
  for (std::size_t i = lo; i < hi; ++i) out[i] = 0.0f;
  for (int d = -h; d <= h; ++d) {
    const auto wd = static_cast<float>(h + 1 - std::abs(d));
    const float* __restrict src = in + d;  // in + i + d, i >= h >= -d
    for (std::size_t i = lo; i < hi; ++i) out[i] += wd * src[i];
  }
  for (std::size_t i = lo; i < hi; ++i) out[i] /= total;
}

// Mean power over the channels of the band bins: power[i] = max((sum over c, ascending, of |X_c|^2) / channels,
// 1e-30), |X|^2 as std::norm computes it (re^2 + im^2).
__attribute__((target_clones("avx2", "default"))) void mean_power(const spectra& in, int first, std::size_t bins,
                                                                  float* __restrict power) noexcept {
  for (std::size_t i = 0; i < bins; ++i) power[i] = 0.0f;
  for (int c = 0; c < in.num_channels; ++c) {
    const float* __restrict x = reinterpret_cast<const float*>(in.channel(c) + first);
    for (std::size_t i = 0; i < bins; ++i) power[i] += x[2 * i] * x[2 * i] + x[2 * i + 1] * x[2 * i + 1];
  }
  const auto channels = static_cast<float>(in.num_channels);
  for (std::size_t i = 0; i < bins; ++i) power[i] = std::max(power[i] / channels, 1e-30f);
}

// One channel's row of the spatial signatures (update_signatures): z = X_c X_0* (the complex product as GCC's
// expands it: re = a c - b d, im = a d + b c with d = -Im X_0), u = z / |z| (0 where |z| = 0), the averages, and
// the sums over the channels of |fast - learnt|^2, |fast - slow|^2 and |learnt|^2.
struct signature_row {
  const float *x, *ref;  // interleaved re, im from the band's first bin
  float *phase_re, *phase_im, *fast_re, *fast_im, *slow_re, *slow_im, *learnt_re, *learnt_im;
  float *match_learnt, *match_own, *coherence;
};

__attribute__((target_clones("avx2", "default"))) void update_row(const signature_row& row, std::size_t bins, float a_f,
                                                                  float a_s, bool first) noexcept {
  const float* __restrict x = row.x;
  const float* __restrict ref = row.ref;
  float* __restrict pr = row.phase_re;
  float* __restrict pi = row.phase_im;
  float* __restrict fr = row.fast_re;
  float* __restrict fi = row.fast_im;
  float* __restrict sr = row.slow_re;
  float* __restrict si = row.slow_im;
  float* __restrict lr = row.learnt_re;
  float* __restrict li = row.learnt_im;
  float* __restrict ml = row.match_learnt;
  float* __restrict mo = row.match_own;
  float* __restrict co = row.coherence;
  const float b_f = 1.0f - a_f, b_s = 1.0f - a_s;
  const auto unit = [x, ref](std::size_t i, float& ur, float& ui) {
    const float xr = x[2 * i], xi = x[2 * i + 1], rr = ref[2 * i], ri = -ref[2 * i + 1];
    const float zr = xr * rr - xi * ri, zi = xr * ri + xi * rr;
    const float n2 = zr * zr + zi * zi;
    // z / |z| where |z|^2 > 0, else z * 0 (a zero with z's sign), branch-free: with a comparison GCC threads the
    // |z| = 0 case into a branch and does not vectorise the loop. n2 is +0, positive or +inf (a sum of squares), so
    // its bits are nonzero exactly where n2 > 0 and nz is their top bit after or-ing them with their negation;
    // keep masks z's bits to its sign where n2 = 0, which is z * 0, and 1 / |z| takes 1 there instead of 1 / 0.
    const std::uint32_t bits = std::bit_cast<std::uint32_t>(n2);
    const std::uint32_t nz = (bits | (0u - bits)) >> 31;
    const std::uint32_t keep = 0x80000000u | (0u - nz);
    const float r = 1.0f / std::sqrt(std::bit_cast<float>(bits | ((nz ^ 1u) * 0x3f800000u)));
    ur = std::bit_cast<float>(std::bit_cast<std::uint32_t>(zr) & keep) * r;
    ui = std::bit_cast<float>(std::bit_cast<std::uint32_t>(zi) & keep) * r;
  };
  // ivdep: the rows and the three sums are distinct arrays (without it GCC would need more alias checks than it
  // versions a loop for, and keeps the loop scalar). GCC's pragma only: clang (the fuzz build) warns on it.
  if (first) {
    EARSHOT_IVDEP
    for (std::size_t i = 0; i < bins; ++i) {
      float ur, ui;
      unit(i, ur, ui);
      fr[i] = sr[i] = lr[i] = pr[i] = ur;
      fi[i] = si[i] = li[i] = pi[i] = ui;
      // fast, slow and learnt are this phase: |fast - learnt|^2 and |fast - slow|^2 add +0 (ml, mo stay as they are).
      co[i] += ur * ur + ui * ui;
    }
    return;
  }
  EARSHOT_IVDEP
  for (std::size_t i = 0; i < bins; ++i) {
    float ur, ui;
    unit(i, ur, ui);
    const float f_r = a_f * fr[i] + b_f * ur, f_i = a_f * fi[i] + b_f * ui;
    const float s_r = a_s * sr[i] + b_s * ur, s_i = a_s * si[i] + b_s * ui;
    fr[i] = f_r;
    fi[i] = f_i;
    sr[i] = s_r;
    si[i] = s_i;
    pr[i] = ur;
    pi[i] = ui;
    const float dl = f_r - lr[i], dli = f_i - li[i], ds = f_r - s_r, dsi = f_i - s_i;
    ml[i] += dl * dl + dli * dli;
    mo[i] += ds * ds + dsi * dsi;
    co[i] += lr[i] * lr[i] + li[i] * li[i];
  }
}

// The learnt signature moved towards this frame's phase by rate[i] (0 but in the noise-only bins).
__attribute__((target_clones("avx2", "default"))) void learn_row(float* __restrict lr, float* __restrict li,
                                                                 const float* __restrict pr, const float* __restrict pi,
                                                                 const float* __restrict rate,
                                                                 std::size_t bins) noexcept {
  for (std::size_t i = 0; i < bins; ++i) {
    // rate 0: l + 0 * (p - l) = l (p - l is finite), but for the sign of a zero, which only ever reaches a square
    // or a sum with a nonzero value.
    lr[i] += rate[i] * (pr[i] - lr[i]);
    li[i] += rate[i] * (pi[i] - li[i]);
  }
}

}  // namespace

noise_reducer::noise_reducer(const settings& s, int first_bin, int last_bin)
    : first_(first_bin),
      last_(last_bin),
      window_frames_(std::max(4, static_cast<int>(std::lround(minimum_window_s * 1000.0 / s.hop_ms)))),
      num_channels_(s.num_channels) {
  const auto n = static_cast<std::size_t>(std::max(0, last_ - first_ + 1));
  for (auto* v :
       {&smoothed_, &minimum_, &running_min_, &presence_, &noise_, &reverb_, &excess_, &clean_, &power_, &smoothed_f_,
        &floor_, &learnt_mass_, &level_, &match_learnt_, &match_own_, &scratch_, &learnt_coherence_, &learn_rate_})
    v->assign(n, 0.0f);
  const auto m = n * static_cast<std::size_t>(std::max(0, num_channels_ - 1));
  for (auto* v : {&phase_re_, &phase_im_, &fast_re_, &fast_im_, &slow_re_, &slow_im_, &learnt_re_, &learnt_im_})
    v->assign(m, 0.0f);
  steady_frames_.assign(n, 0);
  since_onset_.assign(n, 0);
  fixed_.assign(n, 1);
  const double bin_hz = s.sample_rate_hz / s.frame_samples;
  half_width_ = static_cast<int>(std::lround(smoothing_hz / bin_hz));
  hop_s_ = s.hop_ms / 1000.0;
  // A diffuse field decays by 60 dB per RT60: by 10^(-6 hop / RT60) in power over one hop.
  reverb_on_ = s.reverb_rt60_s > 0.0;
  reverb_decay_ = reverb_on_ ? static_cast<float>(std::pow(10.0, -6.0 * hop_s_ / s.reverb_rt60_s)) : 0.0f;
}

// A triangle of half_width_ bins, cut at the band's edges (MCRA smooths in frequency too).
void noise_reducer::smooth_in_frequency(const std::vector<float>& in, std::vector<float>& out) const noexcept {
  const std::size_t bins = in.size();
  const int h = half_width_;
  const auto hw = static_cast<std::size_t>(h);
  // Where the triangle fits whole, its sum of weights is the same for every bin (summed as below: j ascending).
  const bool interior = bins > 2 * hw;
  if (interior) {
    float total = 0.0f;
    for (int d = -h; d <= h; ++d) total += static_cast<float>(h + 1 - std::abs(d));
    smooth_interior(in.data(), out.data(), hw, bins - hw, h, total);
  }
  // The bins where the triangle is cut by the band's edges (every bin when it never fits whole).
  const auto edge = [&](std::size_t i) {
    float acc = 0.0f, total = 0.0f;
    const auto lo = static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, static_cast<std::ptrdiff_t>(i) - h));
    const std::size_t hi = std::min(bins - 1, i + hw);
    for (std::size_t j = lo; j <= hi; ++j) {
      const auto wj = static_cast<float>(h + 1 - std::abs(static_cast<int>(j) - static_cast<int>(i)));
      acc += wj * in[j];
      total += wj;
    }
    out[i] = acc / total;
  };
  const std::size_t low_end = interior ? hw : bins, high_begin = interior ? bins - hw : bins;
  for (std::size_t i = 0; i < low_end; ++i) edge(i);
  for (std::size_t i = high_begin; i < bins; ++i) edge(i);
}

// The bins' spatial signatures and how well this frame's matches the learnt noise's and the bin's own recent one.
void noise_reducer::update_signatures(const spectra& in) noexcept {
  const auto bins = static_cast<std::size_t>(last_ - first_ + 1);
  const int others = num_channels_ - 1;
  if (others < 1) return;
  const float a_f = coefficient(fast_s, hop_s_), a_s = coefficient(slow_s, hop_s_);
  const bool first = frames_ == 0;
  std::fill(match_learnt_.begin(), match_learnt_.end(), 0.0f);
  std::fill(scratch_.begin(), scratch_.end(), 0.0f);
  std::fill(learnt_coherence_.begin(), learnt_coherence_.end(), 0.0f);
  for (int c = 0; c < others; ++c) {
    const std::size_t row = static_cast<std::size_t>(c) * bins;
    const signature_row r{reinterpret_cast<const float*>(in.channel(c + 1) + first_),
                          reinterpret_cast<const float*>(in.channel(0) + first_),
                          phase_re_.data() + row,
                          phase_im_.data() + row,
                          fast_re_.data() + row,
                          fast_im_.data() + row,
                          slow_re_.data() + row,
                          slow_im_.data() + row,
                          learnt_re_.data() + row,
                          learnt_im_.data() + row,
                          match_learnt_.data(),
                          scratch_.data(),
                          learnt_coherence_.data()};
    update_row(r, bins, a_f, a_s, first);
  }
  const float scale = 1.0f / static_cast<float>(others);
  for (std::size_t i = 0; i < bins; ++i) {
    match_learnt_[i] *= scale;
    scratch_[i] *= scale;
    learnt_coherence_[i] *= scale;
  }
  smooth_in_frequency(scratch_, match_own_);
  std::copy(match_learnt_.begin(), match_learnt_.end(), scratch_.begin());
  smooth_in_frequency(scratch_, match_learnt_);
}

void noise_reducer::process(spectra& inout) noexcept {
  const float a_s = coefficient(smoothing_s, hop_s_), a_p = coefficient(presence_s, hop_s_),
              a_d = coefficient(noise_s, hop_s_), a_l = coefficient(level_s, hop_s_),
              keep_learnt = coefficient(learnt_s, hop_s_);
  const float min_mass = static_cast<float>(frames_of(learnt_start_s, hop_s_));
  const int steady_needed = frames_of(steady_s, hop_s_), holdoff = frames_of(holdoff_s, hop_s_);
  const auto floor_rise = static_cast<float>(std::pow(10.0, floor_rise_db_per_s * hop_s_ / 10.0));
  const bool first = frames_ == 0;
  const bool reset = ++since_reset_ >= window_frames_;
  if (reset) since_reset_ = 0;
  float* weight = inout.weight.data();
  float* presence = inout.presence.data();
  const auto bins = static_cast<std::size_t>(last_ - first_ + 1);
  mean_power(inout, first_, bins, power_.data());
  // The power smoothed across frequency: the minimum search and the presence decision then see a steady noise with
  // far less spread.
  smooth_in_frequency(power_, smoothed_f_);
  update_signatures(inout);
  const int others = num_channels_ - 1;
  // Bin by bin, written without branches (each choice a select between values already computed, the first frame's
  // and the reset's too) and with the bins' arrays distinct (ivdep), so that the loop vectorises: every value is
  // the same IEEE operations as in the bin-by-bin branches it replaced (the selects discard the others).
  float* __restrict level = level_.data();
  int* __restrict since_onset = since_onset_.data();
  int* __restrict steady = steady_frames_.data();
  float* __restrict mass = learnt_mass_.data();
  unsigned char* __restrict fixed_out = fixed_.data();
  float* __restrict smoothed = smoothed_.data();
  float* __restrict minimum = minimum_.data();
  float* __restrict running_min = running_min_.data();
  float* __restrict mcra_presence = presence_.data();
  float* __restrict noise_est = noise_.data();
  float* __restrict floor_est = floor_.data();
  float* __restrict reverb = reverb_.data();
  float* __restrict excess = excess_.data();
  float* __restrict clean = clean_.data();
  float* __restrict learn_rate = learn_rate_.data();
  const float* __restrict power = power_.data();
  const float* __restrict power_f = smoothed_f_.data();
  const float* __restrict match_own = match_own_.data();
  const float* __restrict match_learnt = match_learnt_.data();
  const float* __restrict coherence = learnt_coherence_.data();
  float* __restrict weight_out = weight + first_;
  float* __restrict presence_out = presence + first_;
  const bool reverb_on = reverb_on_, single = others < 1, learning = others >= 1;
  const float reverb_decay = reverb_decay_;
  // The reverberant tail and the precedence of the direct sound: what the frames before held above the
  // stationary noise, decaying by the room's gamma per hop and normalised so that a sound held steady counts as
  // all tail. A room's reverberation holds most of a sustained sound's power beyond about 1 m (critical distance
  // about 0.8 m in a 90 m^3 office at RT60 0.5 s), and the frames overlap: only what a bin gains over its own
  // recent past is taken as direct sound (docs/decisions.md, "The chain" step 2, says what this was measured on).
  // From the previous frame's excess, before the loop below replaces it.
  if (reverb_on) {
    EARSHOT_IVDEP
    for (std::size_t i = 0; i < bins; ++i) reverb[i] = reverb_decay * reverb[i] + (1.0f - reverb_decay) * excess[i];
  }
  // The bin's update, the first frame's and the others' compiled apart, so that no select waits on `first`.
  auto bin = [&](auto initial_frame, std::size_t i) {
    constexpr bool first = decltype(initial_frame)::value;
    const float p = power[i], pf = power_f[i];
    // Fixed in place: the frame's signature is the learnt noise's, or the bin has kept its own for steady_s
    // without an onset. What plays from the first frame on counts as learnt.
    const bool onset = !first & (pf > onset_ratio * level[i]);
    const float lv = a_l * level[i] + (1.0f - a_l) * pf;
    level[i] = first ? pf : lv;
    // The counters by masks (-1 keeps, 0 clears) rather than selects, which GCC turns back into branches.
    const int since = (since_onset[i] + static_cast<int>(since_onset[i] < holdoff)) & -static_cast<int>(!onset);
    since_onset[i] = first ? holdoff : since;
    const bool moved = onset | (match_own[i] >= match_limit);
    const int st = (steady[i] + static_cast<int>(steady[i] < steady_needed)) & -static_cast<int>(!moved);
    steady[i] = first ? steady_needed : st;
    mass[i] = first ? min_mass : mass[i];
    // A match with the learnt signature says "the same place" only where that signature is a place: where it is
    // farther than match_limit from no signature at all (|learnt|^2 >= match_limit). Sensor noise and a diffuse
    // field average to nearly 0 over the noise-only frames, and any frame whose 0.15 s phase is incoherent would
    // match them: two talkers taking a bin in turns, or one talker's reverberant field (measured: 84-97 % of the
    // band bins "fixed" through a two-talker scene, so lambda_n rose into the talkers). Such noise is learnt near
    // the floor instead.
    const bool place = coherence[i] >= match_limit;
    const bool fixed = single | (steady[i] >= steady_needed) |
                       ((mass[i] > 0.0f) & place & (match_learnt[i] < match_limit) & (since_onset[i] >= holdoff));
    fixed_out[i] = fixed ? 1 : 0;
    // This frame is weighed against the noise estimated from the frames before it (MCRA's estimate is for the
    // next frame): at an onset the update below already takes in part of the onset.
    const float noise = first ? p : noise_est[i];
    const float sm = a_s * smoothed[i] + (1.0f - a_s) * pf;
    const float mn = smaller(minimum[i], sm), rm = smaller(running_min[i], sm);
    // At a reset the minimum becomes min(rm, sm), which is rm (rm = min(running_min, sm) <= sm).
    const float mn_reset = choose(reset, rm, mn), rm_reset = choose(reset, sm, rm);
    const float present = sm > presence_ratio * mn_reset ? 1.0f : 0.0f;
    const float pr = a_p * mcra_presence[i] + (1.0f - a_p) * present;
    const float a = a_d + (1.0f - a_d) * pr;
    // A sound that is not fixed in place is no noise, however long it plays: there the estimate may fall, and
    // rise only while the bin is back near its floor (what was there before: a fan heard again in a pause).
    // And lambda_n never sits below the floor (measured: the demo's fan, learnt only in pauses, then stays noise).
    const float fl = smaller(sm, floor_est[i] * floor_rise);
    const bool near_floor = first | (sm < floor_ratio * fl);
    const float n0 = noise_est[i];
    const float follow = a * n0 + (1.0f - a) * p;
    const float n1 = choose(fixed | near_floor | (p < n0), follow, n0);
    smoothed[i] = first ? pf : sm;
    minimum[i] = first ? pf : mn_reset;
    running_min[i] = first ? pf : rm_reset;
    mcra_presence[i] = first ? mcra_presence[i] : pr;
    floor_est[i] = first ? pf : fl;
    noise_est[i] = first ? p : larger(n1, fl);
    // (reverb[i] holds this frame's reverberant tail: the loop before this one.)
    // Decision-directed a-priori SNR (Ephraim & Malah): the previous frame's clean-power estimate and this
    // frame's excess over the noise. Taking most of it from the previous frame keeps the weight of a noise-only
    // bin independent of this frame's periodogram, whose excess over its mean is what the noise subtraction
    // leaves behind: a weight that grows with it would turn that zero-mean residual into a vote for the noise.
    const float total = larger(noise + reverb[i], 1e-30f);
    const float xi = larger(
        decision_directed * clean[i] / total + (1.0f - decision_directed) * larger(p / total - 1.0f, 0.0f), xi_min);
    const float w = xi / (1.0f + xi);
    weight_out[i] = w;
    clean[i] = w * w * p;
    // Whether the bin holds more than stationary noise, for learning the noise's cross-spectra: a strict, hard
    // decision. MCRA's lambda_n follows a sound that its presence test misses (weak word ends, reverberant tails,
    // a talker's fricatives: measured up to 7 times the noise floor in a two-talker scene), and a soft weight there
    // teaches the cross-spectrum average the talkers' own correlation, which is then subtracted from them. So a
    // bin is noise only where MCRA's presence is below 0.1, its frequency-smoothed power below 2 lambda_n (the
    // smoothed power, not this bin's: a steady noise passes nearly always, with little bias from the test), and
    // only near the floor (a talker's gaps and reverberant tails lie above it). That lambda_n cannot rise to a
    // sound not fixed in place keeps such a sound out of it; requiring "fixed" here too left the demo's fan
    // unlearnt in the talker's pauses (measured: flagged active in 87 % of them).
    const bool noise_only = near_floor & (mcra_presence[i] < noise_only_presence) & (pf < noise_only_ratio * noise);
    presence_out[i] = noise_only ? 0.0f : 1.0f;
    excess[i] = larger(p - noise, 0.0f);
    // The learnt signature: averaged over the noise-only frames as the noise cross-spectra are (its rate here; each
    // channel's row moves by it after this loop, learn_row).
    const bool learn = learning & noise_only;
    const float kept = keep_learnt * mass[i] + 1.0f;
    const float m1 = choose(learn, kept, mass[i]);
    mass[i] = m1;
    const float rate = 1.0f / larger(m1, min_mass);
    learn_rate[i] = choose(learn & !first, rate, 0.0f);
  };
  if (first) {
    for (std::size_t i = 0; i < bins; ++i) bin(std::true_type{}, i);
  } else {
    EARSHOT_IVDEP
    for (std::size_t i = 0; i < bins; ++i) bin(std::false_type{}, i);
  }
  if (others >= 1 && !first) {
    for (int c = 0; c < others; ++c) {
      const std::size_t row = static_cast<std::size_t>(c) * bins;
      learn_row(learnt_re_.data() + row, learnt_im_.data() + row, phase_re_.data() + row, phase_im_.data() + row,
                learn_rate_.data(), bins);
    }
  }
  ++frames_;
}

}  // namespace earshot
