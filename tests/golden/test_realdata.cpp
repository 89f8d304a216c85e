// SPDX-License-Identifier: MIT
// Measured impulse responses of a real array (polimi-ula32-office, docs/realdata.md: a 32-microphone line,
// 9 sources 0.3-0.9 m in front, office room): dry speech convolved with the responses of 8 microphones (every
// second one: 0.42 m aperture), sensor noise added, localized by the pipeline. A line array measures only the
// angle to its own axis and the distance, so those are scored. This is where distance on the concentric spheres
// meets a real response.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include <sndfile.h>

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
    for (sf_count_t i = 0; i < info.frames; ++i) ch[static_cast<std::size_t>(i)] = all[static_cast<std::size_t>(i * info.channels + c)];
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

}  // namespace

TEST(realdata, line_array_angle_and_distance_from_measured_responses) {
  if (!std::filesystem::exists(data_dir + "/rir/source_1.wav")) GTEST_FAIL() << "missing " << data_dir
        << ": set EARSHOT_REALDATA to the folder that holds polimi-ula32-office/ (docs/realdata.md)";
  std::vector<int> mics;
  for (int i = 0; i < 16; i += 2) mics.push_back(i);  // channels 1, 3, ..., 15
  std::string conf = "jack{\n max_number_of_channel: 8\n capture_buffer_size: 4096\n sample_rate: 48000\n";
  for (std::size_t i = 0; i < mics.size(); ++i)
    conf += " micro_" + std::to_string(i + 1) + "{ posx: 0 posy: " + std::to_string(0.03 * mics[i]) + " posz: 0 }\n";
  conf += "}\nrefinement_count{ refinement_distance_count: 6\n";
  const double radii[] = {0.3, 0.45, 0.6, 0.75, 0.9, 1.1};
  for (int i = 0; i < 6; ++i)
    conf += " refinement_distance_" + std::to_string(i + 1) + "{ refinement_distance: " + std::to_string(radii[i]) + " }\n";
  conf += "}\n";
  const auto dir = test::temp_dir("realdata");
  test::write_file(dir + "/line8.conf", conf);
  const settings s = load_settings(dir + "/line8.conf");
  const vec3 centroid{0, 0.03 * 7, 0};  // mean of y = 0, 0.06, ..., 0.42
  const vec3 axis{0, 1, 0};

  std::vector<float> dry = sim::read_first_channel(data_dir + "/dry/female_1.wav", 48000);
  dry.resize(std::min<std::size_t>(dry.size(), 48000 * 4));
  std::ifstream csv(data_dir + "/sources.csv");
  std::string line;
  std::getline(csv, line);
  std::vector<source_row> rows;
  std::mt19937_64 rng(3);
  std::normal_distribution<float> normal;
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string id, file, xs, ys, zs;
    std::getline(ss, id, ',');
    std::getline(ss, file, ',');
    std::getline(ss, xs, ',');
    std::getline(ss, ys, ',');
    std::getline(ss, zs, ',');
    const vec3 truth = vec3{std::stod(xs), std::stod(ys), std::stod(zs)} - centroid;
    const auto rirs = read_channels(data_dir + "/" + file, mics);
    std::vector<std::vector<float>> x;
    double power = 0;
    for (const auto& h : rirs) {
      x.push_back(convolve(dry, h));
      for (float v : x.back()) power += static_cast<double>(v) * v;
    }
    const float noise = static_cast<float>(std::sqrt(power / (x.size() * x[0].size()) / 1000.0));  // 30 dB
    for (auto& ch : x)
      for (auto& v : ch) v += noise * normal(rng);
    pipeline p(s);
    audio_frame f(s.num_channels, s.frame_samples);
    frame_result r;
    std::vector<double> ap, ar, dp, dr;
    for (std::size_t start = 0; start + static_cast<std::size_t>(s.frame_samples) <= x[0].size();
         start += static_cast<std::size_t>(s.hop_samples)) {
      for (int c = 0; c < s.num_channels; ++c)
        std::copy(x[static_cast<std::size_t>(c)].begin() + static_cast<std::ptrdiff_t>(start),
                  x[static_cast<std::size_t>(c)].begin() + static_cast<std::ptrdiff_t>(start) + s.frame_samples, f.channel(c));
      f.first_sample = static_cast<std::int64_t>(start);
      p.process(f, r);
      if (!r.active) continue;
      const double ta = angle_between_deg(truth, axis);
      ap.push_back(std::abs(angle_between_deg(r.peak.position, axis) - ta));
      ar.push_back(std::abs(angle_between_deg(r.refined.position, axis) - ta));
      dp.push_back(std::abs(r.peak.distance_m - norm(truth)));
      dr.push_back(std::abs(r.refined.distance_m - norm(truth)));
    }
    auto median = [](std::vector<double> v) {
      if (v.empty()) return 1e9;
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    std::printf("source %s: truth axis angle %.1f deg, distance %.3f m; %zu active frames; axis error peak %.2f "
                "refined %.2f deg; distance error peak %.3f refined %.3f m\n",
                id.c_str(), angle_between_deg(truth, axis), norm(truth), ap.size(), median(ap), median(ar),
                median(dp), median(dr));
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
