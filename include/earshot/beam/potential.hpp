// SPDX-License-Identifier: MIT
// Potential sources of one frame (ref. [6], Valin, Michaud, Rouat 2007, section 3.3): the Q strongest distinct
// maxima of the beamformer energy. After each maximum is found and refined (post/post.hpp peak_refiner), its
// contribution is removed from every pair's cross-correlation (srp_beamformer::suppress: lags within
// +-tracker.suppress_samples of its TDOAs are zeroed) and the map is recomputed, so that the next maximum is a
// second source and not a sidelobe of the first. A beamformer that cannot suppress (the time-domain one) falls
// back to masking the grid directions within mask_deg of the maxima already found.
//
// Each potential source carries P_q, the probability that it is a real source and not noise, from its SNR (its
// refined energy over the uncorrelated-noise level, activity_detector's calibrated statistic: about 1 for noise,
// > 6 for a source) by the activity detector's logistic: P_q = 1 / (1 + exp(-(snr - T) / (0.15 T))), with T the
// detector's threshold (the larger of activity.threshold_sigma and floor_ratio times the adaptive floor). What the
// suppression leaves of a strong source (sidelobes, near-field ghosts mixing two sources' delays) often reaches
// 1-1.5 T, a real second source mostly more (measured on two speech sources, ROMAN array), so a maximum after the
// first also carries a `novelty`, the same logistic at secondary_factor T: the tracker lets it start a new source
// only in that share (it may still confirm a source already tracked with its full P_q).
// Positions are in the array frame (core/geometry.hpp), metres.
//
// process() changes the beamformer's correlations for the frame last processed (the pipeline has used them by
// then); it does not touch the pipeline's map. noexcept and allocation-free after construction. Cost per potential
// source after the first: one suppression, one search of the grid's maximum (coarse to fine where the beamformer
// can, srp_beamformer::best: about a tenth of a map; else a whole map) and one refinement; the search stops early
// after a maximum with P_q below stop_probability (so `count` may be below Q).
#pragma once

#include <array>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/beam/peak.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

class srp_beamformer;

inline constexpr int max_potential_sources = 8;

struct potential_source {
  vec3 position;                      ///< refined maximum, array frame (m)
  float energy = 0.0f;                ///< beamformer energy there (after the suppression of the earlier ones)
  float snr = 0.0f;                   ///< energy / noise sigma
  float probability = 0.0f;           ///< P_q: probability of being a real source
  float novelty = 1.0f;               ///< share of P_q that may be a new source (1 for the first maximum)
  double inverse_distance_sigma = 0;  ///< 1/m: the refined distance's uncertainty (beam/peak.hpp); 0: unknown
  bool may_start = true;              ///< false: may be an observation of a track, but starts none (a reflection)
};

struct potential_set {
  std::array<potential_source, max_potential_sources> items{};
  int count = 0;
};

/// P_q of a potential source from its snr and the activity detector's threshold (see above).
float source_probability(float snr, float threshold) noexcept;

class potential_finder {
 public:
  potential_finder(const settings& s, const sphere_grid& grid);
  /// `first`: the frame's refined peak; `map`: the frame's energy map (read only); `activity`: the frame's
  /// activity result (for the threshold). Fills `out` with tracker.potential_sources maxima.
  void process(srp_beamformer& beam, const energy_map& map, const refined_peak& first, const activity_result& activity,
               potential_set& out) noexcept;

  static constexpr double mask_deg = 15.0;         ///< fallback mask around found maxima
  static constexpr float secondary_factor = 1.6f;  ///< threshold of the maxima after the first, times T
  /// The search stops after a maximum with a P_q below this: later ones, from a map with more removed, are weaker
  /// still (in silence, mostly no map is recomputed: measured in 31 of 40 noise frames).
  static constexpr float stop_probability = 0.1f;

 private:
  const sphere_grid& grid_;
  peak_refiner refiner_;
  int count_;
  float suppress_samples_;
  double threshold_, floor_ratio_;
  energy_map scratch_;
  std::vector<unsigned char> masked_;  // per grid direction, fallback only
};

}  // namespace earshot
