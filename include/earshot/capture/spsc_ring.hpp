// SPDX-License-Identifier: MIT
// A lock-free single-producer/single-consumer ring of multichannel float samples (docs/architecture.md
// "Data flow and threads"). Storage is planar: num_channels x capacity samples, plus one stamp per sample frame (its
// capture position and the time its block was pushed, in microseconds of the producer's clock). The capacity is
// a power of two (the requested one rounded up) and fixed at construction; nothing allocates afterwards.
// push() never blocks: a block that does not fit whole is dropped and its samples counted (atomic). The producer
// gives each block's capture position; positions advance over dropped blocks (and over anything lost before the
// ring), so the consumer sees every loss as a jump in positions: pop() stops at such a discontinuity, so each pop
// is contiguous, and captured = popped + dropped + still buffered.
// push() and pop() are noexcept, allocation-free, lock-free and real-time safe; call push() from one thread and
// pop() from one other thread only.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <new>
#include <stdexcept>
#include <vector>

namespace earshot {

/// Where a sample frame sits in the captured stream and when it arrived.
struct ring_stamp {
  std::int64_t position = 0;  ///< capture index (per channel), counting dropped samples too
  std::int64_t time_us = 0;   ///< when the block that held it was pushed (producer's clock, microseconds)
};

/// What one pop() delivered: `frames` contiguous sample frames, from stamp `first` to stamp `last`.
struct ring_read {
  std::size_t frames = 0;
  ring_stamp first, last;
};

class spsc_ring {
 public:
  /// Throws std::invalid_argument for no channels or no capacity.
  spsc_ring(int num_channels, std::size_t min_capacity_frames)
      : num_channels_(num_channels), capacity_(round_up_pow2(min_capacity_frames)), mask_(capacity_ - 1) {
    if (num_channels <= 0) throw std::invalid_argument("spsc_ring: num_channels must be > 0");
    if (min_capacity_frames == 0) throw std::invalid_argument("spsc_ring: capacity must be > 0");
    samples_.assign(static_cast<std::size_t>(num_channels) * capacity_, 0.0f);  // zero-filled: pages touched
    stamps_.assign(capacity_, ring_stamp{});
  }
  spsc_ring(const spsc_ring&) = delete;
  spsc_ring& operator=(const spsc_ring&) = delete;

  int num_channels() const noexcept { return num_channels_; }
  std::size_t capacity() const noexcept { return capacity_; }

  // --- producer side -------------------------------------------------------------------------------------------

  /// Appends `frames` sample frames (channels[c][0..frames) for each channel c) whose first one is at capture
  /// position `position` (at or after the end of the previous block), stamped with `time_us`, or drops them all
  /// when they do not fit. Returns whether they were stored. Never blocks.
  bool push(const float* const* channels, std::size_t frames, std::int64_t position, std::int64_t time_us) noexcept {
    const std::uint64_t captured = captured_.load(std::memory_order_relaxed) + frames;
    const std::uint64_t w = write_.load(std::memory_order_relaxed);
    const std::uint64_t r = read_.load(std::memory_order_acquire);
    if (frames > capacity_ - static_cast<std::size_t>(w - r)) {
      // captured before dropped: a reader that loads dropped first sees a captured count that covers it.
      captured_.store(captured, std::memory_order_release);
      dropped_.store(dropped_.load(std::memory_order_relaxed) + frames, std::memory_order_release);
      return false;
    }
    const std::size_t start = static_cast<std::size_t>(w) & mask_;
    const std::size_t first = std::min(frames, capacity_ - start);  // up to the end of the storage, then wrap
    for (int c = 0; c < num_channels_; ++c) {
      float* dst = samples_.data() + static_cast<std::size_t>(c) * capacity_;
      std::memcpy(dst + start, channels[c], first * sizeof(float));
      if (frames > first) std::memcpy(dst, channels[c] + first, (frames - first) * sizeof(float));
    }
    for (std::size_t i = 0; i < frames; ++i)
      stamps_[(start + i) & mask_] = ring_stamp{position + static_cast<std::int64_t>(i), time_us};
    write_.store(w + frames, std::memory_order_release);
    captured_.store(captured, std::memory_order_release);
    return true;
  }

  // --- consumer side -------------------------------------------------------------------------------------------

  /// Sample frames ready to pop.
  std::size_t readable() const noexcept {
    return static_cast<std::size_t>(write_.load(std::memory_order_acquire) - read_.load(std::memory_order_relaxed));
  }

  /// Copies up to `max_frames` sample frames into channels[c][0..) and removes them. Stops early before a drop
  /// (a jump in capture position), so the frames delivered are always contiguous in the captured stream.
  ring_read pop(float* const* channels, std::size_t max_frames) noexcept {
    ring_read out;
    const std::uint64_t r = read_.load(std::memory_order_relaxed);
    const std::uint64_t w = write_.load(std::memory_order_acquire);
    std::size_t n = std::min(max_frames, static_cast<std::size_t>(w - r));
    if (n == 0) return out;
    const std::size_t start = static_cast<std::size_t>(r) & mask_;
    out.first = stamps_[start];
    for (std::size_t i = 1; i < n; ++i)
      if (stamps_[(start + i) & mask_].position != out.first.position + static_cast<std::int64_t>(i)) {
        n = i;
        break;
      }
    out.last = stamps_[(start + n - 1) & mask_];
    const std::size_t first = std::min(n, capacity_ - start);
    for (int c = 0; c < num_channels_; ++c) {
      const float* src = samples_.data() + static_cast<std::size_t>(c) * capacity_;
      if (channels != nullptr && channels[c] != nullptr) {
        std::memcpy(channels[c], src + start, first * sizeof(float));
        if (n > first) std::memcpy(channels[c] + first, src, (n - first) * sizeof(float));
      }
    }
    out.frames = n;
    read_.store(r + n, std::memory_order_release);
    return out;
  }

  // --- counters (any thread) -----------------------------------------------------------------------------------

  /// Sample frames offered to push() so far, stored or dropped.
  std::uint64_t captured_frames() const noexcept { return captured_.load(std::memory_order_acquire); }
  /// Sample frames push() dropped because the ring was full. Read this before captured_frames() (and, on the
  /// consumer, popped_frames()) for a consistent snapshot: captured >= popped + dropped.
  std::uint64_t dropped_frames() const noexcept { return dropped_.load(std::memory_order_acquire); }
  /// Sample frames pop() has delivered.
  std::uint64_t popped_frames() const noexcept { return read_.load(std::memory_order_acquire); }

 private:
  static std::size_t round_up_pow2(std::size_t n) noexcept {
    std::size_t c = 1;
    while (c < n) c <<= 1;
    return c;
  }

  const int num_channels_;
  const std::size_t capacity_, mask_;
  std::vector<float> samples_;
  std::vector<ring_stamp> stamps_;
  // Each index on its own cache line, so producer and consumer do not false-share.
  alignas(64) std::atomic<std::uint64_t> write_{0};  // written by the producer
  std::atomic<std::uint64_t> dropped_{0};            // written by the producer
  std::atomic<std::uint64_t> captured_{0};           // written by the producer
  alignas(64) std::atomic<std::uint64_t> read_{0};   // written by the consumer
};

}  // namespace earshot
