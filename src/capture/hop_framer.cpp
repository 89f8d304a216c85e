// SPDX-License-Identifier: MIT
#include "earshot/capture/hop_framer.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "earshot/capture/frame_source.hpp"
#include "earshot/dsp/fft.hpp"

namespace earshot {

void sanitize_samples(float* p, std::size_t n, input_counters& c) noexcept {
  // Counted first without a branch (32-bit counts per block, so that the loop vectorises: every sample of a file
  // or a JACK period passes here), and only input holding a non-finite sample is walked again to zero it. A NaN
  // fails both comparisons; an infinity passes the clip test only, and is not counted as clipped.
  constexpr std::size_t block = std::size_t{1} << 30;
  std::size_t finite = 0;
  for (std::size_t start = 0; start < n; start += block) {
    const std::size_t end = std::min(n, start + block);
    std::uint32_t f_count = 0, clip_count = 0;
    for (std::size_t i = start; i < end; ++i) {
      const float a = std::abs(p[i]);
      const std::uint32_t f = a <= std::numeric_limits<float>::max() ? 1u : 0u;
      const std::uint32_t clip = a >= 0.999f ? 1u : 0u;
      f_count += f;
      clip_count += f & clip;
    }
    finite += f_count;
    c.clipped += clip_count;
  }
  if (finite == n) return;
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(p[i])) {
      p[i] = 0.0f;
      ++c.nan_zeroed;
    }
}

hop_framer::hop_framer(int channels, int frame_samples, int hop_samples)
    : channels_(channels),
      frame_(frame_samples),
      hop_(hop_samples),
      window_(static_cast<std::size_t>(channels) * static_cast<std::size_t>(frame_samples), 0.0f),
      pointers_(static_cast<std::size_t>(channels), nullptr) {}

float* const* hop_framer::write_pointers() noexcept {
  for (int c = 0; c < channels_; ++c) pointers_[static_cast<std::size_t>(c)] = channel(c) + have_;
  return pointers_.data();
}

void hop_framer::commit(std::size_t n, std::int64_t position, std::int64_t time_us) noexcept {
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
  have_ += static_cast<int>(n);
  fresh_ += static_cast<int>(n);
}

std::int64_t hop_framer::emit(audio_frame& f) noexcept {
  fill(f, false);
  const int keep = frame_ - hop_;
  for (int c = 0; c < channels_; ++c)
    std::memmove(channel(c), channel(c) + hop_, static_cast<std::size_t>(keep) * sizeof(float));
  have_ = keep;
  fresh_ = 0;
  window_first_ += hop_;
  return last_time_us_;
}

std::int64_t hop_framer::emit_padded(audio_frame& f) noexcept {
  // The input ends inside this window. Cut straight to zeros, the window would hold a step at the end of the
  // data, the same sample on every channel: broadband, coherent at lag zero, and so a "source" wherever a DC
  // offset, a hum or a held sound was playing when the input ended. Instead the last frame_ / 4 samples of the
  // data (at most what there is) fade out with a half cosine, at the same sample on every channel, so the
  // directions in the data stay as they are: this frame's window is the analysis window times that fade. (A
  // fade of frame_ / 16 still leaked a DC offset or a 50 Hz hum into the band above the sensor noise.)
  // That window holds less of the analysis window's energy (sum of w^2, w the STFT's periodic Hann window), and
  // the noise reducer and the activity test compare a frame's power with the noise's power in full frames: the
  // data is scaled back by the square root of the ratio, at most 4 (a window holding under 1/16 of the energy
  // holds too little to restore), so that noise stays noise-level and a source keeps its SNR.
  const int fade = std::min(have_, std::max(1, frame_ / 4));
  const auto fade_weight = [&](int n) { return n < have_ - fade ? 1.0 : raised_cosine_ramp(have_ - 1 - n, fade); };
  double kept = 0.0;
  for (int n = 0; n < have_; ++n) {
    const double w = hann_weight(static_cast<std::size_t>(n), static_cast<std::size_t>(frame_)) * fade_weight(n);
    kept += w * w;
  }
  const double full = 0.375 * frame_;  // the periodic Hann window's sum of squares
  const double gain = kept > full / 16.0 ? std::sqrt(full / kept) : 4.0;
  for (int c = 0; c < channels_; ++c) {
    float* x = channel(c);
    for (int n = 0; n < have_; ++n) x[n] *= static_cast<float>(gain * fade_weight(n));
    std::fill(x + have_, x + frame_, 0.0f);
  }
  fill(f, true);
  have_ = 0;
  fresh_ = 0;
  return last_time_us_;
}

void hop_framer::fill(audio_frame& f, bool padded) noexcept {
  std::copy(window_.begin(), window_.end(), f.samples.begin());
  f.index = window_first_ / hop_;
  f.first_sample = window_first_;
  f.padded = padded;
  f.gap = gap_pending_;
  gap_pending_ = false;
}

}  // namespace earshot
