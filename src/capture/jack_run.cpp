// SPDX-License-Identifier: MIT
// The processing thread of a live run (see capture/jack_source.hpp): ring -> (resampler) -> hop framer ->
// pipeline -> JSON lines. Nothing here runs in JACK's real-time thread.
#include <samplerate.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include "earshot/capture/jack_source.hpp"
#include "earshot/core/error.hpp"
#include "earshot/pipeline/pipeline.hpp"
#include "earshot/pipeline/run.hpp"

namespace earshot {

namespace {

// Cuts frames of frame_samples every hop_samples out of a stream of contiguous pieces, on the grid of stream
// positions k * hop_samples (as a file run does), so frame k starts at sample k * hop and `frame` is that hop
// index. Samples are written straight into the window (write_pointers(), at most needed() of them), then
// committed with their stream position. A piece that does not follow the previous one (samples were dropped or
// lost) empties the window and resumes at the next grid point, so every frame holds contiguous audio; the frame
// numbers in between are skipped and the next frame is flagged as a gap. NaN/Inf samples are zeroed and counted,
// samples at |x| >= 0.999 counted as clipped.
class hop_framer {
 public:
  hop_framer(int channels, int frame, int hop)
      : channels_(channels),
        frame_(frame),
        hop_(hop),
        window_(static_cast<std::size_t>(channels) * static_cast<std::size_t>(frame), 0.0f),
        pointers_(static_cast<std::size_t>(channels), nullptr) {}

  std::size_t needed() const noexcept { return static_cast<std::size_t>(frame_ - have_); }
  float* const* write_pointers() noexcept {
    for (int c = 0; c < channels_; ++c) pointers_[static_cast<std::size_t>(c)] = channel(c) + have_;
    return pointers_.data();
  }

  void commit(std::size_t n, std::int64_t position, std::int64_t time_us) noexcept {
    if (n == 0) return;
    last_time_us_ = time_us;
    if (position != expected_) {  // a gap: start again at the next grid point
      for (int c = 0; c < channels_; ++c) std::memmove(channel(c), channel(c) + have_, n * sizeof(float));
      have_ = 0;
      fresh_ = 0;
      gap_pending_ = true;
      skip_until_ = (position + hop_ - 1) / hop_ * hop_;
    }
    expected_ = position + static_cast<std::int64_t>(n);
    if (position < skip_until_) {  // only with an empty window: drop what comes before the grid point
      const auto skip =
          static_cast<std::size_t>(std::min<std::int64_t>(static_cast<std::int64_t>(n), skip_until_ - position));
      for (int c = 0; c < channels_; ++c) std::memmove(channel(c), channel(c) + skip, (n - skip) * sizeof(float));
      n -= skip;
      position += static_cast<std::int64_t>(skip);
      if (n == 0) return;
    }
    if (have_ == 0) window_first_ = position;
    const int count = static_cast<int>(n);
    for (int c = 0; c < channels_; ++c) {
      float* p = channel(c) + have_;
      for (int i = 0; i < count; ++i) {
        if (!std::isfinite(p[i])) {
          p[i] = 0.0f;
          ++nan_zeroed_;
        } else if (std::abs(p[i]) >= 0.999f) {
          ++clipped_;
        }
      }
    }
    have_ += count;
    fresh_ += count;
  }

  bool ready() const noexcept { return have_ == frame_; }
  /// Samples that no emitted frame holds yet.
  int fresh() const noexcept { return fresh_; }

  /// Copies the complete window into f (index, first sample, gap flag), returns the stamp of its last sample, and
  /// slides the window on by one hop.
  std::int64_t emit(audio_frame& f) noexcept {
    fill(f, false);
    const int keep = frame_ - hop_;
    for (int c = 0; c < channels_; ++c)
      std::memmove(channel(c), channel(c) + hop_, static_cast<std::size_t>(keep) * sizeof(float));
    have_ = keep;
    fresh_ = 0;
    window_first_ += hop_;
    return last_time_us_;
  }
  /// The last, zero-padded frame holding the samples no frame holds yet (at the end of a run).
  std::int64_t emit_padded(audio_frame& f) noexcept {
    for (int c = 0; c < channels_; ++c) std::fill(channel(c) + have_, channel(c) + frame_, 0.0f);
    fill(f, true);
    have_ = 0;
    fresh_ = 0;
    return last_time_us_;
  }

  std::int64_t nan_zeroed() const noexcept { return nan_zeroed_; }
  std::int64_t clipped() const noexcept { return clipped_; }

 private:
  float* channel(int c) noexcept { return window_.data() + static_cast<std::size_t>(c) * frame_; }
  void fill(audio_frame& f, bool padded) noexcept {
    std::copy(window_.begin(), window_.end(), f.samples.begin());
    f.index = window_first_ / hop_;
    f.first_sample = window_first_;
    f.padded = padded;
    f.gap = gap_pending_;
    gap_pending_ = false;
  }

  int channels_, frame_, hop_;
  std::vector<float> window_;
  std::vector<float*> pointers_;
  int have_ = 0, fresh_ = 0;
  std::int64_t expected_ = 0, window_first_ = 0, skip_until_ = 0, last_time_us_ = 0;
  bool gap_pending_ = false;
  std::int64_t nan_zeroed_ = 0, clipped_ = 0;
};

// Moves samples from the ring into the framer, converting the rate with libsamplerate when the server's rate is
// not the config's. Positions given to the framer are at the config's rate.
class ring_reader {
 public:
  ring_reader(spsc_ring& ring, double server_rate_hz, double config_rate_hz)
      : ring_(ring), channels_(ring.num_channels()), ratio_(config_rate_hz / server_rate_hz) {
    if (std::abs(ratio_ - 1.0) < 1e-12) return;
    int err = 0;
    src_ = src_new(SRC_SINC_MEDIUM_QUALITY, channels_, &err);
    if (src_ == nullptr) throw runtime_failure(std::string("cannot start the resampler: ") + src_strerror(err));
    const auto ch = static_cast<std::size_t>(channels_);
    planar_.assign(ch * chunk, 0.0f);
    planar_ptrs_.resize(ch);
    for (std::size_t c = 0; c < ch; ++c) planar_ptrs_[c] = planar_.data() + c * chunk;
    in_.assign(ch * chunk, 0.0f);
    out_capacity_ = static_cast<std::size_t>(std::ceil(chunk * ratio_)) + 256;
    out_.assign(ch * out_capacity_, 0.0f);
  }
  ~ring_reader() {
    if (src_ != nullptr) src_delete(src_);
  }
  ring_reader(const ring_reader&) = delete;
  ring_reader& operator=(const ring_reader&) = delete;

  bool resampling() const noexcept { return src_ != nullptr; }

  /// Delivers some samples to the framer (never more than it needs); false when there was nothing to deliver.
  bool step(hop_framer& f) {
    const std::size_t need = f.needed();
    if (src_ == nullptr) {
      const ring_read r = ring_.pop(f.write_pointers(), need);
      if (r.frames == 0) return false;
      f.commit(r.frames, r.first.position, r.last.time_us);
      return true;
    }
    if (out_count_ > out_pos_) {  // converted samples waiting
      const std::size_t n = std::min(need, out_count_ - out_pos_);
      float* const* dst = f.write_pointers();
      const auto ch = static_cast<std::size_t>(channels_);
      for (std::size_t c = 0; c < ch; ++c)
        for (std::size_t i = 0; i < n; ++i) dst[c][i] = out_[(out_pos_ + i) * ch + c];
      f.commit(n, out_position_, out_time_us_);
      out_pos_ += n;
      out_position_ += static_cast<std::int64_t>(n);
      return true;
    }
    if (in_count_ == 0) {  // fetch from the ring
      const ring_read r = ring_.pop(planar_ptrs_.data(), chunk);
      if (r.frames == 0) return false;
      if (r.first.position != expected_in_) {  // a drop: the converter starts afresh after it
        src_reset(src_);
        out_position_ = std::llround(static_cast<double>(r.first.position) * ratio_);
      }
      expected_in_ = r.last.position + 1;
      const auto ch = static_cast<std::size_t>(channels_);
      for (std::size_t i = 0; i < r.frames; ++i)
        for (std::size_t c = 0; c < ch; ++c) in_[i * ch + c] = planar_ptrs_[c][i];
      in_count_ = r.frames;
      in_time_us_ = r.last.time_us;
    }
    SRC_DATA d{};
    d.data_in = in_.data();
    d.input_frames = static_cast<long>(in_count_);
    d.data_out = out_.data();
    d.output_frames = static_cast<long>(out_capacity_);
    d.src_ratio = ratio_;
    d.end_of_input = 0;
    if (const int err = src_process(src_, &d); err != 0)
      throw runtime_failure(std::string("resampler failed: ") + src_strerror(err));
    const auto used = static_cast<std::size_t>(d.input_frames_used);
    const auto ch = static_cast<std::size_t>(channels_);
    if (used < in_count_) std::memmove(in_.data(), in_.data() + used * ch, (in_count_ - used) * ch * sizeof(float));
    in_count_ -= used;
    out_count_ = static_cast<std::size_t>(d.output_frames_gen);
    out_pos_ = 0;
    out_time_us_ = in_time_us_;
    return used > 0 || out_count_ > 0;
  }

 private:
  static constexpr std::size_t chunk = 1024;  // server-rate frames converted at a time
  spsc_ring& ring_;
  int channels_;
  double ratio_;
  SRC_STATE* src_ = nullptr;
  std::vector<float> planar_, in_, out_;  // in_ and out_ interleaved, as libsamplerate wants them
  std::vector<float*> planar_ptrs_;
  std::size_t in_count_ = 0, out_capacity_ = 0, out_count_ = 0, out_pos_ = 0;
  std::int64_t expected_in_ = 0, out_position_ = 0, in_time_us_ = 0, out_time_us_ = 0;
};

// Latencies in bins of 0.05 ms up to 10 s (beyond: the last bin), for p50/p99 over the whole run.
class latency_histogram {
 public:
  latency_histogram() : bins_(200000, 0) {}
  void add(double ms) noexcept {
    const auto i = static_cast<std::size_t>(std::clamp(ms / step_ms, 0.0, static_cast<double>(bins_.size() - 1)));
    ++bins_[i];
    ++count_;
    max_ms_ = std::max(max_ms_, ms);
  }
  /// The q-quantile in ms (centre of its bin); 0 with no samples.
  double quantile(double q) const noexcept {
    if (count_ == 0) return 0.0;
    const auto target = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < bins_.size(); ++i) {
      seen += bins_[i];
      if (seen >= std::max<std::uint64_t>(target, 1)) return (static_cast<double>(i) + 0.5) * step_ms;
    }
    return max_ms_;
  }
  double max_ms() const noexcept { return max_ms_; }
  std::uint64_t count() const noexcept { return count_; }

 private:
  static constexpr double step_ms = 0.05;
  std::vector<std::uint32_t> bins_;
  std::uint64_t count_ = 0;
  double max_ms_ = 0;
};

}  // namespace

jack_run_summary run_jack(const settings& s, const jack_options& jo, line_writer& out, const jack_run_options& o) {
  // The pipeline first: building it takes a while, and the ring would fill meanwhile.
  pipeline pipe(s);
  audio_frame frame(s.num_channels, s.frame_samples);
  frame_result result;
  hop_framer framer(s.num_channels, s.frame_samples, s.hop_samples);
  latency_histogram latency;

  jack_source source(s, jo);
  auto notice = [&](const std::string& m) {
    if (o.on_notice) o.on_notice(m);
  };
  notice("JACK client " + source.client_name() + " at " + std::to_string(static_cast<long>(source.sample_rate_hz())) +
         " Hz, " + std::to_string(source.period_frames()) + " frames per period; inputs " + source.client_name() + ":" +
         s.input_port_names.front() + " ... " + s.input_port_names.back() + ", pass-through " + source.client_name() +
         ":" + s.output_port_names.front() + " ... " + s.output_port_names.back() + " (" +
         (s.passthrough_filtered ? "band-passed" : "bit-exact") + ")");
  for (const auto& c : source.connections()) notice("connected " + c.from + " -> " + c.to);
  ring_reader reader(source.path().ring(), source.sample_rate_hz(), s.sample_rate_hz);
  if (reader.resampling())
    notice("resampling " + std::to_string(static_cast<long>(source.sample_rate_hz())) + " Hz -> " +
           std::to_string(static_cast<long>(s.sample_rate_hz)) + " Hz");

  using clock = std::chrono::steady_clock;
  const double cpu0 = process_cpu_seconds();
  clock::time_point start{};
  bool started = false;
  std::int64_t gap_frames = 0, padded_frames = 0;
  jack_run_summary sum;
  const spsc_ring& ring = source.path().ring();

  auto stats_line = [&](bool final) {
    // dropped first: the captured count read after it covers every drop counted (spsc_ring.hpp), so buffered
    // below is never negative and captured = processed + dropped + buffered holds in every line.
    const auto dropped = static_cast<std::int64_t>(ring.dropped_frames());
    const auto captured = static_cast<std::int64_t>(ring.captured_frames());
    const auto processed = static_cast<std::int64_t>(ring.popped_frames());
    const double wall = started ? std::chrono::duration<double>(clock::now() - start).count() : 0.0;
    const double rate = source.sample_rate_hz();
    nlohmann::json j = {{"type", "stats"},
                        {"final", final},
                        {"frames", sum.frames},
                        {"samples", processed},
                        {"captured_samples", captured},
                        {"processed_samples", processed},
                        {"dropped_samples", dropped},
                        {"buffered_samples", captured - processed - dropped},
                        {"lost_samples", source.path().lost_frames()},
                        {"xruns", source.path().xruns()},
                        {"gap_frames", gap_frames},
                        {"padded_frames", padded_frames},
                        {"nan_samples_zeroed", framer.nan_zeroed()},
                        {"clipped_samples", framer.clipped()},
                        {"latency_ms_p50", round_to(latency.quantile(0.50), 0.01)},
                        {"latency_ms_p99", round_to(latency.quantile(0.99), 0.01)},
                        {"latency_ms_max", round_to(latency.max_ms(), 0.01)},
                        {"server_sample_rate", static_cast<long>(rate)},
                        {"period_frames", source.period_frames()},
                        {"periods", source.path().periods()},
                        {"start_frame_time", source.start_frame_time()},
                        {"audio_seconds", round_to(static_cast<double>(captured) / rate, 1e-4)},
                        {"wall_seconds", round_to(wall, 1e-4)},
                        {"cpu_seconds", round_to(process_cpu_seconds() - cpu0, 1e-4)}};
    const double audio_s = static_cast<double>(captured) / rate;
    j["cpu_per_audio_second"] = audio_s > 0 ? round_to(j["cpu_seconds"].get<double>() / audio_s, 1e-5) : 0.0;
    nlohmann::json stage_ms = nlohmann::json::object();
    for (std::size_t i = 0; i < pipe.stage_seconds().size(); ++i)
      stage_ms[stage_name(static_cast<stage>(i))] =
          sum.frames > 0 ? round_to(1e3 * pipe.stage_seconds()[i] / static_cast<double>(sum.frames), 1e-4) : 0.0;
    j["stage_ms_per_frame"] = std::move(stage_ms);
    if (o.on_stats) o.on_stats(j, final);
    out.write(j);
    out.flush();
    sum.stats = std::move(j);
  };
  auto emit = [&](bool padded) {
    const std::int64_t stamp = padded ? framer.emit_padded(frame) : framer.emit(frame);
    pipe.process(frame, result);
    out.write(frame_json(result, o.sector_maps ? &pipe.sectors() : nullptr));
    out.flush();
    if (!padded) latency.add(static_cast<double>(source.now_us() - stamp) / 1000.0);  // the padded one waited
    ++sum.frames;
    if (frame.gap) ++gap_frames;
    if (frame.padded) ++padded_frames;
    // After the line and its latency: what the hook costs (publishing to --serve clients) is not in the figure.
    if (o.on_frame) o.on_frame(result, pipe);
  };

  clock::time_point next_stats{};
  while (true) {
    if (o.stop != nullptr && o.stop->load()) {
      sum.interrupted = true;
      break;
    }
    if (source.server_gone()) {
      sum.server_shutdown = true;
      break;
    }
    if (!started && source.started()) {
      started = true;
      start = clock::now();
      stats_line(false);  // capture runs: rate, period and the start frame time, for other clients
      next_stats =
          start + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(o.stats_interval_s));
    }
    bool worked = false;
    while (reader.step(framer)) {
      worked = true;
      if (framer.ready()) {
        emit(false);
        if (o.test_slow_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(o.test_slow_ms));
        break;
      }
    }
    if (started && clock::now() >= next_stats) {
      stats_line(false);
      next_stats += std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(o.stats_interval_s));
      if (next_stats < clock::now()) next_stats = clock::now();
    }
    if (!worked) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }

  // No more callbacks (stopped, or the server is gone): every sample still in the ring becomes frames, the
  // samples no frame holds yet a last zero-padded one, then stats and end.
  source.stop();
  while (reader.step(framer))
    if (framer.ready()) emit(false);
  if (framer.fresh() > 0 && started) emit(true);
  stats_line(true);
  out.write({{"type", "end"},
             {"frames", sum.frames},
             {"reason", sum.server_shutdown ? "server_shutdown" : "interrupted"},
             {"hop_s", round_to(s.hop_samples / s.sample_rate_hz, 1e-6)},
             {"frame_s", round_to(s.frame_samples / s.sample_rate_hz, 1e-6)},
             {"average_n", s.average_frames}});
  out.flush();
  return sum;
}

}  // namespace earshot
