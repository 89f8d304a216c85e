// SPDX-License-Identifier: MIT
#include "earshot/capture/file_source.hpp"

#include <samplerate.h>
#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <vector>

namespace earshot {

struct file_source::impl {
  SNDFILE* file = nullptr;
  SRC_STATE* resampler = nullptr;
  double ratio = 1.0;
  bool file_done = false, resampler_done = false;
  int channels = 0, frame = 0, hop = 0;
  std::vector<float> raw;          // interleaved, as read
  std::vector<float> raw_pending;  // interleaved input not yet consumed by the resampler
  std::vector<float> ready;        // interleaved samples at the configured rate, not yet framed
  std::size_t ready_pos = 0;       // frames consumed from `ready`
  std::vector<float> window;       // planar frame being built
  std::int64_t next_index = 0;
  std::int64_t total = 0;          // samples per channel at the configured rate (estimate when resampling)
  bool started = false, finished = false;
  std::int64_t real_samples_in_window_end = 0;  // input samples delivered so far
};

namespace {
std::string sf_problem(SNDFILE* f) { return sf_strerror(f); }
}  // namespace

file_source::file_source(const std::string& path, const settings& s, bool resample) : impl_(std::make_unique<impl>()) {
  auto fail = [&](const std::string& what) { throw input_error(diagnostic{path, 0, 0, "", "", what}); };
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) fail("cannot open the input file (missing or unreadable)");
  }
  SF_INFO info{};
  impl_->file = sf_open(path.c_str(), SFM_READ, &info);
  if (!impl_->file) fail(std::string("not a readable audio file (WAV, FLAC, ...): ") + sf_problem(nullptr));
  file_rate_ = info.samplerate;
  if (info.channels != s.num_channels)
    fail("the file has " + std::to_string(info.channels) + " channels but the config (jack.max_number_of_channel) has " +
         std::to_string(s.num_channels) + " microphones");
  if (info.frames <= 0) fail("the file holds no samples");
  impl_->channels = info.channels;
  impl_->frame = s.frame_samples;
  impl_->hop = s.hop_samples;
  if (std::abs(info.samplerate - s.sample_rate_hz) > 1e-6) {
    if (!resample)
      fail("the file's sample rate is " + std::to_string(info.samplerate) + " Hz but the config (jack.sample_rate) says " +
           std::to_string(static_cast<long>(s.sample_rate_hz)) + " Hz; pass --resample to convert it");
    int err = 0;
    impl_->resampler = src_new(SRC_SINC_BEST_QUALITY, info.channels, &err);
    if (!impl_->resampler) fail(std::string("cannot start the resampler: ") + src_strerror(err));
    impl_->ratio = s.sample_rate_hz / info.samplerate;
  }
  impl_->total = static_cast<std::int64_t>(std::llround(static_cast<double>(info.frames) * impl_->ratio));
  duration_s_ = static_cast<double>(impl_->total) / s.sample_rate_hz;
  if (impl_->total < s.frame_samples)
    fail("the file is shorter than one analysis frame (" + std::to_string(impl_->total) + " < " +
         std::to_string(s.frame_samples) + " samples, jack.capture_buffer_size)");
  impl_->window.assign(static_cast<std::size_t>(s.num_channels) * s.frame_samples, 0.0f);
}

file_source::~file_source() {
  if (impl_->resampler) src_delete(impl_->resampler);
  if (impl_->file) sf_close(impl_->file);
}

bool file_source::next(audio_frame& out) {
  impl& m = *impl_;
  if (m.finished) return false;
  const int ch = m.channels;
  // Tops `ready` up to at least `need` frames, unless the input ends first.
  auto fill = [&](std::size_t need) {
    constexpr sf_count_t chunk = 4096;
    while (m.ready.size() / ch - m.ready_pos < need && !(m.file_done && (!m.resampler || m.resampler_done))) {
      if (m.ready_pos > 0) {
        m.ready.erase(m.ready.begin(), m.ready.begin() + static_cast<std::ptrdiff_t>(m.ready_pos * ch));
        m.ready_pos = 0;
      }
      m.raw.resize(static_cast<std::size_t>(chunk) * ch);
      sf_count_t got = 0;
      if (!m.file_done) {
        got = sf_readf_float(m.file, m.raw.data(), chunk);
        if (got < chunk) m.file_done = true;
      }
      for (sf_count_t i = 0; i < got * ch; ++i) {
        float& v = m.raw[static_cast<std::size_t>(i)];
        if (!std::isfinite(v)) {
          v = 0.0f;
          ++counters_.nan_zeroed;
        } else if (std::abs(v) >= 0.999f) {
          ++counters_.clipped;
        }
      }
      if (!m.resampler) {
        m.ready.insert(m.ready.end(), m.raw.begin(), m.raw.begin() + got * ch);
        continue;
      }
      m.raw_pending.insert(m.raw_pending.end(), m.raw.begin(), m.raw.begin() + got * ch);
      std::vector<float> converted(static_cast<std::size_t>((m.raw_pending.size() / ch) * m.ratio + 64) * ch);
      SRC_DATA d{};
      d.data_in = m.raw_pending.data();
      d.input_frames = static_cast<long>(m.raw_pending.size() / ch);
      d.data_out = converted.data();
      d.output_frames = static_cast<long>(converted.size() / ch);
      d.src_ratio = m.ratio;
      d.end_of_input = m.file_done ? 1 : 0;
      if (src_process(m.resampler, &d) != 0) m.resampler_done = true;
      m.raw_pending.erase(m.raw_pending.begin(), m.raw_pending.begin() + d.input_frames_used * ch);
      m.ready.insert(m.ready.end(), converted.begin(), converted.begin() + d.output_frames_gen * ch);
      if (m.file_done && d.output_frames_gen == 0 && m.raw_pending.empty()) m.resampler_done = true;
    }
  };
  const std::size_t fresh = m.started ? static_cast<std::size_t>(m.hop) : static_cast<std::size_t>(m.frame);
  fill(fresh);
  const std::size_t available = std::min(fresh, m.ready.size() / ch - m.ready_pos);
  if (m.started && available == 0) {  // the previous frame already held the last sample
    m.finished = true;
    return false;
  }
  // Shift the window by the fresh count and append.
  const std::size_t keep = static_cast<std::size_t>(m.frame) - fresh;
  for (int c = 0; c < ch; ++c) {
    float* w = m.window.data() + static_cast<std::size_t>(c) * m.frame;
    if (keep > 0) std::memmove(w, w + fresh, keep * sizeof(float));
    for (std::size_t i = 0; i < fresh; ++i)
      w[keep + i] = i < available ? m.ready[(m.ready_pos + i) * ch + static_cast<std::size_t>(c)] : 0.0f;
  }
  m.ready_pos += available;
  m.real_samples_in_window_end += static_cast<std::int64_t>(available);
  counters_.samples_read += static_cast<std::int64_t>(available);
  m.started = true;

  out.index = m.next_index;
  out.first_sample = m.next_index * m.hop;
  out.padded = m.real_samples_in_window_end < out.first_sample + m.frame;
  out.gap = false;
  std::copy(m.window.begin(), m.window.end(), out.samples.begin());
  if (out.padded) ++counters_.padded_frames;
  ++m.next_index;
  // The frame that holds the last input sample is the last one.
  const bool exhausted = m.file_done && (!m.resampler || m.resampler_done) && m.ready.size() / ch == m.ready_pos;
  if (exhausted) m.finished = true;
  return true;
}

}  // namespace earshot
