// SPDX-License-Identifier: MIT
#include "earshot/pipeline/pipeline.hpp"

#include <algorithm>
#include <chrono>

namespace earshot {

const char* stage_name(stage s) noexcept {
  switch (s) {
    case stage::stft:
      return "stft";
    case stage::filter:
      return "filter";
    case stage::beamformer:
      return "beamformer";
    case stage::peak:
      return "peak";
    case stage::refine:
      return "refine";
    case stage::activity:
      return "activity";
    case stage::average:
      return "average";
    case stage::sector_maps:
      return "sector_maps";
    case stage::potential:
      return "potential";
    case stage::track:
      return "track";
    case stage::speech:
      return "speech";
    case stage::count:
      break;
  }
  return "?";
}

pipeline::pipeline(const settings& s)
    : settings_(s),
      grid_(s.radii_m, s.recursion_depth),
      tdoa_(grid_, delay_model(s)),
      stft_(s.num_channels, s.frame_samples),
      band_(s),
      refiner_(s, grid_),
      activity_(s),
      precedence_(s),
      average_(
          s.domain == beam_domain::time
              ? two_step_average(s, grid_)
              : two_step_average(s, grid_,
                                 tdoa_.num_pairs() * static_cast<std::size_t>(lag_layout(tdoa_, s.interpolation).row))),
      distance_(s, *std::min_element(s.radii_m.begin(), s.radii_m.end()),
                *std::max_element(s.radii_m.begin(), s.radii_m.end())),
      sectors_(s, grid_),
      potential_(s, grid_),
      tracker_(s),
      fold_(s.mics_array_frame(), s.hemisphere),
      speech_(s),
      spectra_(s.num_channels, s.frame_samples / 2 + 1),
      map_(grid_.num_points()) {
  if (s.domain == beam_domain::time)
    srp_ = std::make_unique<srp_time>(s, grid_);
  else
    srp_ = std::make_unique<srp_frequency>(s, tdoa_);
  maps_on_ = !srp_->searches();
}

void pipeline::update_maps() const noexcept {
  if (maps_current_ || frames_ == 0) {
    maps_on_ = true;
    return;
  }
  maps_on_ = true;
  maps_current_ = true;
  if (srp_->searches()) srp_->frame_map(map_);
  sectors_.process(map_, activity_probability_);
}

void pipeline::process(const audio_frame& in, frame_result& out) noexcept {
  using clock = std::chrono::steady_clock;
  auto mark = clock::now();
  auto lap = [&](stage st) {
    const auto now = clock::now();
    stage_seconds_[static_cast<std::size_t>(st)] += std::chrono::duration<double>(now - mark).count();
    mark = now;
  };
  stft_.process(in, spectra_);
  lap(stage::stft);
  band_.process(spectra_);
  lap(stage::filter);
  // With a beamformer that searches (the frequency domain), the maxima and the average come from its
  // correlations, coarse to fine, and the whole map only when maps are on; the others give the map.
  auto* freq = srp_->searches() ? static_cast<srp_frequency*>(srp_.get()) : nullptr;
  if (freq != nullptr)
    srp_->prepare(spectra_, map_);
  else
    srp_->process(spectra_, map_);
  lap(stage::beamformer);
  peak_result pk;
  if (freq != nullptr)
    srp_->best(1, &pk);
  else
    pk = find_peak(map_);
  lap(stage::peak);
  const refined_peak rp = refiner_.refine(*srp_, pk.index, map_.noise_sigma);
  out.peak_energy = freq != nullptr ? srp_->grid_energy(rp.grid_index) : map_.values[rp.grid_index];
  lap(stage::refine);
  activity_.process(pk.energy, map_.noise_sigma, out.activity);
  // Precedence: in the decay after an impulsive onset, the reported point stays where the first wavefront came
  // from (detect/precedence.hpp); the average, the potential sources and the tracker see the frame as it is.
  vec3 reported = rp.position;
  int reported_index = rp.grid_index;
  const bool held =
      precedence_.process(precedence_hold::frame_energy(spectra_), out.activity.active, reported, reported_index);
  if (held) reported = norm(rp.position) * normalized(reported);  // the onset's direction, this frame's distance
  lap(stage::activity);
  vec3 est;
  const vec3 strongest = fold_.apply(grid_.points()[pk.index]);  // compared with the (folded) estimate
  if (freq != nullptr)
    average_.process(freq->frame_rows(), freq->frame_scale(), freq->search(), strongest, out.activity, out.has_estimate,
                     est);
  else
    average_.process(map_, strongest, out.activity, out.has_estimate, est);
  // The estimate's distance: the per-frame refined distances combined in 1/r over the average's window.
  const distance_result dist =
      distance_.process(norm(rp.position), rp.inverse_distance_sigma, out.activity.active, average_.window());
  if (out.has_estimate && norm(est) > 0) est = dist.distance_m * normalized(est);
  lap(stage::average);
  activity_probability_ = out.activity.probability;
  maps_current_ = false;
  ++frames_;
  if (maps_on_) update_maps();
  lap(stage::sector_maps);
  if (settings_.tracker.enabled) {
    // After every use of this frame's correlations: the search for further sources suppresses them.
    potential_.process(*srp_, map_, rp, out.activity, out.potential);
    // In a precedence hold the maxima away from the onset's direction are its reflections: they may still be
    // observations of tracks that exist, but none of them starts a new one (issue 14 item 2: the tail of a door
    // slam started a track at a wall image). No reflection arrives within a few degrees of the direct sound but
    // at grazing incidence; 10 degrees is twice the target the held direction itself meets.
    if (held)
      for (int i = 0; i < out.potential.count; ++i) {
        auto& q = out.potential.items[static_cast<std::size_t>(i)];
        q.may_start = angle_between_deg(q.position, reported) <= precedence_hold::own_direction_deg;
      }
    if (fold_.folds())
      for (int i = 0; i < out.potential.count; ++i)
        out.potential.items[static_cast<std::size_t>(i)].position =
            fold_.apply(out.potential.items[static_cast<std::size_t>(i)].position);
    lap(stage::potential);
    tracker_.process(out.potential, out.tracks);
    if (fold_.folds())  // a track's particles may drift across the mirror plane
      for (int i = 0; i < out.tracks.count; ++i) {
        auto& t = out.tracks.items[static_cast<std::size_t>(i)];
        t.position = located_point::at(fold_.apply(t.position.position));
      }
    lap(stage::track);
    speech_.process(spectra_, tdoa_.model(), out.tracks);
    lap(stage::speech);
  } else {
    out.potential.count = 0;
    out.tracks.count = 0;
  }

  out.frame = in.index;
  out.t_s = (static_cast<double>(in.first_sample) + 0.5 * settings_.frame_samples) / settings_.sample_rate_hz;
  out.active = out.activity.active;
  out.grid_max_index = pk.index;
  out.peak_index = reported_index;
  out.peak = located_point::at(fold_.apply(grid_.points()[reported_index]));
  out.refined = located_point::at(fold_.apply(reported));
  out.refined_energy = rp.energy;
  out.refined_distance_sigma = rp.distance_sigma_m;
  if (out.has_estimate) out.estimate = located_point::at(fold_.apply(est));
  out.estimate_distance_sigma = out.has_estimate ? dist.sigma_m : 0.0;
  out.padded = in.padded;
  out.gap = in.gap;
}

}  // namespace earshot
