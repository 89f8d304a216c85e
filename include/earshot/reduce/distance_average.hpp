// SPDX-License-Identifier: MIT
// The estimate's distance and its uncertainty (issue 14 item 4, docs/decisions.md "Distance and its
// uncertainty"): the maximum-likelihood combination of the per-frame refined distances over the frames the
// two-step average holds. Each frame measures the inverse distance u = 1/r with a standard deviation sigma_u
// (beam/peak.hpp, from the width of the beamformer's energy along distance); with independent Gaussian errors in
// u, the combination is the mean of u weighted by 1 / sigma_u^2. Two things widen it: the frames' scatter s
// about their weighted median (1.4826 times the weighted median absolute deviation), which a frame's own sigma
// does not see (a room's reflections move the maxima of neighbouring frames alike), is added to every frame's
// variance, v_i = sigma_i^2 + s^2; and a frame far from the others (a reflection taken for the source) weighs
// less, as under a Student-t error with 3 degrees of freedom (four reweighted means from the weighted median).
// The variance of the result is overlap / sum(a_i), a_i the final weights (about 1 / v_i), overlap = frame
// length / hop: overlapping frames share samples, so that many carry the information of about one. Only the active
// frames count (all, when none of them is active). The distance is 1 / u (the interval's near end where
// sigma_u > u / 2), its sigma the longer side of the 1-sigma interval in r (distance_sigma_from_inverse), both
// within the grid. process() is noexcept and allocation-free.
#pragma once

#include <vector>

#include "earshot/config/settings.hpp"

namespace earshot {

struct distance_result {
  double distance_m = 0;     ///< 1 / the combined inverse distance
  double sigma_m = 0;        ///< one standard deviation of distance_m (m)
  double inverse_sigma = 0;  ///< one standard deviation of 1 / distance (1/m)
  bool measured = false;     ///< false: no frame in the window had a finite sigma (then the largest sphere, wide)
};

class distance_average {
 public:
  distance_average() = default;  ///< holds nothing; assign a constructed one before use
  /// r_min, r_max: the smallest and largest sphere.
  distance_average(const settings& s, double r_min, double r_max);
  /// Forgets every frame (a new source).
  void clear() noexcept;
  /// Adds a frame's refined distance and its sigma in 1/r (not finite: the frame says nothing); then combines the
  /// newest `window` frames (the two-step average's window: n, or fewer after a jump restarted it).
  distance_result process(double distance_m, double inverse_sigma, bool active, int window) noexcept;

 private:
  struct entry {
    double u = 0, w = 0;
    bool active = false;
    double key = 0;  // for sorting
  };
  std::vector<entry> ring_;
  std::vector<entry> used_;  // the frames combined, in any order (scratch)
  // The weighted median of used_[0..count) u (or of |u - centre|); reorders used_.
  double weighted_median(std::size_t count, bool of_deviation, double centre) noexcept;
  int next_ = 0, seen_ = 0;
  double u_min_ = 0.1, u_max_ = 1;
  double overlap_ = 1;  // frames per independent frame: frame length / hop, at least 1
};

}  // namespace earshot
