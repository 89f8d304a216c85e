// SPDX-License-Identifier: MIT
// Noise reduction in the filter stage (paper section 3.2; issue 6): per band bin, a noise power estimate that
// follows slow changes by minima-controlled recursive averaging (MCRA, Cohen & Berdugo 2001) of the power averaged
// over the channels, and a Wiener gain from a decision-directed a-priori SNR (Ephraim & Malah), written into
// spectra::gains (multiplying what is there). The beamformer applies the gains after its PHAT weighting, so
// stationary noise (a fan, air conditioning) loses its weight in the cross-spectra, as ref. [6] does.
// In: num_channels x num_bins spectra of one frame (one frame per hop). process() is noexcept, allocation-free
// and real-time safe.
#pragma once

#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

class noise_reducer {
 public:
  noise_reducer(const settings& s, int first_bin, int last_bin);
  void process(spectra& inout) noexcept;
  /// Noise power estimate of bin k (mean over channels of |X|^2), for tests.
  float noise_power(int k) const noexcept { return noise_[static_cast<std::size_t>(k - first_)]; }

 private:
  int first_, last_, window_frames_;
  double hop_s_ = 0.05;
  int frames_ = 0, since_reset_ = 0;
  std::vector<float> smoothed_, minimum_, running_min_, presence_, noise_, prev_gain2_snr_, gain_;
};

}  // namespace earshot
