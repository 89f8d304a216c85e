// SPDX-License-Identifier: MIT
// The run layer (run/runner.hpp, run/sink.hpp, run/queued_sink.hpp): each frame's line is built once and every
// sink gets the same lines in the same order; a stalled sink behind a queue never holds the run up, and what it
// loses is counted.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <future>
#include <mutex>
#include <vector>

#include "earshot/capture/hop_framer.hpp"
#include "earshot/dsp/fft.hpp"
#include "earshot/io/json_lines.hpp"
#include "earshot/run/queued_sink.hpp"
#include "earshot/run/runner.hpp"
#include "support.hpp"

namespace earshot {
namespace {

// A source of `count` frames of one point source, as a file would give them.
class test_source final : public frame_source {
 public:
  test_source(const settings& s, int count) : s_(s), count_(count) {}
  status next(audio_frame& out) override {
    if (stopped_ || given_ == count_) return status::end;
    out = test::point_source_frame(s_, {1.0, 1.0, 0.3}, static_cast<std::uint64_t>(given_ + 1), 30.0);
    out.index = given_;
    out.first_sample = static_cast<std::int64_t>(given_) * s_.hop_samples;
    ++given_;
    return status::frame;
  }
  void stop() noexcept override { stopped_ = true; }
  bool live() const noexcept override { return false; }
  const char* end_reason() const noexcept override { return stopped_ ? nullptr : "end_of_input"; }
  double audio_seconds() const noexcept override { return given_ * s_.hop_samples / s_.sample_rate_hz; }
  void add_stats(nlohmann::json& j) const override { j["samples"] = given_ * s_.hop_samples; }

 private:
  settings s_;
  int count_, given_ = 0;
  bool stopped_ = false;
};

struct recording_sink final : frame_sink {
  std::vector<std::string> lines;
  int starts = 0;
  void start(const run_context& c) override {
    ++starts;
    EXPECT_FALSE(c.live);
  }
  void frame(const frame_record& r) override {
    EXPECT_EQ(r.line, json_line_text(r.json));
    EXPECT_EQ(r.json["frame"], r.result.frame);
    lines.push_back(r.line);
  }
  void add_stats(nlohmann::json& stats, bool final) override {
    EXPECT_TRUE(final) << "a file run has one stats line";
    stats["recorded_frames"] = lines.size();
  }
  void line(const output_line& l) override { lines.push_back(l.line); }
};

TEST(run_layer, every_sink_gets_the_same_lines_built_once) {
  const settings s = test::config("roman.conf");
  runner r(s);
  recording_sink a, b;
  r.add_sink(a);
  r.add_sink(b);
  test_source source(s, 12);
  const std::uint64_t built0 = frame_json_count();
  const run_summary sum = r.run(source, run_options{});
  EXPECT_EQ(frame_json_count() - built0, 12u) << "one frame line built per frame, whatever the number of sinks";
  EXPECT_EQ(sum.frames, 12);
  EXPECT_EQ(sum.end_reason, "end_of_input");
  EXPECT_EQ(a.starts, 1);
  ASSERT_EQ(a.lines.size(), 14u) << "12 frames, stats, end";
  EXPECT_EQ(a.lines, b.lines);
  for (int i = 0; i < 12; ++i) {
    const auto j = nlohmann::json::parse(a.lines[static_cast<std::size_t>(i)]);
    EXPECT_EQ(j["type"], "frame");
    EXPECT_EQ(j["frame"], i);
  }
  const auto stats = nlohmann::json::parse(a.lines[12]);
  EXPECT_EQ(stats["type"], "stats");
  EXPECT_EQ(stats["frames"], 12);
  EXPECT_EQ(stats["recorded_frames"], 12) << "both sinks' counters, added before the line is written";
  EXPECT_EQ(stats["samples"], 12 * s.hop_samples) << "the source's counters";
  EXPECT_TRUE(stats.contains("stage_ms_per_frame"));
  const auto end = nlohmann::json::parse(a.lines[13]);
  EXPECT_EQ(end["type"], "end");
  EXPECT_EQ(end["frames"], 12);
  EXPECT_EQ(end["reason"], "end_of_input");
}

TEST(run_layer, a_stop_request_ends_the_run_with_stats_and_end) {
  const settings s = test::config("roman.conf");
  runner r(s);
  recording_sink a;
  r.add_sink(a);
  test_source source(s, 1000);
  std::atomic<bool> stop{true};
  run_options o;
  o.stop = &stop;
  const run_summary sum = r.run(source, o);
  EXPECT_TRUE(sum.interrupted);
  EXPECT_EQ(sum.end_reason, "interrupted");
  ASSERT_EQ(a.lines.size(), 2u);
  EXPECT_EQ(nlohmann::json::parse(a.lines[1])["reason"], "interrupted");
}

// A consumer that stalls (a broker that stopped reading) until released.
struct stalled_consumer final : line_consumer {
  std::mutex m;
  std::condition_variable cv;
  bool released = false;
  std::vector<queued_line> got;
  void consume(const queued_line& l) override {
    std::unique_lock lock(m);
    cv.wait(lock, [this] { return released; });
    got.push_back(l);
  }
  void release() {
    {
      std::lock_guard lock(m);
      released = true;
    }
    cv.notify_all();
  }
};

TEST(run_layer, a_stalled_queued_sink_never_holds_the_run_and_counts_what_it_drops) {
  const settings s = test::config("roman.conf");
  runner r(s);
  recording_sink file;
  r.add_sink(file);
  stalled_consumer consumer;
  constexpr int frames = 40;
  std::vector<std::string> end_lines;
  {
    queued_sink queued("test", consumer, 8, 0.2);
    r.add_sink(queued);
    test_source source(s, frames);
    // If the run waited for the consumer, it would never end: give it a generous bound instead of hanging.
    auto done = std::async(std::launch::async, [&] { return r.run(source, run_options{}); });
    ASSERT_EQ(done.wait_for(std::chrono::seconds(60)), std::future_status::ready) << "the run waited for a sink";
    const run_summary sum = done.get();
    EXPECT_EQ(sum.frames, frames);
    const nlohmann::json& st = sum.stats;
    EXPECT_EQ(st["test_delivered_frames"], 0) << "the consumer has taken nothing yet";
    EXPECT_GE(st["test_dropped_frames"].get<int>(), frames - 8 - 1) << "the queue holds 8 (+1 being handed over)";
    consumer.release();
  }  // the sink drains (up to its timeout) and stops
  std::int64_t last = -1, delivered = 0;
  for (const auto& l : consumer.got)
    if (l.type == "frame") {
      EXPECT_GT(l.json["frame"].get<std::int64_t>(), last) << "in order";
      last = l.json["frame"].get<std::int64_t>();
      EXPECT_EQ(l.line, json_line_text(l.json));
      ++delivered;
    }
  ASSERT_FALSE(consumer.got.empty());
  EXPECT_EQ(consumer.got.back().type, "end") << "stats and end lines are never dropped";
  const auto& end = consumer.got.back().json;
  EXPECT_EQ(delivered + end["test_dropped_frames"].get<std::int64_t>(), frames)
      << "delivered + dropped = frames: every frame is accounted for";
}

TEST(hop_framer, frames_on_the_hop_grid_a_gap_resumes_at_the_next_grid_point) {
  hop_framer f(1, 8, 4);
  audio_frame out(1, 8);
  auto push = [&](std::int64_t position, int n) {
    float* const* w = f.write_pointers();
    for (int i = 0; i < n; ++i) w[0][i] = static_cast<float>(position + i);
    f.commit(static_cast<std::size_t>(n), position, 0);
  };
  push(0, 8);
  ASSERT_TRUE(f.ready());
  f.emit(out);
  EXPECT_EQ(out.index, 0);
  EXPECT_EQ(out.samples[7], 7.0f);
  push(8, 4);
  ASSERT_TRUE(f.ready());
  f.emit(out);
  EXPECT_EQ(out.index, 1);
  EXPECT_EQ(out.first_sample, 4);
  EXPECT_FALSE(out.gap);
  push(13, 3);  // samples 12 was lost: resume at 16 (the next grid point)
  EXPECT_EQ(f.needed(), 8u);
  push(16, 8);
  ASSERT_TRUE(f.ready());
  f.emit(out);
  EXPECT_EQ(out.index, 4);
  EXPECT_EQ(out.samples[0], 16.0f);
  EXPECT_TRUE(out.gap);
  push(24, 2);
  EXPECT_EQ(f.fresh(), 2);
  f.emit_padded(out);
  EXPECT_TRUE(out.padded);
  EXPECT_EQ(out.index, 5);
  const float g = out.samples[3] / 23.0f;  // the gain that restores the window's energy (the next test)
  EXPECT_GT(g, 1.0f);
  EXPECT_FLOAT_EQ(out.samples[2], 22.0f * g) << "before the fade: as it came, times the gain";
  EXPECT_FLOAT_EQ(out.samples[4], 24.0f * 0.75f * g) << "a window of 8 fades its last 8 / 4 = 2 samples";
  EXPECT_FLOAT_EQ(out.samples[5], 25.0f * 0.25f * g);
  EXPECT_EQ(out.samples[6], 0.0f) << "zero-padded";
}

TEST(hop_framer, the_padded_frame_fades_the_data_out_instead_of_stepping_to_zero) {
  // A DC offset (every channel) ending 40 samples into a window of 64: the last 64 / 4 = 16 samples fall
  // smoothly towards zero on both channels alike, the ones before are untouched but for one gain, the rest is
  // zero.
  hop_framer f(2, 64, 32);
  auto* const* w = f.write_pointers();
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < 40; ++i) w[c][i] = c == 0 ? 0.25f : -0.5f;
  f.commit(40, 0, 0);
  audio_frame out;
  out.samples.assign(128, 7.0f);
  f.emit_padded(out);
  const float g = out.samples[0] / 0.25f;
  for (int c = 0; c < 2; ++c) {
    const float level = c == 0 ? 0.25f : -0.5f;
    const float* x = out.samples.data() + 64 * c;
    for (int i = 0; i < 24; ++i) EXPECT_FLOAT_EQ(x[i], level * g);
    for (int i = 24; i < 40; ++i) {
      EXPECT_LT(std::abs(x[i]), std::abs(x[i - 1])) << "channel " << c << " sample " << i;
      EXPECT_FLOAT_EQ(x[i] / level, out.samples[static_cast<std::size_t>(i)] / 0.25f) << "the same on every channel";
    }
    EXPECT_LT(std::abs(x[39]), 0.02f * std::abs(level * g)) << "the last sample of the data is near zero";
    for (int i = 40; i < 64; ++i) EXPECT_EQ(x[i], 0.0f);
  }
}

TEST(hop_framer, the_padded_frame_keeps_the_energy_a_full_window_would_see) {
  // A constant input through the STFT's Hann window: the padded frame's windowed energy equals a full frame's,
  // so that the noise reducer and the activity test see noise at noise level (and a source at its SNR).
  for (const int have : {40, 48, 60}) {
    hop_framer f(1, 64, 32);
    auto* const* w = f.write_pointers();
    for (int i = 0; i < have; ++i) w[0][i] = 1.0f;
    f.commit(static_cast<std::size_t>(have), 0, 0);
    audio_frame out;
    out.samples.assign(64, 0.0f);
    f.emit_padded(out);
    const auto hann = hann_window(64);
    double full = 0.0, kept = 0.0;
    for (int i = 0; i < 64; ++i) {
      full += double{hann[static_cast<std::size_t>(i)]} * hann[static_cast<std::size_t>(i)];
      const double v = double{out.samples[static_cast<std::size_t>(i)]} * hann[static_cast<std::size_t>(i)];
      kept += v * v;
    }
    EXPECT_NEAR(kept / full, 1.0, 1e-5) << have << " samples of 64";
  }
}

TEST(sanitize_samples, zeroes_and_counts_nan_and_counts_clipping) {
  std::vector<float> v = {0.1f, std::nanf(""), 1.0f, -0.9995f, INFINITY, 0.5f};
  input_counters c;
  sanitize_samples(v.data(), v.size(), c);
  EXPECT_EQ(c.nan_zeroed, 2);
  EXPECT_EQ(c.clipped, 2);
  EXPECT_EQ(v[1], 0.0f);
  EXPECT_EQ(v[4], 0.0f);
}

TEST(sanitize_samples, counts_the_same_in_every_lane_of_a_long_block) {
  // The counting pass is vectorised: values in every position of a long block, the last ones in its scalar tail.
  std::vector<float> v(1003, 0.25f);
  v[0] = -INFINITY;
  v[517] = std::nanf("");
  v[1002] = INFINITY;
  for (std::size_t i = 3; i < v.size(); i += 97) v[i] = (i % 2 ? -1.0f : 0.9991f);
  const auto clips = static_cast<std::int64_t>(std::count_if(v.begin(), v.end(), [](float x) {
    return std::isfinite(x) && std::abs(x) >= 0.999f;
  }));
  input_counters c;
  sanitize_samples(v.data(), v.size(), c);
  EXPECT_EQ(c.nan_zeroed, 3);
  EXPECT_EQ(c.clipped, clips);
  EXPECT_EQ(clips, 11);
  EXPECT_EQ(v[0], 0.0f);
  EXPECT_EQ(v[517], 0.0f);
  EXPECT_EQ(v[1002], 0.0f);
  EXPECT_EQ(v[1], 0.25f);
}

}  // namespace
}  // namespace earshot
