// SPDX-License-Identifier: MIT
// The separated streams' way to JACK's output ports earshot:track_1 .. track_K (docs/jack.md "Track ports";
// issue 17, section 2). Two sides:
// - the processing thread (run/separate_sink.cpp) appends each slot's separated samples of a frame to that slot's
//   queue (append) and, once per hop, moves exactly one hop of every slot into a K-channel spsc_ring (push_hop):
//   a slot whose queue holds less gets silence for the rest. A track's first samples are its pre-roll (the audio
//   of the confirmation delay, separate/separator.hpp), so its slot plays that far behind the input while the
//   track lives; a queue that would exceed its capacity drops its oldest samples (counted).
// - JACK's process callback (capture_path::process) takes `frames` samples of every slot out of the ring
//   (render). It starts playing once the ring holds prime_frames (two hops and a period: the processing thread
//   delivers a hop at a time, after the frame is complete); when the ring runs dry it plays silence for what is
//   missing, counts those samples as underrun, and waits to be primed again.
// Everything is allocated in the constructor; append, push_hop and render are noexcept and allocation-free.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "earshot/capture/spsc_ring.hpp"

namespace earshot {

class track_feed {
 public:
  track_feed(int slots, int hop_samples, std::size_t queue_frames, std::size_t ring_frames, std::size_t prime_frames)
      : slots_(slots),
        hop_(static_cast<std::size_t>(hop_samples)),
        queue_cap_(std::max(queue_frames, hop_)),
        prime_(prime_frames),
        ring_(slots, std::max(ring_frames, 2 * prime_frames)),
        queues_(static_cast<std::size_t>(slots), std::vector<float>(queue_cap_, 0.0f)),
        head_(static_cast<std::size_t>(slots), 0),
        size_(static_cast<std::size_t>(slots), 0),
        hop_buf_(static_cast<std::size_t>(slots) * hop_, 0.0f),
        hop_ptrs_(static_cast<std::size_t>(slots), nullptr) {
    for (std::size_t c = 0; c < hop_ptrs_.size(); ++c) hop_ptrs_[c] = hop_buf_.data() + c * hop_;
  }
  track_feed(const track_feed&) = delete;
  track_feed& operator=(const track_feed&) = delete;

  int slots() const noexcept { return slots_; }

  // --- processing thread ---------------------------------------------------------------------------------------

  /// Appends n samples to slot's queue (0-based slot); the oldest go when it is full.
  void append(int slot, const float* x, int n) noexcept {
    const auto s = static_cast<std::size_t>(slot);
    std::vector<float>& q = queues_[s];
    for (int i = 0; i < n; ++i) {
      if (size_[s] == queue_cap_) {  // full: drop the oldest
        head_[s] = (head_[s] + 1) % queue_cap_;
        --size_[s];
        queue_dropped_.fetch_add(1, std::memory_order_relaxed);
      }
      q[(head_[s] + size_[s]) % queue_cap_] = x[i];
      ++size_[s];
    }
  }

  /// One hop of every slot into the ring (silence where a queue runs short). Dropped whole when the ring is full.
  void push_hop() noexcept {
    for (std::size_t s = 0; s < queues_.size(); ++s) {
      const std::size_t n = std::min(hop_, size_[s]);
      float* dst = hop_ptrs_[s];
      for (std::size_t i = 0; i < n; ++i) dst[i] = queues_[s][(head_[s] + i) % queue_cap_];
      std::fill(dst + n, dst + hop_, 0.0f);
      head_[s] = (head_[s] + n) % queue_cap_;
      size_[s] -= n;
    }
    ring_.push(hop_ptrs_.data(), hop_, position_, 0);
    position_ += static_cast<std::int64_t>(hop_);
  }

  // --- JACK's process callback ---------------------------------------------------------------------------------

  /// out[s] (may be null: skipped) gets `frames` samples of slot s.
  void render(float* const* out, std::size_t frames) noexcept {
    std::size_t got = 0;
    if (!primed_ && ring_.readable() >= prime_) primed_ = true;
    if (primed_) {
      got = ring_.pop(out, frames).frames;
      if (got < frames) {
        underrun_.fetch_add(frames - got, std::memory_order_relaxed);
        primed_ = false;
      }
    }
    for (int s = 0; s < slots_; ++s)
      if (out[s] != nullptr) std::fill(out[s] + got, out[s] + frames, 0.0f);
  }

  // --- counters (any thread) -----------------------------------------------------------------------------------

  /// Samples per port the callback played as silence because the ring ran dry after it had started.
  std::uint64_t underrun_frames() const noexcept { return underrun_.load(std::memory_order_relaxed); }
  /// Hops the ring had no room for.
  std::uint64_t dropped_frames() const noexcept { return ring_.dropped_frames(); }
  /// Samples dropped from full slot queues.
  std::uint64_t queue_dropped() const noexcept { return queue_dropped_.load(std::memory_order_relaxed); }

 private:
  const int slots_;
  const std::size_t hop_, queue_cap_, prime_;
  spsc_ring ring_;
  std::vector<std::vector<float>> queues_;  // processing thread only
  std::vector<std::size_t> head_, size_;
  std::vector<float> hop_buf_;
  std::vector<float*> hop_ptrs_;
  std::int64_t position_ = 0;
  bool primed_ = false;  // callback thread only
  std::atomic<std::uint64_t> underrun_{0}, queue_dropped_{0};
};

}  // namespace earshot
