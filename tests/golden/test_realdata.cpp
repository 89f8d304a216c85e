// SPDX-License-Identifier: MIT
// Measured impulse responses of a real array (polimi-ula32-office, docs/realdata.md: a 32-microphone line,
// 9 sources 0.3-0.9 m in front, office room): dry speech convolved with the responses of 8 microphones (every
// second one: 0.42 m aperture), sensor noise added, localized by the pipeline. A line array measures only the
// angle to its own axis and the distance, so those are scored. This is where distance on the concentric spheres
// meets a real response.
#include <gtest/gtest.h>
#include <sndfile.h>

#include <algorithm>
#include <filesystem>

#include "earshot/pipeline/pipeline.hpp"
#include "earshot/sim/scene.hpp"
#include "support.hpp"

using namespace earshot;

namespace {

const std::string data_dir = std::string(EARSHOT_REALDATA_DIR) + "/polimi-ula32-office";

std::vector<std::vector<float>> read_channels(const std::string& path, const std::vector<int>& channels) {
  SF_INFO info{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (!f) throw std::runtime_error("cannot read " + path);
  std::vector<float> all(static_cast<std::size_t>(info.frames) * info.channels);
  sf_readf_float(f, all.data(), info.frames);
  sf_close(f);
  std::vector<std::vector<float>> out;
  for (int c : channels) {
    std::vector<float> ch(static_cast<std::size_t>(info.frames));
    for (sf_count_t i = 0; i < info.frames; ++i)
      ch[static_cast<std::size_t>(i)] = all[static_cast<std::size_t>(i * info.channels + c)];
    out.push_back(std::move(ch));
  }
  return out;
}

// Linear convolution by FFT.
std::vector<float> convolve(const std::vector<float>& x, const std::vector<float>& h) {
  std::size_t n = 1;
  while (n < x.size() + h.size()) n <<= 1;
  real_fft fa(n, 1), fb(n, 1);
  std::fill(fa.input(), fa.input() + n, 0.0f);
  std::fill(fb.input(), fb.input() + n, 0.0f);
  std::copy(x.begin(), x.end(), fa.input());
  std::copy(h.begin(), h.end(), fb.input());
  fa.execute();
  fb.execute();
  inverse_real_fft inv(n, 1);
  for (std::size_t k = 0; k < n / 2 + 1; ++k) inv.input()[k] = fa.output()[k] * fb.output()[k];
  inv.execute();
  std::vector<float> y(x.size());
  for (std::size_t i = 0; i < y.size(); ++i) y[i] = inv.output()[i] / static_cast<float>(n);
  return y;
}

struct source_row {
  double axis_err_peak, axis_err_refined, dist_err_peak, dist_err_refined;
};

// Every second microphone of the first 16 (channels 1, 3, ..., 15: 0.42 m aperture).
std::vector<int> line8_mics() {
  std::vector<int> mics;
  for (int i = 0; i < 16; i += 2) mics.push_back(i);
  return mics;
}

// The paper's keys only: the eight microphones and six spheres at 0.3-1.1 m; noise reduction as given.
settings line8_settings(const std::string& dir, bool noise_reduction) {
  const std::vector<int> mics = line8_mics();
  std::string conf = "jack{\n max_number_of_channel: 8\n capture_buffer_size: 4096\n sample_rate: 48000\n";
  for (std::size_t i = 0; i < mics.size(); ++i)
    conf += " micro_" + std::to_string(i + 1) + "{ posx: 0 posy: " + std::to_string(0.03 * mics[i]) + " posz: 0 }\n";
  conf += "}\nrefinement_count{ refinement_distance_count: 6\n";
  const double radii[] = {0.3, 0.45, 0.6, 0.75, 0.9, 1.1};
  for (int i = 0; i < 6; ++i)
    conf +=
        " refinement_distance_" + std::to_string(i + 1) + "{ refinement_distance: " + std::to_string(radii[i]) + " }\n";
  conf += "}\n";
  if (!noise_reduction) conf += "filter{ noise_reduction: off }\n";
  const std::string path = dir + (noise_reduction ? "/line8.conf" : "/line8_nr_off.conf");
  test::write_file(path, conf);
  return load_settings(path);
}

const vec3 line8_centroid{0, 0.03 * 7, 0};  // mean of y = 0, 0.06, ..., 0.42
const vec3 line8_axis{0, 1, 0};

struct csv_source {
  std::string id, file;
  vec3 position;  // in the array frame (centroid of the eight microphones)
};

std::vector<csv_source> read_sources() {
  std::ifstream csv(data_dir + "/sources.csv");
  std::string line;
  std::getline(csv, line);
  std::vector<csv_source> out;
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string id, file, xs, ys, zs;
    std::getline(ss, id, ',');
    std::getline(ss, file, ',');
    std::getline(ss, xs, ',');
    std::getline(ss, ys, ',');
    std::getline(ss, zs, ',');
    out.push_back({id, file, vec3{std::stod(xs), std::stod(ys), std::stod(zs)} - line8_centroid});
  }
  return out;
}

// Runs the pipeline over x (one vector per microphone) frame by frame; f(first sample, result) for each frame.
template <class F>
void for_each_frame(const settings& s, const std::vector<std::vector<float>>& x, F&& f) {
  pipeline p(s);
  audio_frame frame(s.num_channels, s.frame_samples);
  frame_result r;
  for (std::size_t start = 0; start + static_cast<std::size_t>(s.frame_samples) <= x[0].size();
       start += static_cast<std::size_t>(s.hop_samples)) {
    for (int c = 0; c < s.num_channels; ++c)
      std::copy(x[static_cast<std::size_t>(c)].begin() + static_cast<std::ptrdiff_t>(start),
                x[static_cast<std::size_t>(c)].begin() + static_cast<std::ptrdiff_t>(start) + s.frame_samples,
                frame.channel(c));
    frame.first_sample = static_cast<std::int64_t>(start);
    p.process(frame, r);
    f(start, r);
  }
}

// Adds independent Gaussian sensor noise snr_db below the mean power per channel of x.
void add_sensor_noise(std::vector<std::vector<float>>& x, double snr_db, std::mt19937_64& rng) {
  double power = 0;
  for (const auto& ch : x)
    for (float v : ch) power += static_cast<double>(v) * v;
  const float sigma = static_cast<float>(
      std::sqrt(power / static_cast<double>(x.size() * x[0].size()) * std::pow(10.0, -snr_db / 10.0)));
  std::normal_distribution<float> normal;
  for (auto& ch : x)
    for (auto& v : ch) v += sigma * normal(rng);
}

}  // namespace

TEST(realdata, line_array_angle_and_distance_from_measured_responses) {
  if (!std::filesystem::exists(data_dir + "/rir/source_1.wav"))
    GTEST_FAIL() << "missing " << data_dir
                 << ": set EARSHOT_REALDATA to the folder that holds polimi-ula32-office/ (docs/realdata.md)";
  const std::vector<int> mics = line8_mics();
  const auto dir = test::temp_dir("realdata");
  const settings s = line8_settings(dir, true);

  std::vector<float> dry = sim::read_first_channel(data_dir + "/dry/female_1.wav", 48000);
  dry.resize(std::min<std::size_t>(dry.size(), 48000 * 4));
  std::vector<source_row> rows;
  std::mt19937_64 rng(3);
  for (const csv_source& src : read_sources()) {
    const std::string& id = src.id;
    const vec3 truth = src.position;
    const auto rirs = read_channels(data_dir + "/" + src.file, mics);
    std::vector<std::vector<float>> x;
    for (const auto& h : rirs) x.push_back(convolve(dry, h));
    add_sensor_noise(x, 30.0, rng);
    std::vector<double> ap, ar, dp, dr;
    for_each_frame(s, x, [&](std::size_t, const frame_result& r) {
      if (!r.active) return;
      const double ta = angle_between_deg(truth, line8_axis);
      ap.push_back(std::abs(angle_between_deg(r.peak.position, line8_axis) - ta));
      ar.push_back(std::abs(angle_between_deg(r.refined.position, line8_axis) - ta));
      dp.push_back(std::abs(r.peak.distance_m - norm(truth)));
      dr.push_back(std::abs(r.refined.distance_m - norm(truth)));
    });
    auto median = [](std::vector<double> v) {
      if (v.empty()) return 1e9;
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    std::printf(
        "source %s: truth axis angle %.1f deg, distance %.3f m; %zu active frames; axis error peak %.2f "
        "refined %.2f deg; distance error peak %.3f refined %.3f m\n",
        id.c_str(), angle_between_deg(truth, line8_axis), norm(truth), ap.size(), median(ap), median(ar), median(dp),
        median(dr));
    EXPECT_GT(ap.size(), 30u) << "source " << id;
    rows.push_back({median(ap), median(ar), median(dp), median(dr)});
  }
  ASSERT_EQ(rows.size(), 9u);
  std::vector<double> axis_err, dist_err;
  for (const auto& row : rows) {
    axis_err.push_back(row.axis_err_refined);
    dist_err.push_back(row.dist_err_refined);
  }
  std::sort(axis_err.begin(), axis_err.end());
  std::sort(dist_err.begin(), dist_err.end());
  std::printf("over sources: median axis error %.2f deg, median distance error %.3f m\n", axis_err[4], dist_err[4]);
  // Measured 2026-12-13: median over sources 1.65 deg and 0.061 m; the worst source (2, 0.42 m away, at the edge
  // of the near field of this aperture) 11.5 deg. Bounds leave room for noise, not for a broken distance.
  EXPECT_LE(axis_err[4], 3.0);
  EXPECT_LE(dist_err[4], 0.12);
  EXPECT_LE(axis_err.back(), 15.0);
  EXPECT_LE(dist_err.back(), 0.3);
}

namespace {

// One loudspeaker's turn: which measured source, and from when to when (s).
struct turn {
  csv_source source;
  double begin_s, end_s;
  std::vector<std::pair<double, double>> active;  // the dry signal's active intervals, s from the run's start
};

struct turn_scores {
  std::size_t truth_active = 0, flagged = 0, within_10 = 0, truth_silent = 0, false_active = 0;
  double within_10_share() const { return flagged ? static_cast<double>(within_10) / static_cast<double>(flagged) : 0; }
  double detection() const {
    return truth_active ? static_cast<double>(flagged) / static_cast<double>(truth_active) : 0;
  }
};

// Frames whose whole window lies in one turn and whose centre is in the dry signal's active part are scored: the
// per-frame peak's angle to the array's axis against the loudspeaker's (issue 14 item 1's measure, eval's
// "peak within 10 deg": over the truth-active frames flagged active) and the detection rate.
turn_scores score_turns(const settings& s, const std::vector<std::vector<float>>& x, const std::vector<turn>& turns) {
  turn_scores out;
  const double fs = s.sample_rate_hz;
  for_each_frame(s, x, [&](std::size_t start, const frame_result& r) {
    const double b = static_cast<double>(start) / fs, e = b + s.frame_samples / fs, centre = (b + e) / 2;
    for (const turn& t : turns) {
      if (b < t.begin_s || e > t.end_s) continue;
      const bool on = std::any_of(t.active.begin(), t.active.end(),
                                  [&](const auto& iv) { return centre >= iv.first && centre <= iv.second; });
      if (!on) {
        ++out.truth_silent;
        if (r.active) ++out.false_active;
        return;
      }
      ++out.truth_active;
      if (!r.active) return;
      ++out.flagged;
      const double err =
          std::abs(angle_between_deg(r.peak.position, line8_axis) - angle_between_deg(t.source.position, line8_axis));
      if (err <= 10.0) ++out.within_10;
      return;
    }
  });
  return out;
}

}  // namespace

// Sources that keep sounding are sources, not noise (issue 14 item 1), through a real array's measured responses:
// the nine loudspeakers take turns, 2.5 s each, playing speech (no pause of 2 s) or pink noise, 30 dB SNR, no
// fan. The paper's keys only, noise reduction on (the default) against off.
TEST(realdata, turn_taking_sources_are_not_noise) {
  if (!std::filesystem::exists(data_dir + "/rir/source_1.wav"))
    GTEST_FAIL() << "missing " << data_dir
                 << ": set EARSHOT_REALDATA to the folder that holds polimi-ula32-office/ (docs/realdata.md)";
  const std::vector<int> mics = line8_mics();
  const auto dir = test::temp_dir("realdata-turns");
  const settings on = line8_settings(dir, true), off = line8_settings(dir, false);
  const double fs = 48000, turn_s = 2.5;
  const auto n = static_cast<std::size_t>(turn_s * fs);
  const std::vector<float> voices[] = {sim::read_first_channel(data_dir + "/dry/female_1.wav", fs),
                                       sim::read_first_channel(data_dir + "/dry/male_1.wav", fs)};
  const std::vector<csv_source> sources = read_sources();
  ASSERT_EQ(sources.size(), 9u);
  const int order[] = {0, 4, 8, 3, 7, 2, 6, 1, 5};  // every loudspeaker once, each turn far from the last
  for (const char* kind : {"speech", "pink"}) {
    std::vector<turn> turns;
    std::vector<std::vector<float>> x(mics.size(), std::vector<float>(9 * n + static_cast<std::size_t>(fs), 0.0f));
    for (int k = 0; k < 9; ++k) {
      std::vector<float> dry;
      if (std::string(kind) == "speech") {
        const auto& v = voices[k % 2];
        const std::size_t from = (static_cast<std::size_t>(k / 2) * n) % (v.size() - n);
        dry.assign(v.begin() + static_cast<std::ptrdiff_t>(from), v.begin() + static_cast<std::ptrdiff_t>(from + n));
      } else {
        dry = sim::pink_noise(n, fs, 100 + static_cast<std::uint64_t>(k));
      }
      double p = 0;
      for (float v : dry) p += static_cast<double>(v) * v;
      const float g = static_cast<float>(0.05 / std::sqrt(p / static_cast<double>(n)));  // same level each turn
      for (float& v : dry) v *= g;
      const csv_source& src = sources[static_cast<std::size_t>(order[k])];
      turn t{src, k * turn_s, (k + 1) * turn_s, sim::active_intervals(dry, fs)};
      for (auto& iv : t.active) {
        iv.first += t.begin_s;
        iv.second += t.begin_s;
      }
      const auto rirs = read_channels(data_dir + "/" + src.file, mics);
      for (std::size_t c = 0; c < mics.size(); ++c) {
        const std::vector<float> y = convolve(dry, rirs[c]);
        for (std::size_t i = 0; i < y.size(); ++i) x[c][static_cast<std::size_t>(k) * n + i] += y[i];
      }
      turns.push_back(std::move(t));
    }
    std::mt19937_64 rng(11);
    add_sensor_noise(x, 30.0, rng);
    const turn_scores a = score_turns(on, x, turns), b = score_turns(off, x, turns);
    std::printf(
        "%s turns, line of 8 (measured responses): peak within 10 deg of the axis angle, noise reduction on "
        "%.3f (detection %.3f of %zu frames, false activity %zu of %zu), off %.3f (detection %.3f, false %zu)\n",
        kind, a.within_10_share(), a.detection(), a.truth_active, a.false_active, a.truth_silent, b.within_10_share(),
        b.detection(), b.false_active);
    // Measured 2026-12-21: speech on / off 0.847 / 0.851 within 10 deg, pink 0.888 / 0.889 (the target:
    // within 1 point of noise reduction off, met); detection with noise reduction on 0.863 (speech: the frames
    // missed are the quiet ends of words, peak SNR 1-6) and 0.995 (pink), no false activity in the speech's 31
    // pauses. Off is no reference for detection: without the noise estimate 24 of those 31 pauses are flagged.
    EXPECT_GT(a.truth_active, 300u) << kind;
    EXPECT_GE(a.within_10_share(), b.within_10_share() - 0.01) << kind;
    EXPECT_GE(a.within_10_share(), 0.8) << kind;
    EXPECT_GE(a.detection(), 0.8) << kind;
    EXPECT_LE(a.false_active, a.truth_silent / 10) << kind;
  }
}
