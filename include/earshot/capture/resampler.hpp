// SPDX-License-Identifier: MIT
// The one sample-rate converter of every input (libsamplerate, streaming, interleaved float): a file at another
// rate (`run --resample`) and a JACK server running at another rate than the config's. Not real-time code
// (libsamplerate's sinc converters); the buffers are the caller's.
#pragma once

#include <cstddef>

namespace earshot {

class resampler {
 public:
  enum class quality { best, medium };
  /// ratio = output rate / input rate. Throws runtime_failure when libsamplerate cannot start.
  resampler(int channels, double ratio, quality q);
  ~resampler();
  resampler(const resampler&) = delete;
  resampler& operator=(const resampler&) = delete;

  struct result {
    std::size_t used = 0;       ///< input frames consumed
    std::size_t generated = 0;  ///< output frames written
  };
  /// Converts up to in_frames interleaved frames into out (room for out_frames). end_of_input flushes the
  /// converter's memory. Throws runtime_failure when libsamplerate reports an error.
  result process(const float* in, std::size_t in_frames, float* out, std::size_t out_frames, bool end_of_input);
  /// Forgets the past (after a gap in the input).
  void reset() noexcept;
  double ratio() const noexcept { return ratio_; }

 private:
  void* state_ = nullptr;
  double ratio_;
};

}  // namespace earshot
