// SPDX-License-Identifier: MIT
// The built-in simulator (issue 2, item 8; rooms: issue 6): renders a scene of point sources for a microphone
// array in free field or in a shoebox room (image-source method), with exact fractional delays (windowed sinc),
// 1/r attenuation, diffuse background noise and sensor noise at given SNRs, and the truth (source positions over
// time in the array frame, intervals where each signal is active).
// Scenes use the brace syntax (docs/scene.md). Not real-time code.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "earshot/config/settings.hpp"
#include "earshot/core/error.hpp"
#include "earshot/core/geometry.hpp"

namespace earshot::sim {

enum class signal_kind { white, pink, tone, speech, file, fan, slam, tts };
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
  double stop_s = -1.0;      ///< < 0: until the end of the scene
  bool noise = false;        ///< role: noise (a fan, ...): rendered like any source, listed in truth "noise_sources",
                             ///< not "sources", and left out of the power that snr_db refers to
  double decay_s = 0.08;     ///< signal_kind::slam: time the burst takes to fall by 60 dB after its attack
  std::string text;          ///< signal_kind::tts: the words espeak-ng speaks
  std::string voice = "en";  ///< signal_kind::tts: espeak-ng voice (-v)
  double words_per_minute = 160.0;  ///< signal_kind::tts: espeak-ng speed (-s)
  int line = 0, column = 0;  ///< where `signal:` (or the source block) is in the scene file, for render-time errors
};

/// A shoebox room (image-source method, docs/scene.md "Rooms"). Room coordinates: one corner at the origin, walls
/// at x = 0 and size_m.x etc. Source positions stay in the array frame; the array pose maps them into the room.
struct room_spec {
  bool enabled = false;
  vec3 size_m{5.0, 4.0, 3.0};
  double rt60_s = 0.5;  ///< target reverberation time; used when absorption < 0
  /// How rt60 becomes an absorption: `image` (default) solves for the absorption whose image-method decay has
  /// the target T30 (Schroeder curve, -5 to -35 dB); `eyring` and `sabine` use those formulas (the image method's
  /// decay is then longer than the target: docs/scene.md "Rooms").
  enum class formula { image, eyring, sabine } rt60_formula = formula::image;
  double absorption = -1.0;  ///< energy absorption coefficient of every wall in (0, 1]; < 0: from rt60_s
  int max_order = -1;        ///< highest reflection order; < 0: no cap (the tail cut-off below ends the response)
  double tail_db = 60.0;     ///< images later than the time the decay takes to fall this far are left out
  vec3 array_position_m{2.0, 1.5, 1.2};  ///< array centre in room coordinates
  double array_yaw_deg = 0.0;    ///< rotation of the array's x axis from the room's x axis about z (counter-clockwise)
  double array_pitch_deg = 0.0;  ///< then about the turned y (as the config's array.pose; set by scene_for_array)
  double array_roll_deg = 0.0;   ///< then about the turned x
  double motion_block_s = 0.05;  ///< path motion: reflections recomputed at this spacing, Hann crossfades
  double highpass_hz = 80.0;     ///< the responses are high-passed (2nd-order Butterworth), as Allen & Berkley do:
                                 ///< the images' positive amplitudes otherwise pile up a slowly decaying DC part
  double decay_rt60_s = -1.0;    ///< derived by resolve_room: T30 of the image-method decay (tail length)
};

/// The room with `absorption` and `decay_rt60_s` filled in (from rt60_s and rt60_formula when absorption < 0).
room_spec resolve_room(const room_spec& room);
/// T30 (s) of the image method's decay for a room and absorption: the images' energies up to max_time_s for a
/// receiver at the centre and a source 1.3 m away, in 1 ms bins, Schroeder-integrated, fitted from -5 to -35 dB.
double image_method_t30(vec3 size_m, double absorption, double max_time_s);

/// Spherically isotropic background noise: independent noise signals arriving as plane waves from directions
/// spread evenly over the sphere (Fibonacci lattice).
struct diffuse_spec {
  double snr_db = std::numeric_limits<double>::infinity();  ///< power of the sources (as for snr_db) to the diffuse
                                                            ///< noise per mic; inf: none
  signal_kind signal = signal_kind::pink;                   ///< white | pink | fan
  int num_directions = 64;
};

/// One array of a several-array scene (`array_N{}`, docs/scene.md "Several arrays"): its pose in the world (the
/// room's coordinates when there is a room), as the config's array{ name pose{} } writes it.
struct array_placement {
  int id = 0;        ///< N of array_N
  std::string name;  ///< array.name of its config (letters, digits, _ and -)
  vec3 position_m;   ///< posx, posy, posz: the array centre in the world
  double yaw_deg = 0.0, pitch_deg = 0.0, roll_deg = 0.0;
  std::string config;  ///< its own config file (resolved against the scene's folder); empty: the one given
  pose world() const noexcept { return pose::from_euler_deg(position_m, yaw_deg, pitch_deg, roll_deg); }
};

struct scene {
  std::string source_file;
  double duration_s = 5.0;
  std::uint64_t seed = 1;
  double snr_db = 30.0;  ///< sensor noise: SNR of the sum of sources' power at the array to white noise per mic;
                         ///< +infinity: no sensor noise
  std::vector<source_spec> sources;
  room_spec room;
  diffuse_spec diffuse;
  /// Several arrays (array_N{}): when not empty, source positions are in world coordinates and render_arrays()
  /// renders the scene once per array; room.array_* are then set per array by scene_for_array().
  std::vector<array_placement> arrays;
  std::uint64_t sensor_noise_stream = 1000;  ///< microphone m's sensor noise uses derive_seed(seed, this + m)
};

/// Energy absorption coefficient of the walls (given, or from the target RT60).
double room_absorption(const room_spec& room);
/// An array-frame point in room coordinates (array pose applied).
vec3 room_point(const room_spec& room, vec3 array_frame);
/// Impulse response from `source_room` to `mic_room` (room coordinates, m) at fs: every image (reflection order
/// >= 1, and the direct path when include_direct) as a 48-tap windowed-sinc fractional delay of amplitude
/// beta^order / distance (beta = sqrt(1 - absorption)). Sample j is time j / fs.
std::vector<float> room_impulse_response(const room_spec& room, vec3 source_room, vec3 mic_room, double fs, double c,
                                         bool include_direct);

struct rendering {
  int num_channels = 0;
  double sample_rate_hz = 0.0;
  std::vector<float> interleaved;  ///< frames x channels
  nlohmann::json truth;            ///< see docs/scene.md "Truth"
  /// With keep_images: each source's own image at the microphones (direct path and reflections, no sensor or
  /// diffuse noise), frames x channels, with its id; the mix is their sum plus the noises.
  std::vector<std::pair<int, std::vector<float>>> images;
};

/// Scene from a parsed brace-syntax tree; throws input_error listing every problem.
scene scene_from_tree(const config::node& root, const std::string& file_name);
scene load_scene(const std::string& path);

/// The paper's third experiment (used by `earshot demo`): a speech-like source moved every 2.5 s among 13 marked
/// positions around the head, at varied heights and distances.
scene demo_scene();

/// Renders the scene for the array and sample rate of `s`.
rendering render(const scene& sc, const settings& s, bool keep_images = false);

/// Position of a source at time t (array frame).
vec3 position_at(const source_spec& src, double t_s);

/// A several-array scene as array k (0-based index into sc.arrays) hears it: the source positions mapped from the
/// world into its array frame (p = R^T (w - t)), the room's array pose set to its pose, and sensor noise streams of
/// its own (so the arrays' noises are independent while the sources' signals are the same).
scene scene_for_array(const scene& sc, std::size_t k);

struct array_rendering {
  array_placement array;
  rendering audio;  ///< its samples and its truth in its own array frame
};

/// Renders a several-array scene for every array (settings[k] for array k: its microphones and sample rate).
std::vector<array_rendering> render_arrays(const scene& sc, const std::vector<settings>& per_array);

/// The truth of a several-array scene in world coordinates (docs/scene.md "Several arrays"): the first array's
/// truth with every position in the world, "frame": "world", and "arrays" (name, pose, microphones in the world,
/// each source's mic_level_db at that array, output_gain when set in its truth).
nlohmann::json world_truth(const scene& sc, const std::vector<array_rendering>& arrays);

/// A deterministic speech-like test signal: voiced harmonic excitation with a moving pitch through formant
/// resonances, syllable-rate amplitude modulation and pauses. Unit RMS over its voiced parts.
std::vector<float> speech_like(std::size_t num_samples, double sample_rate_hz, std::uint64_t seed);

/// Writes interleaved float samples as a WAV (32-bit float) or FLAC (24-bit) file chosen by extension.
void write_audio(const std::string& path, const std::vector<float>& interleaved, int num_channels,
                 double sample_rate_hz);

/// Name of a signal kind as written in scene files ("white", "pink", "tone", "speech", "file", "fan").
const char* to_string(signal_kind k) noexcept;
const char* to_string(motion_kind k) noexcept;

/// An independent seed for stream `stream` of a scene seeded with `seed` (splitmix64 of both); sources use their
/// id, the sensor noise of microphone m uses 1000 + m.
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) noexcept;

/// Gaussian white noise, standard deviation 1 (polar method over std::mt19937_64 bits: the same on every platform).
std::vector<float> white_noise(std::size_t num_samples, std::uint64_t seed);
/// Pink (1/f) noise, Voss-McCartney, flat per octave from about 20 Hz to fs/2; exactly unit RMS.
std::vector<float> pink_noise(std::size_t num_samples, double sample_rate_hz, std::uint64_t seed);

/// A door slam (signal_kind::slam): a short broadband burst with a 1 ms raised-cosine attack and an exponential
/// decay that falls by 60 dB in decay_s, the impact's broadband noise (tilted towards low frequencies, as a
/// panel's impact is) plus three damped low panel modes; the burst is unit RMS over the interval where its
/// envelope is within 40 dB of the peak (slam_active_s), and exactly zero once the envelope is 80 dB down.
std::vector<float> slam_burst(std::size_t num_samples, double sample_rate_hz, double decay_s, std::uint64_t seed);
/// The length (s) of a slam's active part: attack plus the time its envelope takes to fall by 40 dB.
double slam_active_s(double decay_s) noexcept;

/// Speech from espeak-ng (signal_kind::tts): runs `espeak-ng -v voice -s wpm -w TMP.wav text` and reads the WAV
/// resampled to sample_rate_hz (read_first_channel). Throws input_error naming `where` (file, line, key path)
/// when espeak-ng is missing or fails.
std::vector<float> tts_speech(const std::string& text, const std::string& voice, double words_per_minute,
                              double sample_rate_hz, const diagnostic& where);

/// Fan noise: pink noise through a low-pass (second order, 800 Hz) plus blade-pass harmonics (100 Hz and its
/// first five multiples, 1/k amplitudes, together 6 dB below the broadband part), stationary; exactly unit RMS.
std::vector<float> fan_noise(std::size_t num_samples, double sample_rate_hz, std::uint64_t seed);

/// Intervals [begin_s, end_s] (seconds from sample 0) where `x` is on: 20 ms windows every 10 ms whose mean energy
/// is above -40 dB relative to the 95th percentile of the window energies, gaps shorter than 100 ms merged.
std::vector<std::pair<double, double>> active_intervals(const std::vector<float>& x, double sample_rate_hz);

/// The first channel of a WAV/FLAC file (libsndfile), resampled to `sample_rate_hz` with libsamplerate when its
/// rate differs. Throws input_error naming the path when the file cannot be read.
std::vector<float> read_first_channel(const std::string& path, double sample_rate_hz);

}  // namespace earshot::sim
