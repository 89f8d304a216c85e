// SPDX-License-Identifier: MIT
// Tracking of several simultaneous moving sources (paper section 3, Fig. 3; ref. [6], Valin, Michaud, Rouat 2007,
// its particle filter): a particle filter per tracked source, fed each frame with the potential sources of
// track/potential.hpp (positions O_q, probabilities P_q, novelty).
//
// State of a particle: position (m) and velocity (m/s) in the array frame (core/geometry.hpp). Dynamics, ref. [6]'s
// excitation-damping model: v <- a v + b r F, p <- p + dt v, a = exp(-alpha dt), b = beta sqrt(1 - a^2),
// F ~ N(0, I3), dt = the hop, with three kinds of particle in fixed shares (by slot): stationary (alpha 2/s,
// beta 0.04; 20 %), constant velocity (alpha 0.05/s, beta 0.3; 40 %) and accelerating (alpha 0.5/s, beta 0.8;
// 40 %). Ref. [6] moves particles on the unit sphere; here the excitation is scaled by the particle's distance r,
// so beta is in rad/s at any distance, and the distance is kept within the grid's smallest and largest radii.
// Ref. [6]'s beta of 0.2 for the two moving kinds is raised so that a track keeps up with a source on a 30 deg/s
// arc that turns back.
//
// Observation model p(O_q | x), relative to the uniform density of false and new observations (1 / (4 pi) per
// steradian, uniform in 1/r between the radii): tight in direction, loose in distance. In direction, a mixture of
// von Mises-Fisher densities of the angle between the particle's and the observation's directions: 80 % with
// sigma = tracker.direction_sigma_deg, 20 % with 4 sigma (ref. [6] uses a similar mixture); the maxima after the
// first get 2 sigma for the narrow part (their directions are worse: the suppression of a stronger source cuts
// into their lobes). In distance, a Gaussian in 1/r with sigma tracker.inverse_distance_sigma (1/m): the wavefront
// curvature that a small array measures, so the width in distance grows as r^2. Plus 0.1 % of the uniform density.
//
// Data association as in ref. [6]: every assignment f of the observations (P_q >= 0.001) to "false
// detection", "new source" or one of the tracked sources j, each j taking at most one observation, gets
//   P(f | O) ~ prod_q p(O_q | f(q)) P(f(q)),  P(false) = 1 - P_q nu_q,  P(new) = P_q nu_q tracker.new_source_prior,
//   P(j) = P_q P(E_j) P(A_j),  p(O_q | false) = p(O_q | new) = uniform,  p(O_q | j) = sum_i w_ji p(O_q | x_ji),
// with nu_q the observation's novelty (1 for the first maximum; what is not novel in a later maximum counts as a
// false detection, but may still be a tracked source). All hypotheses are enumerated (options below 1e-7 of the
// best for an observation pruned) and summed into P_qj and P_j = sum_q P_qj. Particle weights:
// w_ji <- w_ji [(1 - P_j) + sum_q P_qj p(O_q | x_ji) / p(O_q | j)], normalised; systematic resampling when the
// effective sample size 1 / sum w^2 falls below tracker.resample_threshold times the particle count.
// Existence (ref. [6]): P(E_j) <- P_j + (1 - P_j) P0 P(E_j) / (1 - (1 - P0) P(E_j)), with P0 = 0.75 and P(E_j) at
// most 0.95: unobserved, its odds fall by P0 per frame. Activity (ref. [6]): a two-state Markov chain (stays
// with probability 0.9 per frame), updated with the odds P_j / (1 - P_j).
//
// Life of a track: an observation whose "new source" probability exceeds 0.5 starts a tentative track (particles
// spread around it by the observation model's sigmas); it is confirmed, given an id (1, 2, ...: see Ids below)
// and reported once it has been observed (P_j > 0.5) in tracker.confirm_frames frames, the first
// included; it is dropped if its existence falls below 0.25 before. A confirmed track is removed once its
// existence has stayed below 0.5 for tracker.remove_after_s. With the defaults (50 ms hop) an unobserved track
// is removed 0.9 s after its last observation: a talker's pauses (up to about 0.8 s) keep their track, a source
// that stops loses it within 1 s. That hold is earned by evidence (as in track-score track management): the cap
// on the existence (its odds, 19 at most) and the time below 0.5 before removal both grow in proportion to the
// time the source has been observed, reaching their full values after 1 s of observation. A track built on a
// few frames, such as the reflections that follow a door slam for 0.2-0.4 s, is removed about 0.5 s after its
// last observation instead of 0.9 s. At most tracker.max_sources tracks (tentative included) are held.
// Ids: 1, 2, ... in order of confirmation, reused only by re-identification. Every track keeps the direction
// where its source was last heard (its estimate in the last frame with P_j > 0.5; an unheard track's particles
// drift, by up to 20-30 degrees over a second). A confirmed track that is removed is remembered for
// tracker.reidentify_s (its id and that direction; not its distance, which is loose beyond about 1.5 m). A track
// being confirmed whose estimated direction is within tracker.reidentify_deg of such a direction takes the
// closest one's id: of a remembered track (whose memory is cleared), or of a confirmed track that has lost its
// source (not observed since the new track's first frame, not yet removed), which is then removed: the new track
// is the same source, heard again. So a talker who pauses and resumes at the same place keeps the id; a source
// that starts elsewhere, or later, gets the next new id. No two tracks hold an id at once. At most max_tracks
// tracks are remembered (when full, the oldest is forgotten).
// Reported position: the particles' weighted mean direction; velocity: the weighted mean velocity. Distance
// (issue 14 item 4): the maximum-likelihood combination in 1/r (reduce/distance_average.hpp) of the distances
// of the observations the track took (the most probable one in each frame where it was observed, P_j > 0.5)
// over the last average.n frames, each with its own measured sigma (beam/peak.hpp), and distance_sigma_m from
// that combination; with no observation in that window, 1 / (weighted mean of the particles' 1/r) and their
// spread in 1/r turned into metres by distance_sigma_from_inverse (beam/peak.hpp).
//
// All memory is allocated in the constructor; process() is noexcept and allocation-free (real-time safe). The
// random numbers come from track_rng seeded with tracker.seed, so a run repeats exactly.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "earshot/beam/potential.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/reduce/distance_average.hpp"
#include "earshot/track/random.hpp"

namespace earshot {

inline constexpr int max_tracks = 16;

struct track {
  std::int64_t id = 0;          ///< 1, 2, ...; reused only by re-identification (above)
  located_point position;       ///< array frame; direction and distance as "Reported position" above
  double distance_sigma_m = 0;  ///< one standard deviation of the distance (m; see "Reported position" above)
  vec3 velocity_m_s;            ///< weighted mean of the particles' velocities
  float activity = 0.0f;        ///< P(A_j | O^t): the source is sounding now
  float existence = 0.0f;       ///< P(E_j | O^t)
  float observed = 0.0f;        ///< P_j: probability that one of this frame's potential sources is this one
  float speech = 0.0f;          ///< probability that the source is a person talking (set by speech/speech.hpp)
  int slot = 0;                 ///< JACK track port earshot:track_<slot> carrying its separated stream (0: none)
};

struct track_set {
  std::array<track, max_tracks> items{};
  int count = 0;  ///< confirmed tracks, in order of id
};

class tracker {
 public:
  /// dt is the hop (settings::hop_samples / sample_rate_hz); distances are kept within the grid's radii.
  explicit tracker(const settings& s);
  void process(const potential_set& observations, track_set& out) noexcept;

  /// Tracks held, tentative ones included (for tests).
  int num_tracks() const noexcept { return num_active_; }
  int num_particles() const noexcept { return n_; }

 private:
  struct filter {
    bool used = false, confirmed = false;
    std::int64_t id = 0;
    int observed_frames = 0;
    double observed_s = 0;   // time in frames where this source was observed (P_j > 0.5): its evidence
    double low_s = 0;        // time existence has been below the removal level
    vec3 heard;              // unit direction of the estimate in the last frame the source was observed (P_j > 0.5)
    int unheard_frames = 0;  // frames since then
    float existence = 0, activity = 0, observed = 0;
    std::vector<float> px, py, pz, vx, vy, vz, w;
    std::vector<float> ux, uy, uz, rho;                 // unit direction and 1 / distance of each particle
    std::vector<float> lik;                             // Q x n: p(O_q | x_i) / uniform
    std::array<double, max_potential_sources> p_obs{};  // p(O_q | j) / uniform
    distance_average distance;  // its observations' distances over the last average.n frames, combined in 1/r
    distance_result measured;   // this frame's combination
  };

  /// A removed confirmed track, remembered for re-identification (id 0: a free entry).
  struct removed_track {
    std::int64_t id = 0;
    vec3 direction;          // unit vector, array frame: where its source was last heard
    std::int64_t frame = 0;  // frame of removal (frame_)
  };

  void spawn(filter& f, vec3 at) noexcept;
  void confirm(filter& f) noexcept;         // gives it a removed or lost track's id (re-identification), or a new one
  void remember(const filter& f) noexcept;  // as it is removed
  /// Unit direction of the filter's estimate (the weighted mean of the particles' directions).
  vec3 direction(const filter& f) const noexcept;
  void predict(filter& f) noexcept;
  void likelihoods(filter& f, const potential_set& obs) noexcept;
  void associate(const potential_set& obs) noexcept;
  void enumerate(int q, double prob, std::uint32_t used) noexcept;
  void update_weights(filter& f, int slot) noexcept;
  void resample(filter& f) noexcept;
  void estimate(const filter& f, track& out) const noexcept;
  /// Adds this frame's observation of the filter (if any) to its distance combination.
  void measure_distance(filter& f, int slot, const potential_set& obs) noexcept;

  int n_;
  int q_max_;
  int max_sources_;
  double dt_;
  double r_min_, r_max_, rho_min_, rho_max_;
  float kappa_, wide_kappa_, inv_two_var_rho_, peak_density_;  // observation model
  float sigma_dir_rad_, sigma_rho_;
  double new_prior_;
  int confirm_frames_;
  int average_frames_ = 1;  // the distance combination's window (average.n)
  double remove_after_s_;
  double reidentify_s_, cos_reidentify_;
  double resample_threshold_;
  std::array<float, 3> a_{}, b_{};  // per kind of particle
  std::vector<std::uint8_t> kind_;  // per particle slot
  std::vector<filter> filters_;
  int num_active_ = 0;
  std::int64_t next_id_ = 1;
  std::int64_t frame_ = 0;  // frames processed
  std::array<removed_track, max_tracks> removed_{};
  track_rng rng_;
  std::vector<float> scratch_;  // resampling: 6 x n
  std::vector<double> cumulative_;

  // Association state for the current frame.
  static constexpr int num_options = 2 + max_tracks;  // 0: false, 1: new, 2 + slot: track
  int num_obs_ = 0;
  std::array<int, max_potential_sources> obs_index_{};
  std::array<std::array<double, num_options>, max_potential_sources> factor_{}, marginal_{};
  std::array<std::array<int, num_options>, max_potential_sources> options_{};
  std::array<int, max_potential_sources> num_options_{}, choice_{};
  double total_ = 0;
};

}  // namespace earshot
