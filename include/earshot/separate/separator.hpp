// SPDX-License-Identifier: MIT
// A separated voice per tracked source (issue 17, section 2): for every confirmed track, a beamformer steered to
// the track's (moving) position, applied to the pipeline's STFT of each frame (pipeline::last_spectra(), Hann
// window of frame_samples every hop_samples), a post-filter, and the weighted overlap-add synthesis that turns
// the frames back into one continuous mono signal per track at the input's sample rate.
//
// Per bin k (from min_freq_hz to max_freq_hz; the others are zero), with x the num_channels spectra of the frame
// and d the near-field steering vector of the track's position p (d_m = exp(-j w (|p - mic_m| - |p|) / c)):
// - delay-and-sum (method ds, the reference): y = d^H x / M;
// - MVDR (method mvdr, the default): y = w^H x, w = R^-1 d / (d^H R^-1 d), with a model of what is not the
//   target plus what was learnt of it: R = P (null_weight sum_b d_b d_b^H + diffuse_weight Gamma) + R_i + delta I.
//   P is the mixture's mean power per microphone in bin k (its running cross-spectra, time constant
//   interference_s); d_b the steering vectors of the other tracks (a null towards each one's direct path);
//   Gamma_ij = sinc(w r_ij / c) the coherence of a diffuse field (the reverberation: superdirective at low
//   frequencies, where the array is small against the wavelength); R_i the track's running estimate of the
//   interference-plus-noise cross-spectra, a recursive average of x x^H where each frame is counted by
//   1 - presence(k) s_t(k) (presence: the noise reducer's decision, 0 in noise-only bins; s_t the track's share
//   below), so that a fan is learnt; delta = loading x trace(R_i) / M. A new track's R_i starts from the
//   stationary noise's cross-spectra. Measured (docs/ACCURACY.md "Separated streams"): the diffuse term gives most
//   of the gain, R_i little on scenes of a few seconds.
// - post-filter (post_filter): G = max(min_gain, s_t G_n): s_t the track's share of the bin among the tracks,
//   p_t^beta / (p_t^beta + sum_b max(p_b, tail_weight q_b)^beta), p = |y|^2 the beams' outputs (beta =
//   dominance_power), q_b = max(p_b, gamma q_b') what the other track's beam held, decaying by 60 dB in
//   tail_rt60_s (gamma per hop): the other talker's reverberation goes on after its direct sound, from every
//   direction, so its recent power counts against this track's share too; with share_from_beams off, the shares
//   of delay-and-sum's normalised powers instead. Optionally (share_stft_s > 0; off by default) the shares are
//   computed at a finer time resolution than the frames (0.043 with the pipeline's 4096 / 2400 at 48 kHz: 2 Hann
//   frames of 2048 every 1200 in the middle of each frame, from each beam's output brought back to samples) and
//   averaged back to the frame's bins, each short frame's share weighted by the track's own power in it; the gains
//   and the synthesis stay the pipeline's. Measured (docs/ACCURACY.md "Separated streams"): 11.0 -> 11.2 dB mean
//   SIR improvement; the recogniser 50 -> 58 % on the two-talker scenes but 80 -> 60 % next to the fan. G_n = xi / (1 +
//   xi) is a Wiener gain against the stationary noise through the beam, w^H N w (N: the noise's cross-spectra, learnt
//   where presence is 0), with the decision-directed a-priori SNR xi (Ephraim & Malah). With one track, s_t = 1.
//   With diffuse_fit_s > 0 (the default), G is further multiplied by the beam's fitted direct share f_t: the
//   mixture's short-time cross-spectra S (a recursive average with time constant diffuse_fit_s) are fitted, per bin
//   and in least squares (Frobenius norm), by sum_b phi_b d_b d_b^H + phi_d Gamma (every track's direct path and a
//   diffuse field, PSDs clipped at 0), and f_t = phi_t |w^H d_t|^2 / (sum_b phi_b |w^H d_b|^2 + phi_d w^H Gamma w):
//   what of the beam's power the track's own direct path makes. The reverberation (the other talker's, and the
//   track's own) is what it removes; measured (docs/ACCURACY.md "Separated streams"), 86-88 % of the interference
//   left in a stream was the other talker's reflections. A new track's pre-roll is fitted from its own replayed
//   cross-spectra.
// Synthesis: inverse FFT of G y, times the synthesis window g(n) = h(n) / sum_j h(n + j H)^2 (h the analysis
// Hann window, H the hop; the least-squares inverse of the STFT: unmodified spectra come back exactly, for any
// hop up to the frame length), overlap-added. Steering moves are cross-faded by the overlap of the frames.
// Its own STFT (stft_s > 0; off by default): the pipeline frame's samples come back from its spectra (inverse FFT,
// divided by the pipeline's Hann window over the middle of the frame, where the window is well above 0), and q
// shorter Hann frames of ns samples every hs (q hs = the pipeline's hop, hs <= stft_hop_fraction ns, all inside
// that middle part) are analysed, beamformed, post-filtered and synthesised as above, sub-frame by sub-frame; the
// weights are computed once per pipeline frame (the steering held over its hop), the cross-spectra, shares, tails
// and the decision-directed SNR run per sub-frame, the presence is the mean over the pipeline bins of each bin. A
// frame's output then starts off samples into it (off = (n - (hop - hs + ns)) / 2). Measured (docs/ACCURACY.md
// "Separated streams"): 2048 samples every 800 at 48 kHz raise the mean SIR improvement from 11.0 to 11.6 dB (12.1
// dB with a sharper share and a lower floor) but the recogniser understands the streams less often (25 %, 17 %,
// against 58 %; the same post-filter, so its masks at the finer time resolution are what changes the words). So
// the default is the pipeline's STFT.
// Pre-roll: the last preroll_s of spectra are kept (a ring), and a track's stream starts that far before the frame
// in which the track was confirmed, so the words said during the confirmation delay are kept.
// Level: a slow automatic gain (time constant agc_s, on the hops whose level is within 30 dB of the running
// level) brings each stream to target_rms, with a peak limit at 0.97; the gain moves linearly over each hop. A new
// track's first output (the pre-roll and its first frame) has one gain, from the mean level of its hops within 10
// dB of the loudest: the pre-roll is mostly the quiet before the onset, and a level learnt from it first lifted that
// noise to within 12 dB of the talker (measured, docs/ACCURACY.md "Separated streams": the recogniser next to the
// fan 80 -> 100 %, the two-talker scenes 58 % either way).
// Output: after process(), each slot (up to max_tracks) holds the samples of this frame for one track: H samples,
// (the pre-roll and H) when the track has just started, the last frame's tail when it has just ended.
// All memory is allocated in the constructor; process() is noexcept and allocation-free (real-time safe).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/dsp/fft.hpp"
#include "earshot/track/tracker.hpp"

namespace earshot {

enum class separate_method { ds, mvdr };

struct separate_options {
  separate_method method = separate_method::mvdr;
  bool post_filter = true;
  double min_freq_hz = 80.0;
  double max_freq_hz = 8000.0;  ///< bins above are zero (a 16 kHz output needs no more)
  double preroll_s = 0.5;
  /// The separator's own STFT frame, in seconds (rounded to a power of two of samples; 0, the default: the
  /// pipeline's frames). Measured (docs/ACCURACY.md "Separated streams"): a shorter frame raises the SIR a little
  /// but the recogniser understands its streams less often, so it is off.
  double stft_s = 0.0;
  double stft_hop_fraction = 0.5;  ///< its hop: at most this part of its frame, and a divisor of the pipeline's hop
  double interference_s = 0.4;
  float loading = 0.02f;
  float min_gain = 0.1f;
  float dominance_power = 2.0f;  ///< sharpness of a track's share of a bin among the tracks (exponent of power)
  bool share_from_beams = true;  ///< the shares from the tracks' own beam outputs (else from delay-and-sum's)
  float tail_weight = 3.0f;      ///< the others' reverberant tails in the share, x their held power
  double tail_rt60_s = 0.5;      ///< ... decaying by 60 dB in this time
  /// The shares' own STFT frame, in seconds (rounded to a power of two of samples; frames every half of it): the
  /// shares computed from the beams at that resolution and averaged back to the pipeline's frames, so the
  /// synthesis stays the pipeline's (only with stft_s 0). 0, the default: the shares of the pipeline's frames.
  /// Measured (docs/ACCURACY.md "Separated streams"): 0.043 raises the SIR by 0.2 dB, the recogniser gains a
  /// talker on the two-talker scenes and loses one next to the fan, so it is off.
  double share_stft_s = 0.0;
  float null_weight = 10.0f;    ///< MVDR: the other tracks' direct paths in the model, x the mixture's power
  float diffuse_weight = 1.0f;  ///< MVDR: a diffuse field in the model, x the mixture's power
  /// Post-filter: the time constant of the short-time cross-spectra fitted by the tracks' direct paths and a
  /// diffuse field (the reverberation), whose fitted direct share of each beam's power multiplies the gain; 0: off.
  /// Measured (docs/ACCURACY.md "Separated streams"): 11.0 -> 13.9 dB mean SIR improvement; the recogniser 58 -> 67 %
  /// on the two-talker scenes (the images 58 %), 100 -> 60 % next to the fan (the images 40 %).
  double diffuse_fit_s = 0.1;
  bool agc = true;
  float target_rms = 0.025f;  ///< -32 dBFS: pocketsphinx measured best at -29 to -34 dBFS, clipping at -19
  double agc_s = 3.0;
};

/// One slot's output for the frame last processed.
struct separated_stream {
  std::int64_t id = 0;            ///< track id (0: the slot is free)
  std::int64_t first_sample = 0;  ///< input sample index of samples[0]
  const float* samples = nullptr;
  int count = 0;
  bool started = false;  ///< the track was confirmed in this frame (samples hold the pre-roll)
  bool ended = false;    ///< the track is gone: samples hold its last frame's tail; the slot is free next frame
};

class separator {
 public:
  separator(const settings& s, const separate_options& o = {});
  separator(const separator&) = delete;
  separator& operator=(const separator&) = delete;
  ~separator();

  /// spectra: this frame's (pipeline::last_spectra()); tracks: the frame's confirmed tracks; first_sample: the
  /// input sample index of the frame's first sample.
  void process(const spectra& x, const track_set& tracks, std::int64_t first_sample) noexcept;
  int num_slots() const noexcept { return max_tracks; }
  const separated_stream& stream(int slot) const noexcept { return out_[static_cast<std::size_t>(slot)]; }
  /// For measurements: applies slot's weights and post-filter gains of the frame last processed to other spectra
  /// of the same frame (one source's image alone, say, at the pipeline's STFT), writing the band bins first_bin()
  /// .. first_bin() + num_band_bins() - 1 of each of the frame's sub_frames() output spectra to out (sub-frame j
  /// at out + j num_band_bins(); shadow_size() values).
  void shadow(int slot, const spectra& other, cfloat* out) const noexcept;
  /// The separator's STFT of a frame's spectra (the pipeline's STFT): sub_frames() x num_channels x
  /// num_band_bins() bins (sub-frame j, channel c at out + (j num_channels + c) num_band_bins()).
  void analyse(const spectra& x, cfloat* out) const noexcept;
  int first_bin() const noexcept { return k0_; }  ///< of the separator's STFT (sub_frame_samples() points)
  int num_band_bins() const noexcept { return nk_; }
  int sub_frames() const noexcept { return q_; }
  int sub_frame_samples() const noexcept { return ns_; }
  int sub_hop_samples() const noexcept { return hs_; }
  int shadow_size() const noexcept { return q_ * nk_; }
  /// Samples of an ended track's last output (the overlap-add tail).
  int tail_samples() const noexcept { return ns_ - hs_; }
  int hop_samples() const noexcept { return hop_; }
  int preroll_frames() const noexcept { return preroll_; }
  double sample_rate_hz() const noexcept { return fs_; }

 private:
  struct slot_state;
  void steer(slot_state& st, vec3 p) noexcept;
  void weights(slot_state& st) noexcept;                         // w for every bin
  void beam(slot_state& st, const cfloat* sub, int j) noexcept;  // y of sub-frame j
  void dominance(const cfloat* sub, int j) noexcept;             // every used slot's share of each bin
  void fit_psd(const cfloat* r) noexcept;  // every used slot's fit (direct share) from cross-spectra r (nk x m x m)
  void fine_shares() noexcept;             // ... from the shares' shorter STFT
  void post(slot_state& st, int j, bool alone) noexcept;  // the post-filter's gains of sub-frame j
  void learn(slot_state& st, const cfloat* sub, const float* presence, bool alone) noexcept;
  void synthesise(slot_state& st, int j, std::int64_t sub_first) noexcept;
  void run_frame(slot_state& st, const cfloat* frame, const float* presence, std::int64_t frame_first) noexcept;
  void level(slot_state& st, float* hop, int n) noexcept;
  void start_level(slot_state& st) noexcept;         // a new track's first output, at one gain
  const cfloat* ring_frame(int age) const noexcept;  // age 0: this frame
  const float* ring_presence(int age) const noexcept;

  separate_options opt_;
  int m_, n_, hop_;
  int ns_, hs_, q_, off_;  // the separator's STFT: frame, hop, sub-frames per pipeline hop, first one's offset
  bool direct_;            // ... is the pipeline's
  int k0_, k1_, nk_, preroll_;
  double fs_, c_;
  std::vector<vec3> mics_;
  std::vector<double> omega_;                   // rad/s per bin (k0..k1)
  std::vector<float> synth_;                    // synthesis window, ns_
  std::vector<float> unwindow_;                 // q x ns: sub-frame window over the pipeline's window (and 1/n)
  std::vector<int> presence_lo_, presence_hi_;  // nk: the pipeline bins of each bin (for the presence)
  std::unique_ptr<inverse_real_fft> recon_;     // the pipeline frame's samples from its spectra (m)
  std::unique_ptr<real_fft> sub_fft_;           // the sub-frames' spectra (q x m)
  std::vector<cfloat> ring_;                    // (preroll+1) x q x m x nk
  std::vector<float> ring_p_;                   // (preroll+1) x nk
  mutable std::vector<cfloat> shadow_x_;        // q x m x nk: scratch of shadow()
  int ring_head_ = 0, ring_count_ = 0;
  std::vector<cfloat> mix_r_;     // nk x m x m: the mixture's running cross-spectra
  std::vector<cfloat> noise_r_;   // nk x m x m: the stationary noise's (presence 0)
  float rate_ = 0;                // recursive-average rate per frame
  float tail_decay_ = 0;          // per-hop power decay of the held tails
  float fit_rate_ = 0;            // the diffuse fit's cross-spectra: recursive-average rate per sub-frame (0: off)
  std::vector<cfloat> fit_r_;     // nk x m x m: the mixture's short-time cross-spectra (diffuse_fit_s)
  std::vector<cfloat> replay_r_;  // ... of a new track's pre-roll, replayed
  int fq_ = 0, fns_ = 0, fhs_ = 0, foff_ = 0, fnb_ = 0;  // the shares' STFT: frames per hop, frame, hop, offset, bins
  float fine_decay_ = 0;                                 // ... the tails' decay per its hop
  std::vector<float> fine_win_;                          // fq x fns: its window over the pipeline's (and 1/n)
  std::unique_ptr<inverse_real_fft> fine_inv_;           // a beam's frame samples from its spectrum
  std::unique_ptr<real_fft> fine_fft_;                   // ... its fq short frames
  std::vector<std::unique_ptr<slot_state>> slots_;
  std::vector<separated_stream> out_;
  std::vector<cfloat> chol_, solve_, model_;  // scratch: m x m, m, m x m
  std::vector<float> diffuse_;                // nk x m x m: coherence of a diffuse field, sinc(w r_ij / c)
  std::unique_ptr<inverse_real_fft> ifft_;
};

}  // namespace earshot
