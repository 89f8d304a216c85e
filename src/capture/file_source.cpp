// SPDX-License-Identifier: MIT
#include "earshot/capture/file_source.hpp"

#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <vector>

#include "earshot/capture/hop_framer.hpp"
#include "earshot/capture/resampler.hpp"
#include "earshot/core/error.hpp"

namespace earshot {

struct file_source::impl {
  impl(int channels, int frame, int hop) : channels(channels), framer(channels, frame, hop) {}
  SNDFILE* file = nullptr;
  std::unique_ptr<resampler> converter;
  bool file_done = false, converter_done = false, stopped = false, finished = false;
  int channels;
  hop_framer framer;
  std::vector<float> raw;      // interleaved, as read
  std::vector<float> pending;  // interleaved input not yet consumed by the converter
  std::vector<float> ready;    // interleaved samples at the configured rate, not yet framed
  std::vector<float> converted;
  std::size_t ready_pos = 0;  // frames consumed from `ready`
  std::int64_t position = 0;  // stream samples given to the framer

  std::size_t ready_frames() const noexcept { return ready.size() / static_cast<std::size_t>(channels) - ready_pos; }
  bool exhausted() const noexcept { return file_done && (!converter || converter_done); }
};

file_source::file_source(const std::string& path, const settings& s, bool resample)
    : impl_(std::make_unique<impl>(s.num_channels, s.frame_samples, s.hop_samples)), rate_(s.sample_rate_hz) {
  auto fail = [&](const std::string& what) { throw input_error(diagnostic{path, 0, 0, "", "", what}); };
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) fail("cannot open the input file (missing or unreadable)");
  }
  SF_INFO info{};
  impl_->file = sf_open(path.c_str(), SFM_READ, &info);
  if (!impl_->file) fail(std::string("not a readable audio file (WAV, FLAC, ...): ") + sf_strerror(nullptr));
  file_rate_ = info.samplerate;
  if (info.channels != s.num_channels)
    fail("the file has " + std::to_string(info.channels) +
         " channels but the config (jack.max_number_of_channel) has " + std::to_string(s.num_channels) +
         " microphones");
  if (info.frames <= 0) fail("the file holds no samples");
  double ratio = 1.0;
  if (std::abs(info.samplerate - s.sample_rate_hz) > 1e-6) {
    if (!resample)
      fail("the file's sample rate is " + std::to_string(info.samplerate) +
           " Hz but the config (jack.sample_rate) says " + std::to_string(static_cast<long>(s.sample_rate_hz)) +
           " Hz; pass --resample to convert it");
    ratio = s.sample_rate_hz / info.samplerate;
    impl_->converter = std::make_unique<resampler>(info.channels, ratio, resampler::quality::best);
  }
  const auto total = static_cast<std::int64_t>(std::llround(static_cast<double>(info.frames) * ratio));
  duration_s_ = static_cast<double>(total) / s.sample_rate_hz;
  if (total < s.frame_samples)
    fail("the file is shorter than one analysis frame (" + std::to_string(total) + " < " +
         std::to_string(s.frame_samples) + " samples, jack.capture_buffer_size)");
}

file_source::~file_source() {
  if (impl_->file) sf_close(impl_->file);
}

frame_source::status file_source::next(audio_frame& out) {
  impl& m = *impl_;
  if (m.finished) return status::end;
  if (m.stopped) {
    m.finished = true;
    return status::end;
  }
  const auto ch = static_cast<std::size_t>(m.channels);
  // Reads a chunk, checks it, converts it when resampling, and appends it to `ready`.
  auto refill = [&] {
    constexpr sf_count_t chunk = 4096;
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
    const auto got_values = static_cast<std::size_t>(got) * ch;
    sanitize_samples(m.raw.data(), got_values, counters_);
    if (!m.converter) {
      m.ready.insert(m.ready.end(), m.raw.begin(), m.raw.begin() + static_cast<std::ptrdiff_t>(got_values));
      return;
    }
    m.pending.insert(m.pending.end(), m.raw.begin(), m.raw.begin() + static_cast<std::ptrdiff_t>(got_values));
    const std::size_t pending_frames = m.pending.size() / ch;
    m.converted.resize(static_cast<std::size_t>(static_cast<double>(pending_frames) * m.converter->ratio() + 64) * ch);
    const resampler::result r = m.converter->process(m.pending.data(), pending_frames, m.converted.data(),
                                                     m.converted.size() / ch, m.file_done);
    m.pending.erase(m.pending.begin(), m.pending.begin() + static_cast<std::ptrdiff_t>(r.used * ch));
    m.ready.insert(m.ready.end(), m.converted.begin(),
                   m.converted.begin() + static_cast<std::ptrdiff_t>(r.generated * ch));
    if (m.file_done && r.generated == 0 && m.pending.empty()) m.converter_done = true;
  };
  while (!m.framer.ready()) {
    if (m.ready_frames() == 0) {
      if (m.exhausted()) break;
      refill();
      continue;
    }
    const std::size_t n = std::min(m.framer.needed(), m.ready_frames());
    float* const* dst = m.framer.write_pointers();
    for (std::size_t c = 0; c < ch; ++c)
      for (std::size_t i = 0; i < n; ++i) dst[c][i] = m.ready[(m.ready_pos + i) * ch + c];
    m.framer.commit(n, m.position, 0);
    m.position += static_cast<std::int64_t>(n);
    m.ready_pos += n;
    counters_.samples_read += static_cast<std::int64_t>(n);
  }
  if (m.framer.ready()) {
    m.framer.emit(out);
    return status::frame;
  }
  m.finished = true;
  if (m.framer.fresh() == 0) return status::end;  // the last frame already held the last sample
  m.framer.emit_padded(out);
  ++counters_.padded_frames;
  return status::frame;
}

void file_source::stop() noexcept { impl_->stopped = true; }

const char* file_source::end_reason() const noexcept { return impl_->stopped ? nullptr : "end_of_input"; }

double file_source::audio_seconds() const noexcept { return static_cast<double>(counters_.samples_read) / rate_; }

void file_source::add_stats(nlohmann::json& j) const {
  j["samples"] = counters_.samples_read;
  j["dropped_samples"] = 0;
  j["xruns"] = 0;
  j["nan_samples_zeroed"] = counters_.nan_zeroed;
  j["clipped_samples"] = counters_.clipped;
  j["padded_frames"] = counters_.padded_frames;
}

}  // namespace earshot
