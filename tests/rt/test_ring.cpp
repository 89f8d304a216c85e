// SPDX-License-Identifier: MIT
// The SPSC ring (capture/spsc_ring.hpp): order and counts under a concurrent producer and consumer, drops when
// the consumer falls behind (counted, seen as a position jump, never blocking the producer), wrap-around.
// Built twice: in test_rt, and with -fsanitize=thread as test_rt_tsan.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>
#include <vector>

#include "earshot/capture/spsc_ring.hpp"

namespace {

using earshot::ring_read;
using earshot::spsc_ring;

// Sample value of channel c at capture position p: distinct per channel, exactly representable.
float value_at(int c, std::int64_t p) { return static_cast<float>((p % 1000000) * 8 + c); }

// Pushes `blocks` blocks of `block` frames whose samples encode their capture position.
void produce(spsc_ring& ring, int channels, std::size_t block, int blocks, std::int64_t& stored,
             std::chrono::microseconds pause = std::chrono::microseconds(0)) {
  std::vector<std::vector<float>> data(static_cast<std::size_t>(channels), std::vector<float>(block));
  std::vector<const float*> ptrs(static_cast<std::size_t>(channels));
  std::int64_t pos = 0;
  for (int b = 0; b < blocks; ++b) {
    for (int c = 0; c < channels; ++c) {
      for (std::size_t i = 0; i < block; ++i)
        data[static_cast<std::size_t>(c)][i] = value_at(c, pos + static_cast<std::int64_t>(i));
      ptrs[static_cast<std::size_t>(c)] = data[static_cast<std::size_t>(c)].data();
    }
    if (ring.push(ptrs.data(), block, pos, b)) stored += static_cast<std::int64_t>(block);
    pos += static_cast<std::int64_t>(block);
    if (pause.count() > 0) std::this_thread::sleep_for(pause);
  }
}

}  // namespace

TEST(rt, ring_capacity_is_a_power_of_two) {
  EXPECT_EQ(spsc_ring(2, 1000).capacity(), 1024u);
  EXPECT_EQ(spsc_ring(2, 1024).capacity(), 1024u);
  EXPECT_EQ(spsc_ring(1, 1).capacity(), 1u);
  EXPECT_THROW(spsc_ring(0, 16), std::invalid_argument);
  EXPECT_THROW(spsc_ring(2, 0), std::invalid_argument);
}

TEST(rt, ring_drops_whole_blocks_when_full_and_pop_stops_at_the_gap) {
  spsc_ring ring(2, 8);
  std::vector<float> a(6, 1.0f), b(6, 2.0f);
  const float* block_a[2] = {a.data(), a.data()};
  const float* block_b[2] = {b.data(), b.data()};
  EXPECT_TRUE(ring.push(block_a, 6, 0, 100));   // positions 0..5
  EXPECT_FALSE(ring.push(block_b, 6, 6, 200));  // 6..11 do not fit: dropped whole
  EXPECT_EQ(ring.dropped_frames(), 6u);
  EXPECT_EQ(ring.captured_frames(), 12u);
  std::vector<float> out0(16), out1(16);
  float* dst[2] = {out0.data(), out1.data()};
  ring_read r = ring.pop(dst, 4);
  EXPECT_EQ(r.frames, 4u);
  EXPECT_EQ(r.first.position, 0);
  EXPECT_EQ(r.last.position, 3);
  EXPECT_EQ(r.last.time_us, 100);
  EXPECT_TRUE(ring.push(block_b, 6, 12, 300));  // 12..17: fits now, wraps around the end of the storage
  r = ring.pop(dst, 16);                        // 4, 5, then the jump to 12: stops before it
  EXPECT_EQ(r.frames, 2u);
  EXPECT_EQ(r.last.position, 5);
  r = ring.pop(dst, 16);
  EXPECT_EQ(r.frames, 6u);
  EXPECT_EQ(r.first.position, 12);
  EXPECT_EQ(r.last.time_us, 300);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(out1[static_cast<std::size_t>(i)], 2.0f);
  EXPECT_EQ(ring.popped_frames() + ring.dropped_frames(), ring.captured_frames());
  EXPECT_EQ(ring.readable(), 0u);
  // A jump the producer reports (samples lost before the ring): not a drop, but pop() still stops at it.
  EXPECT_TRUE(ring.push(block_a, 2, 18, 400));
  EXPECT_TRUE(ring.push(block_a, 2, 40, 500));
  r = ring.pop(dst, 16);
  EXPECT_EQ(r.frames, 2u);
  EXPECT_EQ(r.last.position, 19);
  r = ring.pop(dst, 16);
  EXPECT_EQ(r.first.position, 40);
  EXPECT_EQ(ring.dropped_frames(), 6u);
  EXPECT_EQ(ring.captured_frames(), 22u);
}

// A producer at full speed and a consumer reading odd-sized pieces: every sample arrives once, in order, on the
// right channel; captured = popped + dropped.
TEST(rt, ring_keeps_order_and_counts_under_concurrency) {
  constexpr int channels = 3;
  constexpr std::size_t block = 96;
  constexpr int blocks = 20000;
  spsc_ring ring(channels, 4096);
  std::int64_t stored = 0;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    produce(ring, channels, block, blocks, stored);
    done.store(true, std::memory_order_release);
  });
  std::vector<std::vector<float>> out(channels, std::vector<float>(1024));  // pieces are at most 1009
  std::vector<float*> dst(channels);
  for (int c = 0; c < channels; ++c) dst[static_cast<std::size_t>(c)] = out[static_cast<std::size_t>(c)].data();
  std::int64_t popped = 0, expected = 0, jumps = 0, bad = 0;
  std::size_t piece = 1;
  while (true) {
    const bool finished = done.load(std::memory_order_acquire);
    const ring_read r = ring.pop(dst.data(), piece);
    piece = piece % 997 + 13;
    if (r.frames == 0) {
      if (finished) break;
      std::this_thread::yield();
      continue;
    }
    if (r.first.position != expected) {
      ++jumps;
      if (r.first.position < expected) ++bad;  // never backwards
    }
    if (r.last.position - r.first.position + 1 != static_cast<std::int64_t>(r.frames)) ++bad;
    for (std::size_t i = 0; i < r.frames; ++i)
      for (int c = 0; c < channels; ++c)
        if (out[static_cast<std::size_t>(c)][i] != value_at(c, r.first.position + static_cast<std::int64_t>(i))) ++bad;
    popped += static_cast<std::int64_t>(r.frames);
    expected = r.last.position + 1;
  }
  producer.join();
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(popped, stored);
  EXPECT_EQ(ring.captured_frames(), static_cast<std::uint64_t>(block) * blocks);
  EXPECT_EQ(ring.popped_frames(), static_cast<std::uint64_t>(popped));
  EXPECT_EQ(ring.popped_frames() + ring.dropped_frames(), ring.captured_frames());
  EXPECT_LE(jumps, static_cast<std::int64_t>(ring.dropped_frames() / block));
}

// A consumer that is far too slow, then stops reading altogether: the producer keeps going and finishes anyway
// (push never waits for the consumer), the ring drops whole blocks and counts them, and the consumer sees each
// drop as a jump in capture position.
TEST(rt, ring_slow_consumer_drops_are_counted_and_the_producer_never_waits) {
  constexpr int channels = 2;
  constexpr std::size_t block = 64;
  constexpr int blocks = 400;
  spsc_ring ring(channels, 512);
  std::int64_t stored = 0;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    produce(ring, channels, block, blocks, stored, std::chrono::microseconds(100));
    done.store(true, std::memory_order_release);
  });
  std::vector<float> a(block), b(block);
  float* dst[2] = {a.data(), b.data()};
  std::int64_t popped = 0, expected = 0, jumps = 0;
  auto take = [&](std::size_t max) {
    const ring_read r = ring.pop(dst, max);
    if (r.frames == 0) return false;
    if (r.first.position != expected) ++jumps;
    expected = r.last.position + 1;
    popped += static_cast<std::int64_t>(r.frames);
    return true;
  };
  for (int i = 0; i < 20 && !done.load(std::memory_order_acquire); ++i) {
    take(block / 2);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));  // much slower than the producer
  }
  // Stop reading: a producer that waited for room would never finish.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!done.load(std::memory_order_acquire) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const bool finished_unread = done.load(std::memory_order_acquire);
  producer.join();
  EXPECT_TRUE(finished_unread);
  while (take(block / 2)) {
  }
  EXPECT_GT(ring.dropped_frames(), 0u);
  EXPECT_EQ(ring.dropped_frames() % block, 0u);  // whole blocks
  EXPECT_GT(jumps, 0);
  EXPECT_EQ(popped, stored);
  EXPECT_EQ(ring.popped_frames() + ring.dropped_frames(), ring.captured_frames());
  EXPECT_EQ(ring.captured_frames(), block * blocks);
}
