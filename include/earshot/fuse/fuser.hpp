// SPDX-License-Identifier: MIT
// Fusion of several arrays' tracks into one set of sources in the world (docs/fuse.md). Input, per aligned step:
// each array's tracks as bearing rays (fuse/triangulate.hpp) with the array's track ids. Output: fused sources with
// stable ids, world positions, their uncertainty and the arrays that see them.
//   - Direction uncertainty of each array track: its measured scatter (the angle between its direction and a
//     running mean of it) combined with a floor for what scatter cannot show (bias) and with the growth of a
//     coasting track's error: a track whose activity is low carries the array tracker's prediction, not a
//     measurement, and its direction drifts from the source as the time since its last active frame grows,
//     sqrt(floor^2 + scatter^2 + (coast rate x time since active)^2).
//   - Association: a fused source keeps the array tracks it was made from while their rays stay within a gate of
//     its position (so an array's id switch cannot move it); other tracks join the source whose predicted position
//     their ray passes closest (normalised residual within the gate, one track per array per source); the rest
//     are paired across arrays by the smallest total residual of their triangulation and of the distances it
//     implies against the arrays' own (exhaustive for a few tracks), and a pair within the gate starts a new
//     fused source.
//   - Position: the weighted least squares of the rays and of the source's predicted position (its last position,
//     its covariance grown with time; optionally a constant velocity), so a source seen by one array only
//     (the other missing) goes on from the prediction along that array's ray, its sigma growing, and takes the other
//     array's ray again when it returns.
//   - A fused source is reported once it was updated in confirm_steps steps and while it is updated; it is removed
//     after drop_after_s without an update.
// Pure: no clock, no network; the caller gives each step's stamp. Not real-time code.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "earshot/fuse/triangulate.hpp"

namespace earshot::fuse {

/// One array track in a step.
struct observation {
  long long track_id = 0;        ///< the array's own track id
  vec3 origin;                   ///< the array centre in the world (m)
  vec3 direction;                ///< unit, world frame
  double range_m = 0.0;          ///< the array's distance estimate (m)
  double activity = 1.0;         ///< the track's activity in [0, 1]
  std::optional<double> speech;  ///< the track's speech probability, when the array gives it
};

/// One array's frame in an aligned step.
struct array_observations {
  std::string array;
  double t_s = 0.0;  ///< the array's own stamp
  std::vector<observation> tracks;
};

struct fuser_options {
  double direction_sigma_deg = 3.0;  ///< floor of every track's direction uncertainty (bias, unmeasured)
  double scatter_alpha = 0.1;        ///< weight of a new frame in a track's running mean direction and scatter
  /// Growth of a track's direction uncertainty per second since its last frame with activity >= 0.5 (a coasting
  /// track is the array tracker's prediction; docs/fuse.md "Coasting tracks").
  double coast_sigma_deg_per_s = 10.0;
  /// Whether a coasting track's ray (activity < 0.5) counts in the position when another array's track of the same
  /// source is active; off: it then only keeps its membership (docs/fuse.md "Coasting tracks").
  bool coasting_rays_beside_active = false;
  /// The arrays' own distance, sigma = max(range_sigma_min_m, this x range): weak on purpose, since a single
  /// array's distance is biased in reverberation (shorter); it only keeps one ray's position finite along it.
  double range_sigma_fraction = 1.0;
  double range_sigma_min_m = 5.0;
  double gate = 3.5;          ///< normalised residual (sigmas) for a track to join a source
  double keep_gate = 5.0;     ///< for a source to keep a track it already has
  double birth_gate2 = 16.0;  ///< total normalised squared residual of a new pair
  /// A new pair's distances from each array against the arrays' own, as (ln(distance / own) / this)^2 added to
  /// its cost: the arrays' distances are biased but ordered, which tells a true pair from a ghost (the crossing
  /// of two different sources' rays) that two talkers and two arrays always also make.
  double birth_range_sigma_log = 0.5;
  double process_noise_m2_per_s = 0.05;  ///< growth of a source's position variance per second, per axis
  /// Predict with a velocity learnt from the fixes' displacement over velocity_window_s. Off: the prediction is
  /// the last position (a random walk with process_noise_m2_per_s). The fixes' wander along the worst-conditioned
  /// axis (0.2-0.5 m) over 1 s makes velocities of 0.3-0.5 m/s that a standing talker does not have, and they
  /// carry a source seen by one array along its ray (docs/fuse.md "Prediction").
  bool constant_velocity = false;
  double max_speed_m_s = 2.5;            ///< velocity estimates are clamped to this
  double velocity_window_s = 1.0;        ///< velocity = displacement of the position over this time (s)
  double drop_after_s = 1.0;             ///< a source not updated this long is removed
  int confirm_steps = 3;                 ///< updates before a source is reported
  double min_separation_m = 0.3;         ///< no new source this close to an existing one
  double max_range_m = 20.0;             ///< triangulated points farther from an array are rejected
};

struct fused_source {
  long long id = 0;
  vec3 position;  ///< world (m)
  double sigma_m = 0.0;
  std::vector<std::string> arrays;  ///< those whose tracks updated it in this step, sorted
  std::optional<double> speech;     ///< the largest speech probability among them, when given
};

class fuser {
 public:
  explicit fuser(fuser_options opt = {}) : opt_(opt) {}

  /// One aligned step at stamp t_s (non-decreasing). `frames` holds the arrays present in the step; `num_live`
  /// is how many arrays are delivering at all (1: a new source may start from one array alone).
  std::vector<fused_source> step(double t_s, const std::vector<array_observations>& frames, int num_live);

  std::size_t num_sources() const noexcept { return tracks_.size(); }

 private:
  struct track {
    long long id = 0;
    vec3 x, v;
    mat3 p;
    double t_s = 0.0;  ///< of the last update
    int updates = 0;
    bool confirmed = false;
    std::map<std::string, long long> members;      ///< array -> its track id
    std::vector<std::pair<double, vec3>> history;  ///< (t, position) over the last velocity_window_s
  };
  struct scatter {
    vec3 mean;  ///< running mean direction (not normalised)
    double var_rad2 = 0.0;
    double t_s = 0.0;
    double active_t_s = 0.0;  ///< stamp of the track's last frame with activity >= 0.5
  };
  bearing to_bearing(const std::string& array, const observation& o, double t_s);

  fuser_options opt_;
  std::vector<track> tracks_;
  std::map<std::pair<std::string, long long>, scatter> scatter_;
  long long next_id_ = 1;
};

}  // namespace earshot::fuse
