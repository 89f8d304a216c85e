// SPDX-License-Identifier: MIT
// Separated streams (issue 17, section 2; docs/ACCURACY.md "Separated streams"): two espeak-ng talkers 60-90
// degrees apart at equal level in rooms with RT60 0.3-0.5 s, sensor noise. The signal-to-interference ratio of
// each track's stream is measured from the simulator's images of the two sources (sim::render keep_images): the
// stream's weights and post-filter gains of every frame applied to each image alone (separator::shadow), against
// the best single microphone's ratio of the two images over the same frames and band (both at the separator's
// STFT, separator::analyse). Also: the stream starts before the talker's onset and holds its first 100 ms (the
// pre-roll).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "earshot/config/tree.hpp"
#include "earshot/dsp/stft.hpp"
#include "earshot/pipeline/pipeline.hpp"
#include "earshot/separate/separator.hpp"
#include "earshot/sim/scene.hpp"
#include "separate_support.hpp"
#include "support.hpp"

namespace earshot::test {
namespace {

struct sir_result {
  double best_mic_db[2] = {0, 0}, out_db[2] = {0, 0};
  double t0_s[2] = {-1, -1}, onset_s[2] = {0, 0}, confirmed_s[2] = {-1, -1};
  double onset_rise_db[2] = {0, 0};  // stream level in the first 100 ms after the onset over the 100 ms before
  double onset_db[2] = {0, 0};       // ... and over the stream's loudest 100 ms
};

double angle_between_deg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180.0 ? 360.0 - d : d;
}

// Frame f (n samples, m channels) of interleaved x from sample first.
void deinterleave(const std::vector<float>& x, std::size_t first, audio_frame& f) {
  const int m = f.num_channels, n = f.num_samples;
  for (int ch = 0; ch < m; ++ch)
    for (int j = 0; j < n; ++j) f.channel(ch)[j] = x[(first + static_cast<std::size_t>(j)) * m + ch];
}

// The pipeline on frame fi of the mix.
void feed(pipeline& p, const std::vector<float>& mix, std::int64_t fi, int hop, audio_frame& frame, frame_result& res) {
  const auto first = static_cast<std::size_t>(fi * hop);
  deinterleave(mix, first, frame);
  frame.index = fi;
  frame.first_sample = static_cast<std::int64_t>(first);
  p.process(frame, res);
}

// The slot of the track within 20 degrees of azimuth az (the one held before, when held is not 0), or -1.
int talker_slot(const separator& sep, const track_set& tracks, double az, std::int64_t held) {
  for (int sl = 0; sl < sep.num_slots(); ++sl) {
    const separated_stream& st = sep.stream(sl);
    if (st.id == 0 || st.ended) continue;
    for (int t = 0; t < tracks.count; ++t) {
      const track& tr = tracks.items[static_cast<std::size_t>(t)];
      if (tr.id == st.id && angle_between_deg(tr.position.azimuth_deg, az) < 20.0 && (held == 0 || held == st.id))
        return sl;
    }
  }
  return -1;
}

sir_result measure(const settings& s, const room_case& c, const separate_options& o) {
  const sim::scene sc = sim::scene_from_tree(config::parse_text(room_scene(c), c.name), c.name);
  const sim::rendering r = sim::render(sc, s, true);
  const int m = s.num_channels, n = s.frame_samples, hop = s.hop_samples;
  const std::size_t total = r.interleaved.size() / static_cast<std::size_t>(m);
  pipeline p(s);
  separator sep(s, o);
  stft img_stft(m, n);
  spectra img[2] = {spectra(m, n / 2 + 1), spectra(m, n / 2 + 1)};
  audio_frame frame(m, n), img_frame(m, n);
  frame_result res;
  const int nk = sep.num_band_bins(), q = sep.sub_frames();
  std::vector<cfloat> y(static_cast<std::size_t>(sep.shadow_size()));
  std::vector<cfloat> xs(static_cast<std::size_t>(q * m * nk));  // the image at the separator's STFT
  double e_out[2][2] = {}, e_mic[2][16][2] = {};
  std::vector<float> stream[2];
  std::int64_t stream_first[2] = {-1, -1};
  std::int64_t held_id[2] = {0, 0};
  sir_result out;
  for (int i = 0; i < 2; ++i) out.onset_s[i] = r.truth["sources"][static_cast<std::size_t>(i)]["active"][0][0];
  for (std::int64_t fi = 0; static_cast<std::size_t>(fi * hop + n) <= total; ++fi) {
    const auto first = static_cast<std::size_t>(fi * hop);
    feed(p, r.interleaved, fi, hop, frame, res);
    sep.process(p.last_spectra(), res.tracks, frame.first_sample);
    for (int i = 0; i < 2; ++i) {
      deinterleave(r.images[static_cast<std::size_t>(i)].second, first, img_frame);
      img_stft.process(img_frame, img[i]);
    }
    for (int src = 0; src < 2; ++src) {
      const double az = c.talkers[static_cast<std::size_t>(src)].azimuth_deg;
      const int slot = talker_slot(sep, res.tracks, az, held_id[src]);
      if (slot < 0) continue;
      const separated_stream& st = sep.stream(slot);
      if (held_id[src] == 0) {
        held_id[src] = st.id;
        stream_first[src] = st.first_sample;
        out.t0_s[src] = static_cast<double>(st.first_sample) / s.sample_rate_hz;
        out.confirmed_s[src] = static_cast<double>(frame.first_sample) / s.sample_rate_hz;
      }
      const auto off = static_cast<std::size_t>(st.first_sample - stream_first[src]);
      auto& v = stream[src];
      if (v.size() < off + static_cast<std::size_t>(st.count)) v.resize(off + static_cast<std::size_t>(st.count), 0.0f);
      for (int j = 0; j < st.count; ++j) v[off + static_cast<std::size_t>(j)] += st.samples[j];
      for (int i = 0; i < 2; ++i) {
        sep.shadow(slot, img[i], y.data());
        for (const cfloat& b : y) e_out[src][i] += std::norm(b);
        sep.analyse(img[i], xs.data());
        for (int j = 0; j < q; ++j)
          for (int ch = 0; ch < m; ++ch)
            for (int k = 0; k < nk; ++k)
              e_mic[src][ch][i] += std::norm(xs[static_cast<std::size_t>((j * m + ch) * nk + k)]);
      }
    }
  }
  for (int src = 0; src < 2; ++src) {
    const int other = 1 - src;
    out.out_db[src] = 10.0 * std::log10((e_out[src][src] + 1e-30) / (e_out[src][other] + 1e-30));
    out.best_mic_db[src] = -1e9;
    for (int ch = 0; ch < m; ++ch)
      out.best_mic_db[src] = std::max(
          out.best_mic_db[src], 10.0 * std::log10((e_mic[src][ch][src] + 1e-30) / (e_mic[src][ch][other] + 1e-30)));
    // Onset: the stream's power in the 100 ms after the onset over the 100 ms before it.
    const auto& v = stream[src];
    const auto tenth = static_cast<std::int64_t>(0.1 * s.sample_rate_hz);
    const auto onset = static_cast<std::int64_t>(out.onset_s[src] * s.sample_rate_hz) - stream_first[src];
    auto power = [&](std::int64_t a, std::int64_t b) {
      double e = 1e-20;
      for (std::int64_t j = std::max<std::int64_t>(a, 0);
           j < std::min<std::int64_t>(b, static_cast<std::int64_t>(v.size())); ++j)
        e += static_cast<double>(v[static_cast<std::size_t>(j)]) * v[static_cast<std::size_t>(j)];
      return e;
    };
    out.onset_rise_db[src] = 10.0 * std::log10(power(onset, onset + tenth) / power(onset - tenth, onset));
    double loudest = 1e-20;
    for (std::int64_t a = 0; a + tenth <= static_cast<std::int64_t>(v.size()); a += tenth / 4)
      loudest = std::max(loudest, power(a, a + tenth));
    out.onset_db[src] = 10.0 * std::log10(power(onset, onset + tenth) / loudest);
  }
  return out;
}

void report_and_check(const char* label, const separate_options& o, double min_gain_db, double min_mean_gain_db) {
  const settings s = config("roman.conf");
  double sum = 0;
  int count = 0;
  for (const auto& c : two_talker_cases()) {
    const sir_result r = measure(s, c, o);
    for (int i = 0; i < 2; ++i) {
      const double gain = r.out_db[i] - r.best_mic_db[i];
      std::printf(
          "%s %s talker %d (%s): best mic SIR %.1f dB, stream %.1f dB, improvement %.1f dB; onset %.2f s, "
          "confirmed %.2f s, stream from %.2f s, first 100 ms %.1f dB over the 100 ms before, %.1f dB below the "
          "loudest\n",
          label, c.name.c_str(), i + 1, c.talkers[static_cast<std::size_t>(i)].text.c_str(), r.best_mic_db[i],
          r.out_db[i], gain, r.onset_s[i], r.confirmed_s[i], r.t0_s[i], r.onset_rise_db[i], -r.onset_db[i]);
      ASSERT_GE(r.t0_s[i], 0.0) << c.name << " talker " << i + 1 << ": no track near its direction";
      EXPECT_GE(gain, min_gain_db) << c.name << " talker " << i + 1;
      EXPECT_LE(r.t0_s[i], r.onset_s[i]) << c.name << " talker " << i + 1 << ": the stream starts after the onset";
      EXPECT_GE(r.onset_db[i], -25.0) << c.name << " talker " << i + 1 << ": the first 100 ms are missing";
      // The quiet before the onset stays quiet: measured 11.6-35.2 dB with the new track's first output at one gain
      // from its loudest hops; 6-17 dB when the level was learnt from the pre-roll's noise first (lifting it).
      EXPECT_GE(r.onset_rise_db[i], 10.0) << c.name << " talker " << i + 1 << ": the noise before the onset lifted";
      sum += gain;
      ++count;
    }
  }
  const separator probe(s, o);
  std::printf("%s: mean SIR improvement %.1f dB over %d talkers (STFT of %d samples every %d)\n", label, sum / count,
              count, probe.sub_frame_samples(), probe.sub_hop_samples());
  EXPECT_GE(sum / count, min_mean_gain_db);
}

// Measured 8.8-18.6 dB per talker, 13.9 dB on average with the diffuse fit in the post-filter (6.5-17.2, 11.0
// without it; docs/ACCURACY.md "Separated streams"): the target of 12 dB is reached on average, by 8 of the
// 12 talkers; the bounds guard the target and the measured level.
TEST(Separate, TwoTalkersSirMvdr) { report_and_check("mvdr+postfilter", separate_options{}, 7.5, 12.0); }

// The separator's own, shorter STFT (2048 samples every 800, three per pipeline hop; off by default): measured
// 6.5-18.4 dB per talker, 11.6 dB on average before the diffuse fit (14.4 dB with it), but the recogniser
// understands its streams less often (25 % against 58 % on the pipeline's frames; docs/ACCURACY.md "Separated
// streams"). This guards the option's analysis and synthesis (separator::analyse, shadow): its SIR must stay within
// 0.5 dB of the pipeline-frame default's 13.9 dB (it was above it with and without the fit).
TEST(Separate, TwoTalkersSirShortStft) {
  separate_options o;
  o.stft_s = 0.043;
  report_and_check("mvdr+postfilter, own STFT", o, 7.5, 13.4);
}

// The shares from a finer STFT averaged back to the frames (share_stft_s 0.043; off by default): measured 6.4-18.0
// dB per talker, 11.2 dB on average before the diffuse fit, 14.2 dB with it (the recogniser: one talker more on the
// two-talker scenes, one fewer next to the fan, before the fit; docs/ACCURACY.md "Separated streams"). This guards
// the option's analysis (separator::fine_shares): its mean must stay within 0.5 dB of the default's measured 13.9 dB
// (a fault in the short frames' windows or bins would lose more: the plain mean of 512-sample shares lost 1.3 dB).
TEST(Separate, TwoTalkersSirFinerShares) {
  separate_options o;
  o.share_stft_s = 0.043;
  report_and_check("mvdr+postfilter, finer shares", o, 7.5, 13.4);
}

TEST(Separate, TwoTalkersSirDelayAndSum) {
  separate_options o;
  o.method = separate_method::ds;
  o.post_filter = false;
  report_and_check("delay-and-sum", o, -1.5, 0.3);  // measured -0.9 .. 2.8 dB, 0.6 dB on average
}

}  // namespace
}  // namespace earshot::test

namespace earshot::test {
namespace {

// Without the pre-roll the streams start at the confirming frame, after the onset: what the pre-roll is for.
TEST(Separate, WithoutPrerollTheOnsetIsLost) {
  const settings s = config("roman.conf");
  separate_options o;
  o.preroll_s = 0.0;
  int late = 0, total = 0;
  for (const auto& c : two_talker_cases()) {
    const sir_result r = measure(s, c, o);
    for (int i = 0; i < 2; ++i) {
      std::printf("no pre-roll %s talker %d: onset %.2f s, stream from %.2f s\n", c.name.c_str(), i + 1, r.onset_s[i],
                  r.t0_s[i]);
      late += r.t0_s[i] > r.onset_s[i] ? 1 : 0;
      ++total;
    }
  }
  EXPECT_GE(late, total / 2);
}

}  // namespace
}  // namespace earshot::test

namespace earshot::test {
namespace {

// Where the interference left in each stream comes from (docs/ACCURACY.md "Separated streams"): per band, the other
// talker's direct path (its image rendered again with reflection order 0) and its reflections (the rest of its
// image), through the default stream (weights and post-filter) and through the MVDR alone, against the best
// microphone. Measured: the reflections are 89 % of what is left in the stream (86 % before the diffuse fit; the
// direct path is 17-28 dB below the talker); the post-filter gains 5.4-9.0 dB over the MVDR alone in every band.
TEST(Separate, InterferenceBreakdown) {
  const settings s = config("roman.conf");
  const double edges[] = {80, 250, 500, 1000, 2000, 4000, 8000.1};
  constexpr int nb = 6;
  // [path: 0 stream, 1 mvdr alone, 2 best-mic-sum] [component: 0 own, 1 other direct, 2 other reflections] [band]
  double tot[3][3][nb] = {};
  for (const auto& c : two_talker_cases()) {
    const sim::scene sc = sim::scene_from_tree(config::parse_text(room_scene(c), c.name), c.name);
    sim::scene sd = sc;
    sd.room.max_order = 0;
    const sim::rendering r = sim::render(sc, s, true);
    const sim::rendering rd = sim::render(sd, s, true);
    const int m = s.num_channels, n = s.frame_samples, hop = s.hop_samples;
    const std::size_t total = r.interleaved.size() / static_cast<std::size_t>(m);
    pipeline p(s);
    separate_options o0;
    o0.post_filter = false;
    separator sep(s), sep0(s, o0);
    stft img_stft(m, n);
    // images: 0 own(src0) 1 src1 full; per talker compute direct/reflection split of the other
    std::vector<float> refl[2];
    for (int i = 0; i < 2; ++i) {
      refl[i] = r.images[static_cast<std::size_t>(i)].second;
      const auto& dv = rd.images[static_cast<std::size_t>(i)].second;
      for (std::size_t j = 0; j < refl[i].size(); ++j) refl[i][j] -= dv[j];
    }
    spectra sp(m, n / 2 + 1);
    audio_frame frame(m, n), img_frame(m, n);
    frame_result res;
    const int nk = sep.num_band_bins(), k0 = sep.first_bin();
    std::vector<int> band(static_cast<std::size_t>(nk));
    for (int k = 0; k < nk; ++k) {
      const double f = (k0 + k) * s.sample_rate_hz / n;
      int b = 0;
      while (b < nb - 1 && f >= edges[b + 1]) ++b;
      band[static_cast<std::size_t>(k)] = b;
    }
    std::vector<cfloat> y(static_cast<std::size_t>(sep.shadow_size())), xs(static_cast<std::size_t>(m * nk));
    double e[2][3][3][nb] = {};  // [src][path][comp][band]
    double emic[2][16][3][nb] = {};
    std::int64_t held[2] = {0, 0};
    for (std::int64_t fi = 0; static_cast<std::size_t>(fi * hop + n) <= total; ++fi) {
      const auto first = static_cast<std::size_t>(fi * hop);
      feed(p, r.interleaved, fi, hop, frame, res);
      sep.process(p.last_spectra(), res.tracks, frame.first_sample);
      sep0.process(p.last_spectra(), res.tracks, frame.first_sample);
      for (int src = 0; src < 2; ++src) {
        const double az = c.talkers[static_cast<std::size_t>(src)].azimuth_deg;
        const int slot = talker_slot(sep, res.tracks, az, held[src]);
        if (slot < 0 || sep0.stream(slot).id != sep.stream(slot).id) continue;
        held[src] = sep.stream(slot).id;
        const int other = 1 - src;
        const std::vector<float>* comp[3] = {&r.images[static_cast<std::size_t>(src)].second,
                                             &rd.images[static_cast<std::size_t>(other)].second, &refl[other]};
        for (int ci = 0; ci < 3; ++ci) {
          deinterleave(*comp[ci], first, img_frame);
          img_stft.process(img_frame, sp);
          sep.shadow(slot, sp, y.data());
          for (int k = 0; k < nk; ++k)
            e[src][0][ci][band[static_cast<std::size_t>(k)]] += std::norm(y[static_cast<std::size_t>(k)]);
          sep0.shadow(slot, sp, y.data());
          for (int k = 0; k < nk; ++k)
            e[src][1][ci][band[static_cast<std::size_t>(k)]] += std::norm(y[static_cast<std::size_t>(k)]);
          sep.analyse(sp, xs.data());
          for (int ch = 0; ch < m; ++ch)
            for (int k = 0; k < nk; ++k)
              emic[src][ch][ci][band[static_cast<std::size_t>(k)]] +=
                  std::norm(xs[static_cast<std::size_t>(ch * nk + k)]);
        }
      }
    }
    for (int src = 0; src < 2; ++src) {
      // best mic over the whole band (as the SIR test)
      int best = 0;
      double bsir = -1e9;
      for (int ch = 0; ch < m; ++ch) {
        double a = 0, b = 0;
        for (int bb = 0; bb < nb; ++bb) {
          a += emic[src][ch][0][bb];
          b += emic[src][ch][1][bb] + emic[src][ch][2][bb];
        }
        if (10 * std::log10(a / b) > bsir) {
          bsir = 10 * std::log10(a / b);
          best = ch;
        }
      }
      double so = 0, io = 0;
      for (int bb = 0; bb < nb; ++bb) {
        so += e[src][0][0][bb];
        io += e[src][0][1][bb] + e[src][0][2][bb];
      }
      std::printf("%s talker %d: best mic %.1f dB, stream %.1f dB, improvement %.1f\n", c.name.c_str(), src + 1, bsir,
                  10 * std::log10(so / io), 10 * std::log10(so / io) - bsir);
      for (int pth = 0; pth < 2; ++pth) {
        // normalise so the talker's own energy in the stream equals that at the best mic (per scene, whole band)
        double own = 0, ownm = 0;
        for (int bb = 0; bb < nb; ++bb) {
          own += e[src][pth][0][bb];
          ownm += emic[src][best][0][bb];
        }
        for (int ci = 0; ci < 3; ++ci)
          for (int bb = 0; bb < nb; ++bb) tot[pth][ci][bb] += e[src][pth][ci][bb] * ownm / own;
      }
      for (int ci = 0; ci < 3; ++ci)
        for (int bb = 0; bb < nb; ++bb) tot[2][ci][bb] += emic[src][best][ci][bb];
    }
  }
  const char* names[3] = {"stream", "mvdr alone", "best mic"};
  for (int pth = 0; pth < 3; ++pth) {
    double all = 0;
    for (int bb = 0; bb < nb; ++bb) all += tot[pth][1][bb] + tot[pth][2][bb];
    std::printf("%s (12 talkers pooled; own energy scaled to the best mic's):\n", names[pth]);
    for (int bb = 0; bb < nb; ++bb)
      std::printf(
          "  %5.0f-%5.0f Hz: own %6.1f dB, SIR %5.1f dB (direct %5.1f, refl %5.1f); interference share %4.1f %% "
          "(direct %4.1f %%, refl %4.1f %%)\n",
          edges[bb], edges[bb + 1], 10 * std::log10(tot[pth][0][bb]),
          10 * std::log10(tot[pth][0][bb] / (tot[pth][1][bb] + tot[pth][2][bb])),
          10 * std::log10(tot[pth][0][bb] / tot[pth][1][bb]), 10 * std::log10(tot[pth][0][bb] / tot[pth][2][bb]),
          100 * (tot[pth][1][bb] + tot[pth][2][bb]) / all, 100 * tot[pth][1][bb] / all, 100 * tot[pth][2][bb] / all);
  }
  double direct = 0, all = 0;
  for (int bb = 0; bb < nb; ++bb) {
    direct += tot[0][1][bb];
    all += tot[0][1][bb] + tot[0][2][bb];
    // The post-filter raises the SIR of the MVDR alone in every band (measured by 5.4-9.0 dB).
    EXPECT_GT(tot[0][0][bb] / (tot[0][1][bb] + tot[0][2][bb]), 1.5 * tot[1][0][bb] / (tot[1][1][bb] + tot[1][2][bb]))
        << "band from " << edges[bb] << " Hz";
  }
  // The other talker's direct path is nulled: most of what is left is its reverberation (measured 11 % direct).
  EXPECT_LT(direct / all, 0.3);
}

}  // namespace
}  // namespace earshot::test
