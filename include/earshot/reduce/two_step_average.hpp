// SPDX-License-Identifier: MIT
// The paper's estimate (section 3.4): the mean energy per grid point over the last n frames, then the
// energy-weighted mean position of the l points with the highest mean energy; none until n frames were seen.
// A moved source restarts the window: when the last jump_frames active frames (active: holding a source, not
// only a steady fan or silence: detect/activity) lie within jump_span_frames of now, the newest being this one,
// and have their strongest points in one direction (within jump_spread_deg of the newest) that lies over
// jump_angle_deg from the estimate, and the move shows in the window's own energies: at the new place (the
// grid point of the newest strongest one) those frames' mean energy is at least jump_new_ratio times that of
// the window's frames before them (the source was not sounding there before; a steady fan heard in a talker's
// pauses was), and at the old one (the window's best point) it is no higher than before. The average then
// keeps only the frames from the first of them and grows back to n, so the estimate follows a jump within
// jump_frames to jump_span_frames hops instead of trailing it for up to n (docs/decisions.md, "The estimate
// after a jump").
// The mean position is taken over those of the l best points that lie within jump_angle_deg of the best one:
// with two sources in the window (two talkers, a talker and a fan) the l best points hold both places, and
// their mean would be a place between them (docs/decisions.md, "The estimate after a jump").
// process() is noexcept and allocation-free.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/beam/lag_search.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/core/fold.hpp"

namespace earshot {

/// Two ways to the same figures: from whole maps (process(map): any beamformer), or, with the frequency-domain
/// beamformer, from its correlations (process(rows, ...)). A map is linear in the pairs' upsampled correlations,
/// so the sum of the last n maps is the map of the sum of their correlations (each scaled by its frame's 1 / S);
/// the l best points of that sum are found coarse to fine (beam/lag_search.hpp) without any whole map. Equal to
/// the map path up to float round-off (the sums are taken in a different order).
class two_step_average {
 public:
  static constexpr int jump_frames = 3;
  static constexpr double jump_angle_deg = 25.0;
  static constexpr double jump_spread_deg = 12.0;
  static constexpr double jump_new_ratio = 1.5;
  static constexpr int jump_span_frames = 2 * jump_frames;

  two_step_average(const settings& s, const sphere_grid& grid);
  /// The correlation path: `row_values` = pairs x upsampled lags per frame (srp_frequency::layout()).
  two_step_average(const settings& s, const sphere_grid& grid, std::size_t row_values);
  /// Adds a frame's map, the position of its strongest point and whether the frame is active; sets has_estimate
  /// and estimate.
  void process(const energy_map& map, vec3 strongest, const activity_result& act, bool& has_estimate, vec3& estimate) noexcept;
  /// Adds a frame's correlations `rows` (row_values of them) times `scale`, searched with `search`.
  void process(const float* rows, float scale, lag_search& search, vec3 strongest, const activity_result& act,
               bool& has_estimate, vec3& estimate) noexcept;
  /// Frames in the average now: n, or fewer after a restart.
  int window() const noexcept { return window_; }
  /// How many times a jump restarted the window.
  std::int64_t restarts() const noexcept { return restarts_; }

 private:
  const sphere_grid& grid_;
  ambiguity_fold fold_;  // positions averaged in the half a flat or straight array reports
  int n_, l_;
  std::size_t width_;            // values per frame: grid points, or row_values
  std::vector<float> history_;   // n x width_
  std::vector<double> sum_;      // width_
  std::vector<float> sum_rows_;  // the correlation path: sum_ in float, to search
  std::vector<lag_search::hit> hits_;
  std::vector<std::uint32_t> order_;  // the best points, best first
  std::vector<double> best_;          // their summed energies
  double same_place_cos_;             // cos(jump_angle_deg)
  struct recent_frame {
    vec3 strongest;      // the frame's strongest point
    std::int64_t frame;  // its number (frames_ when it came)
  };
  std::array<recent_frame, jump_frames> recent_{};  // the last jump_frames active frames, a ring
  int next_ = 0, window_ = 0, since_exact_ = 0;
  std::int64_t frames_ = 0, active_count_ = 0, restarts_ = 0;  // frames and active frames seen
  // Into history_ and sum_; whether an estimate is due (n frames seen, or a restart).
  bool add(const float* values, float scale, vec3 strongest, const activity_result& act) noexcept;
  void recompute_sum() noexcept;  // sum_ over the newest window_ frames
  // `search`: the correlation path's (history_ holds rows), or null (history_ holds maps).
  // How many frames back a jump began (the restarted window), or 0 for none.
  int jump_span(vec3 estimate, const lag_search* search) const noexcept;
  double recent_energy(const lag_search* search, std::size_t p) const noexcept;  // mean over recent_'s frames
  // Whether it restarted (then sum_ holds the frames from the first of the jump's).
  bool restart_if_jumped(vec3 estimate, const lag_search* search) noexcept;
  std::size_t nearest_point(vec3 direction) const noexcept;  // the grid point whose folded position is nearest
  // Energy of grid point p in history_'s frame `slot`.
  double frame_energy(const lag_search* search, std::size_t slot, std::size_t p) const noexcept;
  // Mean energy of grid point p over the frames from..to-1 back (1: the newest).
  double point_energy(const lag_search* search, std::size_t p, int from, int to) const noexcept;
  vec3 map_estimate() noexcept;
  vec3 rows_estimate(lag_search& search) noexcept;
  // Of order_'s first `kept` (best first), those within jump_angle_deg of the best, moved to the front; how many.
  std::size_t keep_best_maximum(std::size_t kept) noexcept;
  vec3 weighted_mean(std::size_t kept) noexcept;  // from order_ and best_ (kept of them, l + 1 at most)
};

}  // namespace earshot
