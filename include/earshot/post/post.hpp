// SPDX-License-Identifier: MIT
// Post-processing of the beamformer's energy maps (paper section 3.4):
// - find_peak: the grid point of maximum energy.
// - activity_detector: whether a frame holds a sound source. The peak energy is compared with the level that
//   uncorrelated noise alone would reach (energy_map::noise_sigma, a CFAR-like test that needs no calibration)
//   and with an adaptive floor: the minimum of that ratio over the last floor_window_s seconds (minimum
//   statistics), so that a sound that never stops (a fan, steady background) stops counting as a source.
// - two_step_average: the paper's estimate: mean energy per point over the last n frames, then the
//   energy-weighted mean position of the l points with the highest mean energy. Null until n frames were seen.
// - sector_mapper: eq. (6): sectors x distance fields x height layers, values in [0, 1].
// All process() calls are noexcept and allocation-free after construction.
#pragma once

#include <cstdint>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

struct peak_result {
  std::size_t index = 0;
  float energy = 0.0f;
};
peak_result find_peak(const energy_map& map) noexcept;

/// The peak refined between grid points: a local search of the beamformer energy in direction (down to a
/// quarter of a degree) and in distance (log-spaced between the smallest and largest sphere), alternated twice.
/// `grid_index` is the grid point nearest to the refined maximum: on the sphere nearest the refined distance, in
/// the grid direction nearest the refined direction. Deciding the sphere after refining keeps the grid's
/// direction quantisation (about 2 degrees, worth a sample of delay on a 0.2 m array) from choosing the sphere.
struct refined_peak {
  vec3 position;
  float energy = 0.0f;
  std::size_t grid_index = 0;
};

class srp_beamformer;

class peak_refiner {
 public:
  peak_refiner(const settings& s, const sphere_grid& grid);
  refined_peak refine(const srp_beamformer& beam, std::size_t peak_index) const noexcept;

 private:
  const sphere_grid& grid_;
  std::vector<double> radii_;  // candidate distances
  double step_deg_;            // first direction step
};

struct activity_result {
  bool active = false;
  float probability = 0.0f;  ///< smooth version of `active`, in [0, 1]
  float snr = 0.0f;          ///< peak energy / noise sigma
  float floor = 0.0f;        ///< adaptive floor of snr (0 until the floor window has filled)
};

class activity_detector {
 public:
  explicit activity_detector(const settings& s);
  void process(float peak_energy, float noise_sigma, activity_result& out) noexcept;

 private:
  double threshold_, ratio_;
  int sub_len_, num_sub_;
  std::vector<float> sub_min_;
  int sub_pos_ = 0, sub_count_ = 0, filled_ = 0;
  float current_min_;
};

class two_step_average {
 public:
  two_step_average(const settings& s, const sphere_grid& grid);
  /// Adds a frame's map; sets has_estimate and estimate.
  void process(const energy_map& map, bool& has_estimate, vec3& estimate) noexcept;
  /// The mean energy per point over the frames in the window (valid once n frames were seen).
  const std::vector<double>& mean_sum() const noexcept { return sum_; }

 private:
  const sphere_grid& grid_;
  int n_, l_;
  std::vector<float> history_;  // n x points
  std::vector<double> sum_;
  std::vector<std::uint32_t> order_;
  int next_ = 0, seen_ = 0;
};

class sector_mapper {
 public:
  sector_mapper(const settings& s, const sphere_grid& grid);
  /// Updates the maps with this frame's energies, weighted by the frame's activity probability.
  void process(const energy_map& map, float activity_probability) noexcept;
  int num_layers() const noexcept { return num_layers_; }
  int num_sectors() const noexcept { return num_sectors_; }
  int num_fields() const noexcept { return num_fields_; }
  const std::vector<double>& heights() const noexcept { return heights_; }
  /// values()[(layer * sectors + sector) * fields + field]
  const std::vector<float>& values() const noexcept { return values_; }
  /// Cell of a position (for tests and the viewer): layer, sector, field.
  void cell_of(vec3 p, int& layer, int& sector, int& field) const noexcept;
  std::size_t cell_index(int layer, int sector, int field) const noexcept {
    return (static_cast<std::size_t>(layer) * num_sectors_ + sector) * num_fields_ + field;
  }

 private:
  int num_layers_, num_sectors_, num_fields_;
  double alpha_;
  std::vector<double> heights_, borders_;
  std::vector<std::uint32_t> cell_;   // per grid point
  std::vector<float> count_;          // points per cell
  std::vector<float> accum_, values_;
};

}  // namespace earshot
