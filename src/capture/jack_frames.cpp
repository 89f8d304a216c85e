// SPDX-License-Identifier: MIT
// The live frame source (see capture/jack_source.hpp): ring -> (resampler) -> hop framer -> frames, on the
// processing thread. Nothing here runs in JACK's real-time thread.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "earshot/capture/hop_framer.hpp"
#include "earshot/capture/jack_source.hpp"
#include "earshot/capture/resampler.hpp"
#include "earshot/core/rounding.hpp"

namespace earshot {

namespace {

// Moves samples from the ring into the framer, converting the rate with libsamplerate when the server's rate is
// not the config's. Positions given to the framer are at the config's rate.
class ring_reader {
 public:
  ring_reader(spsc_ring& ring, double server_rate_hz, double config_rate_hz, input_counters& counters)
      : ring_(ring), channels_(ring.num_channels()), ratio_(config_rate_hz / server_rate_hz), counters_(counters) {
    if (std::abs(ratio_ - 1.0) < 1e-12) return;
    converter_ = std::make_unique<resampler>(channels_, ratio_, resampler::quality::medium);
    const auto ch = static_cast<std::size_t>(channels_);
    planar_.assign(ch * chunk, 0.0f);
    planar_ptrs_.resize(ch);
    for (std::size_t c = 0; c < ch; ++c) planar_ptrs_[c] = planar_.data() + c * chunk;
    in_.assign(ch * chunk, 0.0f);
    out_capacity_ = static_cast<std::size_t>(std::ceil(chunk * ratio_)) + 256;
    out_.assign(ch * out_capacity_, 0.0f);
  }

  bool resampling() const noexcept { return converter_ != nullptr; }

  /// Delivers some samples to the framer (never more than it needs); false when there was nothing to deliver.
  bool step(hop_framer& f) {
    const std::size_t need = f.needed();
    if (!converter_) {
      float* const* dst = f.write_pointers();
      const ring_read r = ring_.pop(dst, need);
      if (r.frames == 0) return false;
      for (int c = 0; c < channels_; ++c) sanitize_samples(dst[c], r.frames, counters_);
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
        converter_->reset();
        out_position_ = std::llround(static_cast<double>(r.first.position) * ratio_);
      }
      expected_in_ = r.last.position + 1;
      const auto ch = static_cast<std::size_t>(channels_);
      for (std::size_t c = 0; c < ch; ++c) sanitize_samples(planar_ptrs_[c], r.frames, counters_);
      for (std::size_t i = 0; i < r.frames; ++i)
        for (std::size_t c = 0; c < ch; ++c) in_[i * ch + c] = planar_ptrs_[c][i];
      in_count_ = r.frames;
      in_time_us_ = r.last.time_us;
    }
    const resampler::result r = converter_->process(in_.data(), in_count_, out_.data(), out_capacity_, false);
    const auto ch = static_cast<std::size_t>(channels_);
    if (r.used < in_count_)
      std::memmove(in_.data(), in_.data() + r.used * ch, (in_count_ - r.used) * ch * sizeof(float));
    in_count_ -= r.used;
    out_count_ = r.generated;
    out_pos_ = 0;
    out_time_us_ = in_time_us_;
    return r.used > 0 || out_count_ > 0;
  }

 private:
  static constexpr std::size_t chunk = 1024;  // server-rate frames converted at a time
  spsc_ring& ring_;
  int channels_;
  double ratio_;
  input_counters& counters_;
  std::unique_ptr<resampler> converter_;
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

struct jack_frame_source::impl {
  impl(const settings& s, const jack_options& jo)
      : source(s, jo),
        framer(s.num_channels, s.frame_samples, s.hop_samples),
        reader(source.path().ring(), source.sample_rate_hz(), s.sample_rate_hz, counters) {}
  jack_source source;
  input_counters counters;
  hop_framer framer;
  ring_reader reader;
  latency_histogram latency;
  bool stopping = false, server_shutdown = false, last_padded = false, any_frame = false;
  std::int64_t stamp_us = 0, gap_frames = 0;
};

jack_frame_source::jack_frame_source(const settings& s, const jack_options& jo,
                                     const std::function<void(const std::string&)>& notice)
    : impl_(std::make_unique<impl>(s, jo)) {
  jack_source& source = impl_->source;
  auto say = [&](const std::string& m) {
    if (notice) notice(m);
  };
  say("JACK client " + source.client_name() + " at " + std::to_string(static_cast<long>(source.sample_rate_hz())) +
      " Hz, " + std::to_string(source.period_frames()) + " frames per period; inputs " + source.client_name() + ":" +
      s.input_port_names.front() + " ... " + s.input_port_names.back() + ", pass-through " + source.client_name() +
      ":" + s.output_port_names.front() + " ... " + s.output_port_names.back() + " (" +
      (s.passthrough_filtered ? "band-passed" : "bit-exact") + ")");
  if (jo.track_ports > 0)
    say("separated streams on " + source.client_name() + ":track_1 ... track_" + std::to_string(jo.track_ports));
  for (const auto& c : source.connections()) say("connected " + c.from + " -> " + c.to);
  if (impl_->reader.resampling())
    say("resampling " + std::to_string(static_cast<long>(source.sample_rate_hz())) + " Hz -> " +
        std::to_string(static_cast<long>(s.sample_rate_hz)) + " Hz");
}

jack_frame_source::~jack_frame_source() = default;

frame_source::status jack_frame_source::next(audio_frame& out) {
  impl& m = *impl_;
  if (!m.stopping && m.source.server_gone()) {  // no more callbacks: what the ring holds becomes frames
    m.server_shutdown = true;
    stop();
  }
  while (m.reader.step(m.framer)) {
    if (m.framer.ready()) {
      m.stamp_us = m.framer.emit(out);
      m.last_padded = false;
      m.any_frame = true;
      if (out.gap) ++m.gap_frames;
      return status::frame;
    }
  }
  if (!m.stopping) return status::idle;
  if (m.framer.fresh() > 0 && m.source.started()) {  // the samples no frame holds yet, zero-padded
    m.stamp_us = m.framer.emit_padded(out);
    m.last_padded = true;
    ++m.counters.padded_frames;
    if (out.gap) ++m.gap_frames;
    return status::frame;
  }
  return status::end;
}

void jack_frame_source::stop() noexcept {
  impl_->stopping = true;
  impl_->source.stop();
}

track_feed* jack_frame_source::tracks() noexcept { return impl_->source.path().tracks(); }

bool jack_frame_source::started() const noexcept { return impl_->source.started(); }

const char* jack_frame_source::end_reason() const noexcept {
  return impl_->server_shutdown ? "server_shutdown" : nullptr;
}

double jack_frame_source::audio_seconds() const noexcept {
  return static_cast<double>(impl_->source.path().ring().captured_frames()) / impl_->source.sample_rate_hz();
}

void jack_frame_source::frame_done() noexcept {
  // The padded last frame waited for the end of the run: its latency says nothing.
  if (!impl_->last_padded) impl_->latency.add(static_cast<double>(impl_->source.now_us() - impl_->stamp_us) / 1000.0);
}

void jack_frame_source::add_stats(nlohmann::json& j) const {
  impl& m = *impl_;  // jack_source's accessors are not const
  const spsc_ring& ring = m.source.path().ring();
  // dropped first: the captured count read after it covers every drop counted (spsc_ring.hpp), so buffered
  // below is never negative and captured = processed + dropped + buffered holds in every line.
  const auto dropped = static_cast<std::int64_t>(ring.dropped_frames());
  const auto captured = static_cast<std::int64_t>(ring.captured_frames());
  const auto processed = static_cast<std::int64_t>(ring.popped_frames());
  j["samples"] = processed;
  j["captured_samples"] = captured;
  j["processed_samples"] = processed;
  j["dropped_samples"] = dropped;
  j["buffered_samples"] = captured - processed - dropped;
  j["lost_samples"] = m.source.path().lost_frames();
  j["xruns"] = m.source.path().xruns();
  j["gap_frames"] = m.gap_frames;
  j["padded_frames"] = m.counters.padded_frames;
  j["nan_samples_zeroed"] = m.counters.nan_zeroed;
  j["clipped_samples"] = m.counters.clipped;
  j["latency_ms_p50"] = round_to(m.latency.quantile(0.50), 0.01);
  j["latency_ms_p99"] = round_to(m.latency.quantile(0.99), 0.01);
  j["latency_ms_max"] = round_to(m.latency.max_ms(), 0.01);
  j["server_sample_rate"] = static_cast<long>(m.source.sample_rate_hz());
  j["period_frames"] = m.source.period_frames();
  j["periods"] = m.source.path().periods();
  j["start_frame_time"] = m.source.start_frame_time();
  if (const track_feed* t = m.source.path().tracks()) {
    j["track_ports"] = t->slots();
    j["track_underrun_samples"] = t->underrun_frames();
    j["track_dropped_samples"] = t->dropped_frames() + t->queue_dropped();
  }
}

}  // namespace earshot

namespace {

std::unique_ptr<earshot::frame_source> make_jack_source(const earshot::settings& s, const earshot::jack_options& jo,
                                                        const std::function<void(const std::string&)>& notice,
                                                        earshot::track_feed** tracks) {
  auto source = std::make_unique<earshot::jack_frame_source>(s, jo, notice);
  if (tracks != nullptr) *tracks = source->tracks();
  return source;
}

}  // namespace

extern "C" const earshot::jack_module earshot_jack_module = {make_jack_source, earshot::list_capture_ports};
