// SPDX-License-Identifier: MIT
// The effective, validated configuration of a run. Every key, its block and its default are documented in
// docs/config.md; the paper's keys (blocks jack{} and refinement_count{}) are accepted exactly as written in
// docs/paper.md Fig. 2, and a file holding only those two blocks runs as it is.
#pragma once

#include <string>
#include <vector>

#include "earshot/config/tree.hpp"
#include "earshot/core/geometry.hpp"

namespace earshot {

enum class beam_domain { frequency, time };
enum class weighting_kind { phat, none, phat_beta };

/// tracker{}: potential sources and the particle filter (track/potential.hpp, track/tracker.hpp; docs/config.md).
struct tracker_settings {
  bool enabled = true;                  ///< tracker.enabled: on|off
  int potential_sources = 4;            ///< tracker.potential_sources: maxima searched per frame (ref. [6] Q)
  int particles = 500;                  ///< tracker.particles: per tracked source
  int seed = 1;                         ///< tracker.seed: the same seed repeats a run exactly
  int max_sources = 8;                  ///< tracker.max_sources: tracks held at once, tentative ones included
  double suppress_samples = 5.0;        ///< tracker.suppress_samples: lags zeroed around a found source's TDOAs
  double direction_sigma_deg = 3.0;     ///< tracker.direction_sigma_deg: observation model, direction
  double inverse_distance_sigma = 2.0;  ///< tracker.inverse_distance_sigma: observation model, 1/distance (1/m)
  double new_source_prior = 0.1;        ///< tracker.new_source_prior: a real observation is a new source
  int confirm_frames = 3;               ///< tracker.confirm_frames: observed frames before a track is reported
  double remove_after_s = 0.4;          ///< tracker.remove_after_s: existence low this long: the track is removed
  double reidentify_s = 2.0;            ///< tracker.reidentify_s: a removed track's id waits this long (0: off)
  double reidentify_deg = 20.0;         ///< tracker.reidentify_deg: for a new track within this angle
  double resample_threshold = 0.5;      ///< tracker.resample_threshold: resample below this share of particles
};

struct settings {
  std::string source_file;  ///< where the settings came from (for messages)

  // jack{} (paper)
  int num_channels = 0;           ///< jack.max_number_of_channel
  int frame_samples = 4096;       ///< jack.capture_buffer_size: samples per analysis frame
  double sample_rate_hz = 48000;  ///< jack.sample_rate
  std::vector<vec3> mic_positions_m;  ///< jack.micro_N.posx/posy/posz, as written (config frame)
  std::vector<std::string> input_port_names;   ///< jack_ports.input_N, default in_N
  std::vector<std::string> output_port_names;  ///< jack_ports.output_N, default out_N
  bool passthrough_filtered = false;           ///< jack_ports.passthrough: raw|filtered

  // refinement_count{} (paper)
  std::vector<double> radii_m;  ///< refinement_count.refinement_distance_N.refinement_distance

  // array{}
  bool origin_is_centroid = true;  ///< array.origin: centroid|config
  std::string hemisphere = "auto";     ///< array.hemisphere: the half a flat or straight array reports (core/fold.hpp)
  std::string array_name = "earshot";  ///< array.name: letters, digits, _ and - (MQTT topics: docs/mqtt.md)
  bool has_pose = false;        ///< array.pose{} given (even empty): frame and track objects carry "world" positions
  vec3 pose_position_m;         ///< array.pose.posx/posy/posz: the array origin in the world (m)
  double pose_yaw_deg = 0.0;    ///< array.pose.yaw: about z (positive turns x towards y)
  double pose_pitch_deg = 0.0;  ///< array.pose.pitch: then about the turned y
  double pose_roll_deg = 0.0;   ///< array.pose.roll: then about the turned x
  pose array_pose;              ///< derived from the six pose keys: world = R p + t (the identity without a pose)
  // frames{}
  double hop_ms = 50.0;  ///< frames.hop_ms
  int hop_samples = 2400;  ///< derived: round(hop_ms * sample_rate / 1000)
  // grid{}
  int recursion_depth = 4;  ///< grid.recursion_depth: icosahedron subdivisions (10*4^d+2 points per sphere)
  // propagation{}
  double speed_of_sound_m_s = 343.0;  ///< propagation.speed_of_sound
  // filter{}
  double band_low_hz = 100.0;    ///< filter.band_low_hz
  double band_high_hz = 16000.0; ///< filter.band_high_hz
  bool noise_reduction = true;   ///< filter.noise_reduction: on|off (noise estimate, SNR weight, subtraction)
  bool noise_subtraction = true; ///< filter.noise_subtraction: on|off (per-pair noise cross-spectrum removed)
  double reverb_rt60_s = 0.5;    ///< filter.reverb_rt60_s: decay of the reverberation estimate (0: none)
  // beamformer{}
  beam_domain domain = beam_domain::frequency;  ///< beamformer.domain: frequency|time
  weighting_kind weighting = weighting_kind::phat;  ///< beamformer.weighting: phat|none|phat_beta
  double phat_beta = 0.8;        ///< beamformer.phat_beta: exponent used by phat_beta (0 = none, 1 = phat)
  int interpolation = 4;         ///< beamformer.interpolation: upsampling of the cross-correlations
  // activity{}
  double activity_threshold_sigma = 6.0;  ///< activity.threshold_sigma: peak vs. uncorrelated-noise level
  double activity_floor_window_s = 30.0;  ///< activity.floor_window_s: span of the adaptive noise floor
  double activity_floor_ratio = 1.5;      ///< activity.floor_ratio: peak must exceed floor times this
  // average{}
  int average_frames = 20;  ///< average.n (paper n)
  int average_points = 20;  ///< average.l (paper l)
  // sector_map{}
  int sectors = 36;                              ///< sector_map.sectors
  double sector_alpha = 0.5;                     ///< sector_map.alpha (eq. 6 update factor)
  std::vector<double> sector_heights_m{0.0, 0.5, -0.5};  ///< sector_map.height_N.height
  // tracker{}
  tracker_settings tracker;

  /// Microphone positions in the array frame (origin moved to the centroid when origin is centroid).
  std::vector<vec3> mics_array_frame() const;
  int num_pairs() const noexcept { return num_channels * (num_channels - 1) / 2; }
};

/// Builds settings from a parsed tree, validating everything; throws input_error listing every problem.
settings settings_from_tree(const config::node& root, const std::string& file_name);
/// parse_file + settings_from_tree.
settings load_settings(const std::string& path);
/// The effective settings in the same brace syntax, every key written out (for --print-config).
std::string to_config_text(const settings& s);

}  // namespace earshot
