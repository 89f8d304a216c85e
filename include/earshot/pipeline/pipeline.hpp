// SPDX-License-Identifier: MIT
// The one explicit pipeline (docs/architecture.md "Stages"): for one analysis frame,
// stft -> band filter -> SRP (frequency or time domain) -> peak -> activity -> two-step average -> sector maps
// -> potential sources -> tracker (track/potential.hpp, track/tracker.hpp; when tracker.enabled) -> speech
// probability of each track (speech/speech.hpp).
// Deterministic; times each stage. process() is noexcept and allocation-free after construction (real-time
// safe apart from the time-domain beamformer's cost).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/beam/peak.hpp"
#include "earshot/beam/potential.hpp"
#include "earshot/beam/srp.hpp"
#include "earshot/beam/tdoa.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"
#include "earshot/core/fold.hpp"
#include "earshot/detect/activity.hpp"
#include "earshot/detect/precedence.hpp"
#include "earshot/dsp/stft.hpp"
#include "earshot/filter/band_pass.hpp"
#include "earshot/reduce/distance_average.hpp"
#include "earshot/reduce/sector_maps.hpp"
#include "earshot/reduce/two_step_average.hpp"
#include "earshot/speech/speech.hpp"
#include "earshot/track/tracker.hpp"

namespace earshot {

struct frame_result {
  std::int64_t frame = 0;
  double t_s = 0;  ///< centre of the frame, seconds from the start of the input
  bool active = false;
  activity_result activity;
  located_point peak;     ///< grid point nearest the refined maximum (see post/post.hpp peak_refiner)
  float peak_energy = 0;  ///< beamformer energy of that grid point
  std::size_t peak_index = 0;
  std::size_t grid_max_index = 0;  ///< the grid point of maximum energy before refinement
  located_point refined;           ///< the refined maximum itself, between grid points
  float refined_energy = 0;
  double refined_distance_sigma = 0;  ///< m, one standard deviation of refined's distance (beam/peak.hpp)
  bool has_estimate = false;
  located_point estimate;              ///< direction: the two-step average; distance: reduce/distance_average.hpp
  double estimate_distance_sigma = 0;  ///< m, one standard deviation of estimate's distance
  bool padded = false, gap = false;
  potential_set potential;  ///< this frame's potential sources (empty when the tracker is off)
  track_set tracks;         ///< confirmed tracked sources, in order of id (empty when the tracker is off)
};

enum class stage {
  stft,
  filter,
  beamformer,
  peak,
  refine,
  activity,
  average,
  sector_maps,
  potential,
  track,
  speech,
  count
};
const char* stage_name(stage s) noexcept;

class pipeline {
 public:
  explicit pipeline(const settings& s);
  void process(const audio_frame& in, frame_result& out) noexcept;

  const settings& config() const noexcept { return settings_; }
  const sphere_grid& grid() const noexcept { return grid_; }
  const tdoa_table& tdoa() const noexcept { return tdoa_; }
  /// The half a flat or straight array reports (array.hemisphere): every position in frame_result is in it.
  const ambiguity_fold& fold() const noexcept { return fold_; }
  /// The whole map of the frame last processed (every grid point's energy) and the sector maps. With the
  /// frequency-domain beamformer, the chain itself needs neither (its maxima and the two-step average are found
  /// coarse to fine, beam/lag_search.hpp), so they are computed only once something asks for them: the first
  /// call of either computes the current frame's and turns them on for every later frame (the sector maps'
  /// recursive average starts there). keep_maps(true) turns them on from the start. Call from the thread that
  /// runs process(), between frames.
  const energy_map& energies() const noexcept {
    update_maps();
    return map_;
  }
  const sector_mapper& sectors() const noexcept {
    update_maps();
    return sectors_;
  }
  void keep_maps(bool on) noexcept { maps_on_ = on || !srp_->searches(); }
  bool maps_on() const noexcept { return maps_on_; }
  const spectra& last_spectra() const noexcept { return spectra_; }
  srp_beamformer& beamformer() noexcept { return *srp_; }
  /// Accumulated seconds per stage since construction.
  const std::array<double, static_cast<std::size_t>(stage::count)>& stage_seconds() const noexcept {
    return stage_seconds_;
  }
  std::int64_t frames_processed() const noexcept { return frames_; }

 private:
  settings settings_;
  sphere_grid grid_;
  tdoa_table tdoa_;
  stft stft_;
  band_filter band_;
  std::unique_ptr<srp_beamformer> srp_;
  peak_refiner refiner_;
  activity_detector activity_;
  precedence_hold precedence_;
  two_step_average average_;
  distance_average distance_;
  mutable sector_mapper sectors_;
  potential_finder potential_;
  tracker tracker_;
  ambiguity_fold fold_;
  speech_estimator speech_;
  spectra spectra_;
  mutable energy_map map_;
  mutable bool maps_on_ = false;       // the map and the sector maps are computed every frame
  mutable bool maps_current_ = false;  // ... and are this frame's
  float activity_probability_ = 0.0f;  // this frame's, for the sector maps
  void update_maps() const noexcept;
  std::array<double, static_cast<std::size_t>(stage::count)> stage_seconds_{};
  std::int64_t frames_ = 0;
};

}  // namespace earshot
