// SPDX-License-Identifier: MIT
// The built-in simulator (issue 2, item 8): renders a scene of point sources for a microphone array in free
// field, with exact fractional delays (windowed sinc), 1/r attenuation and sensor noise at a given SNR, and the
// truth (source positions over time in the array frame, intervals where each signal is active).
// Scenes use the brace syntax (docs/scene.md). Not real-time code.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "earshot/config/settings.hpp"
#include "earshot/core/geometry.hpp"

namespace earshot::sim {

enum class signal_kind { white, pink, tone, speech, file };
enum class motion_kind { fixed, hop, path };

struct waypoint {
  double t_s = 0.0;  ///< for path motion: time of this waypoint; unused for fixed and hop
  vec3 position_m;   ///< array frame
};

struct source_spec {
  int id = 0;  ///< N of source_N in the scene file (truth "id"); 0: its index in scene::sources plus 1
  signal_kind signal = signal_kind::white;
  double tone_hz = 1000.0;
  std::string file;       ///< WAV/FLAC path for signal_kind::file (first channel used); load_scene resolves a
                          ///< relative path against the scene file's folder
  double level_db = 0.0;  ///< level at 1 m, relative to the other sources (0 dB = unit RMS at 1 m)
  motion_kind motion = motion_kind::fixed;
  double hop_s = 2.5;  ///< for hop motion: seconds per position, cycling through `positions`
  std::vector<waypoint> positions;
  double start_s = 0.0;
  double stop_s = -1.0;  ///< < 0: until the end of the scene
};

struct scene {
  std::string source_file;
  double duration_s = 5.0;
  std::uint64_t seed = 1;
  double snr_db = 30.0;  ///< sensor noise: SNR of the sum of sources' power at the array to white noise per mic;
                         ///< +infinity: no sensor noise
  std::vector<source_spec> sources;
};

struct rendering {
  int num_channels = 0;
  double sample_rate_hz = 0.0;
  std::vector<float> interleaved;  ///< frames x channels
  nlohmann::json truth;            ///< see docs/scene.md "Truth"
};

/// Scene from a parsed brace-syntax tree; throws input_error listing every problem.
scene scene_from_tree(const config::node& root, const std::string& file_name);
scene load_scene(const std::string& path);

/// The paper's third experiment (used by `earshot demo`): a speech-like source moved every 2.5 s among 13 marked
/// positions around the head, at varied heights and distances.
scene demo_scene();

/// Renders the scene for the array and sample rate of `s`.
rendering render(const scene& sc, const settings& s);

/// Position of a source at time t (array frame).
vec3 position_at(const source_spec& src, double t_s);

/// A deterministic speech-like test signal: voiced harmonic excitation with a moving pitch through formant
/// resonances, syllable-rate amplitude modulation and pauses. Unit RMS over its voiced parts.
std::vector<float> speech_like(std::size_t num_samples, double sample_rate_hz, std::uint64_t seed);

/// Writes interleaved float samples as a WAV (32-bit float) or FLAC (24-bit) file chosen by extension.
void write_audio(const std::string& path, const std::vector<float>& interleaved, int num_channels,
                 double sample_rate_hz);

/// Name of a signal kind as written in scene files ("white", "pink", "tone", "speech", "file").
const char* to_string(signal_kind k) noexcept;
const char* to_string(motion_kind k) noexcept;

/// An independent seed for stream `stream` of a scene seeded with `seed` (splitmix64 of both); sources use their
/// id, the sensor noise of microphone m uses 1000 + m.
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) noexcept;

/// Gaussian white noise, standard deviation 1 (polar method over std::mt19937_64 bits: the same on every platform).
std::vector<float> white_noise(std::size_t num_samples, std::uint64_t seed);
/// Pink (1/f) noise, Voss-McCartney, flat per octave from about 20 Hz to fs/2; exactly unit RMS.
std::vector<float> pink_noise(std::size_t num_samples, double sample_rate_hz, std::uint64_t seed);

/// Intervals [begin_s, end_s] (seconds from sample 0) where `x` is on: 20 ms windows every 10 ms whose mean energy
/// is above -40 dB relative to the 95th percentile of the window energies, gaps shorter than 100 ms merged.
std::vector<std::pair<double, double>> active_intervals(const std::vector<float>& x, double sample_rate_hz);

/// The first channel of a WAV/FLAC file (libsndfile), resampled to `sample_rate_hz` with libsamplerate when its
/// rate differs. Throws input_error naming the path when the file cannot be read.
std::vector<float> read_first_channel(const std::string& path, double sample_rate_hz);

}  // namespace earshot::sim
