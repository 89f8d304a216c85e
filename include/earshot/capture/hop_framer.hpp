// SPDX-License-Identifier: MIT
// The one framer of every input: cuts frames of frame_samples every hop_samples out of a stream of contiguous
// pieces, on the grid of stream positions k * hop (frame k starts at sample k * hop; `index` is k). Samples are
// written straight into the window (write_pointers(), at most needed() of them) and committed with their stream
// position. A piece that does not follow the previous one (samples were dropped or lost) empties the window and
// resumes at the next grid point, so every frame holds contiguous audio; the frame numbers in between are skipped
// and the next frame is flagged as a gap. At the end of the input, emit_padded() gives the last, zero-padded frame
// holding the samples no frame holds yet. Allocates only at construction; every other call is noexcept.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "earshot/core/blocks.hpp"

namespace earshot {

class hop_framer {
 public:
  hop_framer(int channels, int frame_samples, int hop_samples);

  /// Samples the window still needs before it is complete.
  std::size_t needed() const noexcept { return static_cast<std::size_t>(frame_ - have_); }
  /// Where the next samples of each channel go (room for needed() of them).
  float* const* write_pointers() noexcept;
  /// Takes the n samples written at write_pointers(): their stream position, and the time stamp of the last.
  void commit(std::size_t n, std::int64_t position, std::int64_t time_us) noexcept;

  bool ready() const noexcept { return have_ == frame_; }
  /// Samples that no emitted frame holds yet.
  int fresh() const noexcept { return fresh_; }
  /// Copies the complete window into f (index, first sample, gap flag), returns the stamp of its last sample, and
  /// slides the window on by one hop.
  std::int64_t emit(audio_frame& f) noexcept;
  /// The last frame, holding the samples no frame holds yet (at the end of the input): its data faded out over
  /// the last frame / 4 samples and scaled back to a full Hann window's energy, then zero-padded.
  std::int64_t emit_padded(audio_frame& f) noexcept;

 private:
  float* channel(int c) noexcept { return window_.data() + static_cast<std::size_t>(c) * frame_; }
  void fill(audio_frame& f, bool padded) noexcept;

  int channels_, frame_, hop_;
  std::vector<float> window_;
  std::vector<float*> pointers_;
  int have_ = 0, fresh_ = 0;
  std::int64_t expected_ = 0, window_first_ = 0, skip_until_ = 0, last_time_us_ = 0;
  bool gap_pending_ = false;
};

}  // namespace earshot
