// SPDX-License-Identifier: MIT
// Fits the speech classifier (docs/speech.md) on the `fit` set of tests/tools/speech_data.hpp and writes
// src/speech/speech_weights.hpp. Built by CMake, not run by `make test`: scripts/fit_speech.sh runs it.
//   fit_speech CONFIG OUT.hpp [PER_CLASS] [HIDDEN] [TMP_DIR]
// A logistic regression on the standardised features plus HIDDEN tanh units (0: the regression alone), class-
// balanced (speech and non-speech weigh the same, each non-speech class the same), L2 1e-3, full-batch Adam.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>

#include "speech_data.hpp"

using namespace earshot;
namespace sd = earshot::speech_data;

namespace {

struct model {
  std::size_t f = 0, h = 0;
  std::vector<double> mean, scale, linear, hw, hb, w;
  double b = 0;
  double forward(const double* x, double* hidden) const {
    double z = b;
    for (std::size_t i = 0; i < f; ++i) z += linear[i] * x[i];
    for (std::size_t j = 0; j < h; ++j) {
      double a = hb[j];
      for (std::size_t i = 0; i < f; ++i) a += hw[j * f + i] * x[i];
      hidden[j] = std::tanh(a);
      z += w[j] * hidden[j];
    }
    return 1.0 / (1.0 + std::exp(-z));
  }
};

std::string list(const std::vector<double>& v) {
  std::string s;
  char buf[32];
  for (std::size_t i = 0; i < v.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%s%.7gf", i ? ", " : "", v[i]);
    s += buf;
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: fit_speech CONFIG OUT.hpp [PER_CLASS] [HIDDEN] [TMP_DIR]\n";
    return 2;
  }
  const settings s = load_settings(argv[1]);
  const int per_class = argc > 3 ? std::atoi(argv[3]) : 6;
  const std::size_t hidden = argc > 4 ? static_cast<std::size_t>(std::atoi(argv[4])) : 0;
  const std::string tmp = argc > 5 ? argv[5] : "/tmp";
  const double fs = s.sample_rate_hz;
  const std::vector<sd::example> ex = sd::examples(sd::set::fit, per_class, 3, 4.0, fs, tmp);
  std::vector<std::array<float, speech_num_features>> xs;
  std::vector<int> label, cls;
  for (std::size_t e = 0; e < ex.size(); ++e)
    for (int variant = 0; variant < 2; ++variant) {
      const int v = variant == 0 ? 0 : 1 + static_cast<int>(e % 3);  // free field and one of the rooms
      const sim::scene sc = sd::scene_for(ex[e], sd::set::fit, v, fs, tmp);
      const sim::rendering r = sim::render(sc, s);
      std::filesystem::remove(sc.sources[0].file);
      const sd::frame_features ff = sd::features_of(r, s, sc.sources[0].positions[0].position_m, ex[e].signal);
      for (const auto& f : ff.f) {
        xs.push_back(f);
        label.push_back(ex[e].k == sd::kind::speech ? 1 : 0);
        cls.push_back(static_cast<int>(ex[e].k));
      }
      std::cerr << "fit_speech: " << ex[e].label << " room " << v << ": " << ff.f.size() << " frames";
      if (!ff.f.empty())
        for (float x : ff.f[ff.f.size() / 2]) std::cerr << " " << x;
      std::cerr << "\n";
    }
  // Mixtures: each talker twice with another class 0, 3 or 6 dB below it, steered at the talker (speech) and at the
  // other source (not speech: its track hears the talker's leak).
  std::vector<std::size_t> others;
  for (std::size_t e = 0; e < ex.size(); ++e)
    if (ex[e].k != sd::kind::speech && ex[e].k != sd::kind::slam) others.push_back(e);
  int mix = 0;
  for (std::size_t e = 0; e < 2 * ex.size(); ++e) {  // two mixtures per talker
    if (ex[e % ex.size()].k != sd::kind::speech) continue;
    const sd::example& o = ex[others[static_cast<std::size_t>(mix) % others.size()]];
    const double level = -6.0 * (mix % 3) / 2.0;
    const sim::scene sc = sd::mixture_for(ex[e % ex.size()], o, sd::set::fit, 1 + mix % 3, fs, tmp, level);
    ++mix;
    const sim::rendering r = sim::render(sc, s);
    for (int which = 0; which < 2; ++which) {
      const sd::frame_features ff =
          sd::features_of(r, s, sc.sources[static_cast<std::size_t>(which)].positions[0].position_m,
                          which == 0 ? ex[e % ex.size()].signal : o.signal);
      for (const auto& f : ff.f) {
        xs.push_back(f);
        label.push_back(which == 0 ? 1 : 0);
        cls.push_back(which == 0 ? 0 : static_cast<int>(o.k));
      }
      std::cerr << "fit_speech: mixture " << ex[e % ex.size()].label << " + " << o.label << " at " << level
                << " dB, steered at " << (which == 0 ? "the talker" : "the other") << ": " << ff.f.size()
                << " frames\n";
    }
    for (const auto& src : sc.sources) std::filesystem::remove(src.file);
  }
  const std::size_t n = xs.size(), nf = speech_num_features;
  model m;
  m.f = nf;
  m.h = hidden;
  m.mean.assign(nf, 0);
  m.scale.assign(nf, 0);
  for (const auto& x : xs)
    for (std::size_t i = 0; i < nf; ++i) m.mean[i] += x[i] / static_cast<double>(n);
  for (const auto& x : xs)
    for (std::size_t i = 0; i < nf; ++i) m.scale[i] += (x[i] - m.mean[i]) * (x[i] - m.mean[i]) / static_cast<double>(n);
  for (double& v : m.scale) v = std::max(1e-6, std::sqrt(v));
  std::vector<double> z(n * nf);
  for (std::size_t k = 0; k < n; ++k)
    for (std::size_t i = 0; i < nf; ++i) z[k * nf + i] = (xs[k][i] - m.mean[i]) / m.scale[i];
  // class-balanced sample weights
  std::array<double, static_cast<std::size_t>(sd::kind::count)> count{};
  for (int c : cls) count[static_cast<std::size_t>(c)] += 1;
  const int nonspeech_classes = static_cast<int>(sd::kind::count) - 1;
  std::vector<double> sw(n);
  for (std::size_t k = 0; k < n; ++k)
    sw[k] = label[k] ? 0.5 / count[0] : 0.5 / (nonspeech_classes * count[static_cast<std::size_t>(cls[k])]);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 0.3);
  m.linear.assign(nf, 0);
  m.hw.resize(hidden * nf);
  for (double& v : m.hw) v = g(rng);
  m.hb.assign(hidden, 0);
  m.w.assign(hidden, 0);
  for (double& v : m.w) v = g(rng);
  // parameters flattened: linear, hw, hb, w, b
  const std::size_t np = nf + hidden * nf + 2 * hidden + 1;
  std::vector<double> mo(np, 0), ve(np, 0), grad(np);
  std::vector<double> hid(hidden);
  const double lr = 0.02, l2 = 1e-3;
  for (int it = 1; it <= 4000; ++it) {
    std::fill(grad.begin(), grad.end(), 0.0);
    double loss = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double* x = &z[k * nf];
      const double p = std::clamp(m.forward(x, hid.data()), 1e-9, 1 - 1e-9);
      loss -= sw[k] * (label[k] ? std::log(p) : std::log(1 - p));
      const double d = sw[k] * (p - label[k]);
      for (std::size_t i = 0; i < nf; ++i) grad[i] += d * x[i];
      for (std::size_t j = 0; j < hidden; ++j) {
        const double dh = d * m.w[j] * (1 - hid[j] * hid[j]);
        for (std::size_t i = 0; i < nf; ++i) grad[nf + j * nf + i] += dh * x[i];
        grad[nf + hidden * nf + j] += dh;
        grad[nf + hidden * nf + hidden + j] += d * hid[j];
      }
      grad[np - 1] += d;
    }
    auto param = [&](std::size_t q) -> double& {
      if (q < nf) return m.linear[q];
      q -= nf;
      if (q < hidden * nf) return m.hw[q];
      q -= hidden * nf;
      if (q < hidden) return m.hb[q];
      q -= hidden;
      if (q < hidden) return m.w[q];
      return m.b;
    };
    for (std::size_t q = 0; q + 1 < np; ++q) grad[q] += l2 * param(q);
    for (std::size_t q = 0; q < np; ++q) {
      mo[q] = 0.9 * mo[q] + 0.1 * grad[q];
      ve[q] = 0.999 * ve[q] + 0.001 * grad[q] * grad[q];
      const double mh = mo[q] / (1 - std::pow(0.9, it)), vh = ve[q] / (1 - std::pow(0.999, it));
      param(q) -= lr * mh / (std::sqrt(vh) + 1e-8);
    }
    if (it % 1000 == 0) std::cerr << "fit_speech: iteration " << it << " loss " << loss << "\n";
  }
  // training AUC per class
  std::vector<float> pos;
  std::vector<std::vector<float>> neg(static_cast<std::size_t>(sd::kind::count));
  for (std::size_t k = 0; k < n; ++k) {
    const float p = static_cast<float>(m.forward(&z[k * nf], hid.data()));
    (label[k] ? pos : neg[static_cast<std::size_t>(cls[k])]).push_back(p);
  }
  for (int c = 1; c < static_cast<int>(sd::kind::count); ++c)
    std::cout << "fit set AUC speech vs " << sd::name(static_cast<sd::kind>(c)) << ": "
              << sd::auc(pos, neg[static_cast<std::size_t>(c)]) << "\n";
  std::ofstream out(argv[2]);
  out << "// SPDX-License-Identifier: MIT\n"
         "// Generated by tests/tools/fit_speech.cpp (scripts/fit_speech.sh); do not edit. docs/speech.md describes\n"
         "// the features (in order) and the model: p = sigmoid(bias + linear . x + weight . tanh(hidden_weight x +\n"
         "// hidden_bias)), x = (features - mean) / scale.\n"
      << "// Fitted on " << n << " frames (" << count[0] << " speech) of " << ex.size() << " examples x 2 scenes, "
      << per_class << " per non-speech class.\n"
      << "#pragma once\n#include <array>\n#include <cstddef>\nnamespace earshot::speech_weights {\n"
      << "inline constexpr std::size_t num_features = " << nf << ";\n"
      << "inline constexpr std::size_t num_hidden = " << hidden << ";\n"
      << "inline constexpr std::array<float, num_features> mean{" << list(m.mean) << "};\n"
      << "inline constexpr std::array<float, num_features> scale{" << list(m.scale) << "};\n"
      << "inline constexpr std::array<float, num_features> linear{" << list(m.linear) << "};\n"
      << "inline constexpr float bias = " << list({m.b}) << ";\n"
      << "inline constexpr std::array<float, num_hidden * num_features> hidden_weight{" << list(m.hw) << "};\n"
      << "inline constexpr std::array<float, num_hidden> hidden_bias{" << list(m.hb) << "};\n"
      << "inline constexpr std::array<float, num_hidden> weight{" << list(m.w) << "};\n"
      << "}  // namespace earshot::speech_weights\n";
  std::cerr << "fit_speech: wrote " << argv[2] << "\n";
  return out ? 0 : 1;
}
