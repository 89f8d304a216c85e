// SPDX-License-Identifier: MIT
// Reads a multichannel WAV/FLAC file (libsndfile) as a frame source (frame_source.hpp): analysis frames of
// frame_samples, one every hop_samples (capture/hop_framer.hpp). The last partial frame is zero-padded and
// flagged, never dropped. NaN/Inf samples are zeroed and counted, samples at full scale counted as clipped (before
// any conversion). With resample, a file at another sample rate is converted (capture/resampler.hpp).
// Checks at open: missing/unreadable, not audio, channel count, sample rate, empty, shorter than one frame;
// each an input_error naming the file. Data that ends early (decode error, cut short) ends the run with reason
// "input_error" and a message, the frames before it kept; a directory is said to be one. A named pipe (FIFO) is read as
// a stream: while it has no writer, or its writer stalls, the stop flag (SIGINT/SIGTERM) still ends the run (before the
// audio header came: earshot::interrupted). Not real-time code (file I/O, a thread for a FIFO).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "earshot/capture/frame_source.hpp"
#include "earshot/config/settings.hpp"

namespace earshot {

class file_source final : public frame_source {
 public:
  /// `stop`: the run's stop flag, watched while a named pipe waits for its writer or for data.
  file_source(const std::string& path, const settings& s, bool resample, const std::atomic<bool>* stop = nullptr);
  ~file_source() override;
  file_source(const file_source&) = delete;
  file_source& operator=(const file_source&) = delete;

  /// The next frame (frame_source.hpp): never idle; end after the frame that holds the last sample.
  status next(audio_frame& out) override;
  void stop() noexcept override;
  bool live() const noexcept override { return false; }
  /// "end_of_input"; "input_error" when the data ended early (a decode error, a file cut short, fewer frames
  /// than the header announces), with end_message() saying what; nullptr after stop().
  const char* end_reason() const noexcept override;
  std::string end_message() const override;
  double audio_seconds() const noexcept override;
  /// samples, dropped_samples (0), xruns (0), nan_samples_zeroed, clipped_samples, padded_frames.
  void add_stats(nlohmann::json& stats) const override;

  const input_counters& counters() const noexcept { return counters_; }
  /// Input length in seconds at the configured rate (known at open).
  double duration_s() const noexcept { return duration_s_; }
  double file_sample_rate() const noexcept { return file_rate_; }

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
  input_counters counters_;
  double duration_s_ = 0, file_rate_ = 0, rate_ = 0;
};

}  // namespace earshot
