// SPDX-License-Identifier: MIT
// Plain value types passed between stages. Capacity is fixed at construction; stages fill them in place.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "earshot/core/complex.hpp"
#include "earshot/core/geometry.hpp"

namespace earshot {

/// One analysis frame of audio: planar float, channel c at samples[c * num_samples, (c + 1) * num_samples).
struct audio_frame {
  audio_frame() = default;
  audio_frame(int channels, int samples)
      : num_channels(channels), num_samples(samples),
        samples(static_cast<std::size_t>(channels) * static_cast<std::size_t>(samples), 0.0f) {}
  int num_channels = 0;
  int num_samples = 0;
  std::vector<float> samples;
  std::int64_t index = 0;         ///< hop index of this frame
  std::int64_t first_sample = 0;  ///< input sample index of samples[0]
  bool padded = false;            ///< the frame runs past the end of the input and was zero-padded
  bool gap = false;               ///< samples were dropped before this frame (capture overrun)
  float* channel(int c) noexcept { return samples.data() + static_cast<std::size_t>(c) * num_samples; }
  const float* channel(int c) const noexcept {
    return samples.data() + static_cast<std::size_t>(c) * num_samples;
  }
};

/// Spectra of one frame: channel c at bins[c * num_bins, ...). Bins are k * sample_rate / frame_samples Hz.
/// `gains` (same shape, in [0, 1]) are the filter stage's per-bin weights (band-pass, noise reduction). They are
/// kept apart from the bins because a PHAT weighting would undo any change of magnitude made to the bins.
/// `weight` and `presence` (one value per bin, shared by the channels) come from the noise reduction: the SNR
/// weight of each bin's cross-spectra in [0, 1] (1 without noise reduction) and the probability that the bin holds
/// more than stationary noise (used by the beamformer to learn the noise's cross-spectra; 1 without noise reduction).
struct spectra {
  spectra() = default;
  spectra(int channels, int bins_per_channel)
      : num_channels(channels), num_bins(bins_per_channel),
        bins(static_cast<std::size_t>(channels) * static_cast<std::size_t>(bins_per_channel)),
        gains(bins.size(), 1.0f), weight(static_cast<std::size_t>(bins_per_channel), 1.0f),
        presence(static_cast<std::size_t>(bins_per_channel), 1.0f) {}
  int num_channels = 0;
  int num_bins = 0;
  std::vector<cfloat> bins;
  std::vector<float> gains;
  std::vector<float> weight;
  std::vector<float> presence;
  float* gain(int c) noexcept { return gains.data() + static_cast<std::size_t>(c) * num_bins; }
  const float* gain(int c) const noexcept { return gains.data() + static_cast<std::size_t>(c) * num_bins; }
  cfloat* channel(int c) noexcept { return bins.data() + static_cast<std::size_t>(c) * num_bins; }
  const cfloat* channel(int c) const noexcept { return bins.data() + static_cast<std::size_t>(c) * num_bins; }
};

/// Beamformer energy for every grid point of one frame.
struct energy_map {
  energy_map() = default;
  explicit energy_map(std::size_t points) : values(points, 0.0f) {}
  std::vector<float> values;
  /// Standard deviation the peak would have from uncorrelated noise alone, in the same units as values
  /// (used by the activity detector; see beam/srp.hpp).
  float noise_sigma = 0.0f;
};

/// A position in the array frame with its derived angles (docs/contracts.md "Coordinate frame").
struct located_point {
  vec3 position;
  double azimuth_deg = 0, elevation_deg = 0, distance_m = 0;
  static located_point at(vec3 p) noexcept {
    return {p, earshot::azimuth_deg(p), earshot::elevation_deg(p), norm(p)};
  }
};

/// Whether a frame holds a source (detect/activity.hpp).
struct activity_result {
  bool active = false;
  float probability = 0.0f;  ///< smooth version of `active`, in [0, 1]
  float snr = 0.0f;          ///< peak energy / noise sigma
  float floor = 0.0f;        ///< adaptive floor of snr (0 until the floor window has filled)
};

}  // namespace earshot
