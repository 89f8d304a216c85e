// SPDX-License-Identifier: MIT
// Precedence for impulsive sounds (issue 14 item 2, docs/decisions.md "Precedence"): after a sharp onset (a door
// slam, a clap, a dropped object) a room's reflections arrive for the length of its reverberation, and in the
// frames after the onset the beamformer's maximum points at them (a wall image as strong as the decaying direct
// sound). Listeners localise such a sound where its first wavefront came from. So: a frame whose filtered energy
// rises above rise_ratio times the largest of the two frames before it (10 dB: an impulsive onset, or a word
// after a pause) starts a hold of the frame's refined position; while the energy then decays, frame by frame,
// for at most hold_s, each frame reports the held direction as its peak and refined point (the pipeline keeps the
// frame's own refined distance and its sigma); the first frame
// whose energy does not fall (a sound that goes on, another that starts) ends the hold, as does hold_s.
// A frame that rises further during the hold (an onset on the low-weight edge of the first window) moves the hold
// to itself. Only the reported peak and refined point are held: the potential sources (the tracker's input), the
// activity and the two-step average see each frame as it is, except that during a hold the potential sources
// away from the held direction may not start a track (the pipeline clears their may_start). process() is noexcept and
// allocation-free.
#pragma once

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

class precedence_hold {
 public:
  explicit precedence_hold(const settings& s);
  /// The filtered energy of the frame (sum over channels and bins of the gain-weighted power), whether the frame
  /// is active, and its refined position and grid index. Returns true when the frame is in a hold; then
  /// `position` and `grid_index` hold the onset's.
  bool process(double energy, bool active, vec3& position, int& grid_index) noexcept;

  /// The filtered energy of a frame's spectra (what process() takes).
  static double frame_energy(const spectra& x) noexcept;
  /// During a hold, maxima farther than this from the held direction are reflections: they start no track.
  static constexpr double own_direction_deg = 10.0;

 private:
  double rise_ratio_ = 10.0;
  int hold_frames_ = 5;
  double prev_[2] = {0.0, 0.0};  // the two frames before this one
  bool holding_ = false;
  int held_for_ = 0;
  double held_energy_ = 0.0;
  vec3 position_;
  int grid_index_ = 0;
};

}  // namespace earshot
