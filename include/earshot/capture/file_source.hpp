// SPDX-License-Identifier: MIT
// Reads a multichannel WAV/FLAC file (libsndfile) and cuts it into analysis frames of frame_samples, one every
// hop_samples (frame k starts at input sample k * hop). The last partial frame is zero-padded and flagged, never
// dropped. NaN/Inf samples are zeroed and counted; samples at full scale are counted as clipped. With resample,
// a file at another sample rate is converted (libsamplerate, streaming) to the configured rate.
// Checks at open: missing/unreadable, not audio, channel count, sample rate, empty, shorter than one frame;
// each an input_error naming the file. Not real-time code (file I/O).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "earshot/config/settings.hpp"
#include "earshot/core/blocks.hpp"

namespace earshot {

struct input_counters {
  std::int64_t samples_read = 0;  ///< per channel, at the configured rate
  std::int64_t nan_zeroed = 0;    ///< individual samples (all channels)
  std::int64_t clipped = 0;       ///< individual samples at |x| >= 0.999 (all channels)
  std::int64_t padded_frames = 0;
};

class file_source {
 public:
  file_source(const std::string& path, const settings& s, bool resample);
  ~file_source();
  file_source(const file_source&) = delete;
  file_source& operator=(const file_source&) = delete;

  /// Fills the next frame; false at the end of the input.
  bool next(audio_frame& out);
  const input_counters& counters() const noexcept { return counters_; }
  /// Input length in seconds at the configured rate (known at open).
  double duration_s() const noexcept { return duration_s_; }
  double file_sample_rate() const noexcept { return file_rate_; }

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
  input_counters counters_;
  double duration_s_ = 0, file_rate_ = 0;
};

}  // namespace earshot
