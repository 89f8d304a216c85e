// SPDX-License-Identifier: MIT
// Allocation guard: this test binary replaces the global operator new/delete with counting ones, and checks that
// the real-time paths allocate nothing after warm-up: JACK's callback body (capture_path::process, raw and
// band-passed, through a full ring and its drops), pipeline::process and separator::process.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <new>
#include <random>
#include <vector>

#include "earshot/filter/iir_bandpass.hpp"
#include "earshot/pipeline/pipeline.hpp"
#include "earshot/separate/separator.hpp"
#include "support.hpp"
#ifdef EARSHOT_HAVE_JACK
#include "earshot/capture/jack_source.hpp"
#endif

namespace {
std::atomic<long> allocations{0};
thread_local bool counting = false;

void* counted_alloc(std::size_t n) {
  if (counting) allocations.fetch_add(1, std::memory_order_relaxed);
  void* p = std::malloc(n == 0 ? 1 : n);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* counted_alloc_aligned(std::size_t n, std::align_val_t a) {
  if (counting) allocations.fetch_add(1, std::memory_order_relaxed);
  const auto align = static_cast<std::size_t>(a);
  void* p = std::aligned_alloc(align, (n + align - 1) / align * align);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

// Counts the allocations made on this thread while it lives.
class allocation_guard {
 public:
  allocation_guard() : start_(allocations.load()) { counting = true; }
  ~allocation_guard() { counting = false; }
  long count() const { return allocations.load() - start_; }

 private:
  long start_;
};
}  // namespace

void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, std::align_val_t a) { return counted_alloc_aligned(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_alloc_aligned(n, a); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_alloc(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_alloc(n);
  } catch (...) {
    return nullptr;
  }
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

TEST(rt, allocation_guard_sees_allocations) {
  allocation_guard g;
  auto* v = new std::vector<int>(100);
  const long seen = g.count();
  delete v;
  EXPECT_GE(seen, 2);  // the vector and its storage
}

#ifdef EARSHOT_HAVE_JACK
namespace {
void check_capture_path(bool filtered) {
  earshot::settings s = earshot::test::config("roman.conf");
  s.passthrough_filtered = filtered;
  constexpr std::size_t period = 512;
  const auto ch = static_cast<std::size_t>(s.num_channels);
  earshot::capture_path path(s, s.sample_rate_hz, 8192);
  earshot::iir_bandpass reference(s.band_low_hz, s.band_high_hz, s.sample_rate_hz, s.num_channels);
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.0f, 0.3f);
  std::vector<std::vector<float>> in(ch, std::vector<float>(period)), out(ch, std::vector<float>(period)),
      expect(ch, std::vector<float>(period)), popped(ch, std::vector<float>(4096));
  std::vector<const float*> in_ptrs(ch);
  std::vector<float*> out_ptrs(ch), pop_ptrs(ch);
  for (std::size_t c = 0; c < ch; ++c) {
    in_ptrs[c] = in[c].data();
    out_ptrs[c] = out[c].data();
    pop_ptrs[c] = popped[c].data();
  }
  long allocated = 0, mismatched = 0;
  for (int k = 0; k < 400; ++k) {
    for (auto& v : in)
      for (float& x : v) x = noise(rng);
    for (std::size_t c = 0; c < ch; ++c) {
      if (filtered)
        reference.process(static_cast<int>(c), in[c].data(), expect[c].data(), period);
      else
        expect[c] = in[c];
    }
    {
      allocation_guard g;  // warm-up: the first 10 periods are not counted
      path.process(in_ptrs.data(), out_ptrs.data(), period, static_cast<std::int64_t>(k) * 600,
                   k);                                         // lost: 88 per period
      if (k % 5 == 0) path.ring().pop(pop_ptrs.data(), 1024);  // a slow consumer: the ring fills and drops
      if (k >= 10) allocated += g.count();
    }
    for (std::size_t c = 0; c < ch; ++c)
      if (std::memcmp(out[c].data(), expect[c].data(), period * sizeof(float)) != 0) ++mismatched;
  }
  EXPECT_EQ(allocated, 0);
  EXPECT_EQ(mismatched, 0) << (filtered ? "filtered" : "raw") << " pass-through differs from the reference";
  EXPECT_GT(path.ring().dropped_frames(), 0u);  // the drop path ran too
  EXPECT_EQ(path.ring().captured_frames(), 400u * period);
  EXPECT_EQ(path.lost_frames(), 399u * (600 - period));
}
}  // namespace

TEST(rt, capture_path_allocates_nothing_raw) { check_capture_path(false); }
TEST(rt, capture_path_allocates_nothing_filtered) { check_capture_path(true); }

// The track ports' feed (capture/track_feed.hpp) inside the callback body: the processing side appends a hop of
// slot 1 at a time (values 1, 2, 3, ...; slot 2 gets nothing), the callback plays periods of 512. Nothing
// allocates on either side; slot 1 plays the values in order without a gap or repeat once primed, slot 2 silence;
// no underrun while the producer keeps a hop ahead, and silence counted as underrun once it stops.
TEST(rt, track_ports_allocate_nothing_and_count_underruns) {
  const earshot::settings s = earshot::test::config("roman.conf");
  constexpr std::size_t period = 512;
  const auto ch = static_cast<std::size_t>(s.num_channels);
  const auto hop = static_cast<std::size_t>(s.hop_samples);
  earshot::capture_path path(s, s.sample_rate_hz, 8192, 2, period);
  earshot::track_feed* feed = path.tracks();
  ASSERT_NE(feed, nullptr);
  std::vector<std::vector<float>> in(ch, std::vector<float>(period, 0.0f)), out(ch, std::vector<float>(period));
  std::vector<std::vector<float>> tracks(2, std::vector<float>(period));
  std::vector<const float*> in_ptrs(ch);
  std::vector<float*> out_ptrs(ch), track_ptrs{tracks[0].data(), tracks[1].data()};
  for (std::size_t c = 0; c < ch; ++c) {
    in_ptrs[c] = in[c].data();
    out_ptrs[c] = out[c].data();
  }
  std::vector<float> hop_values(hop);
  float next = 1.0f;
  std::size_t produced = 0, consumed = 0;
  std::int64_t position = 0;
  std::vector<float> played;  // slot 1's non-silent samples, reserved: not counted
  played.reserve(200 * hop);
  long allocated = 0, slot2_nonzero = 0;
  auto produce = [&] {
    for (float& x : hop_values) x = next++;
    feed->append(0, hop_values.data(), static_cast<int>(hop));
    feed->push_hop();
    produced += hop;
  };
  auto play_period = [&] {
    path.process(in_ptrs.data(), out_ptrs.data(), period, position, position, track_ptrs.data());
    position += static_cast<std::int64_t>(period);
    consumed += period;
    for (float x : tracks[0])
      if (x != 0.0f) played.push_back(x);
    for (float x : tracks[1]) slot2_nonzero += x != 0.0f;
  };
  for (int k = 0; k < 3; ++k) produce();
  for (int k = 0; k < 100; ++k) {
    allocation_guard g;
    produce();
    while (consumed + period + hop <= produced) play_period();
    if (k >= 5) allocated += g.count();
  }
  EXPECT_EQ(allocated, 0);
  EXPECT_EQ(feed->underrun_frames(), 0u);
  EXPECT_EQ(slot2_nonzero, 0);
  ASSERT_GT(played.size(), 90 * hop);
  long out_of_order = 0;
  for (std::size_t i = 0; i < played.size(); ++i) out_of_order += played[i] != static_cast<float>(i + 1);
  EXPECT_EQ(out_of_order, 0) << "slot 1 skipped or repeated samples";
  for (int k = 0; k < 40; ++k) play_period();  // the producer stops: the ring runs dry
  EXPECT_GT(feed->underrun_frames(), 0u);
  EXPECT_EQ(tracks[0], std::vector<float>(period, 0.0f)) << "an underrun plays silence";
  EXPECT_EQ(feed->dropped_frames(), 0u);
}
#endif

namespace {
// Warms a pipeline up on the room's quiet, then counts the allocations of 25 frames of a point source that starts
// after it (25 > average.n: the averaging window wraps). Returns the last frame's result. The source starts after
// the warm-up: the noise reducer takes a sound that is there unchanged from the very first frame for noise.
earshot::frame_result frames_after_warm_up(const earshot::settings& s, long& allocated) {
  earshot::pipeline p(s);
  const earshot::audio_frame f = earshot::test::point_source_frame(s, {1.0, 0.5, 0.2}, 3);
  earshot::audio_frame quiet = f;
  for (float& v : quiet.samples) v *= 1e-3f;
  earshot::frame_result r;
  for (int i = 0; i < 3; ++i) p.process(quiet, r);
  allocation_guard g;
  for (int i = 0; i < 25; ++i) p.process(f, r);
  allocated = g.count();
  return r;
}
}  // namespace

TEST(rt, pipeline_process_allocates_nothing_after_warm_up) {
  long allocated = 0;
  const earshot::frame_result r = frames_after_warm_up(earshot::test::config("roman.conf"), allocated);
  EXPECT_EQ(allocated, 0);
  EXPECT_TRUE(r.active);
  EXPECT_EQ(r.tracks.count, 1) << "a track is held: the speech stage ran under the guard";
}

TEST(rt, pipeline_with_noise_reduction_allocates_nothing_after_warm_up) {
  earshot::settings s = earshot::test::config("roman.conf");
  s.noise_reduction = true;  // MCRA, SNR weight, per-pair noise cross-spectra (issue 6)
  long allocated = 0;
  const earshot::frame_result r = frames_after_warm_up(s, allocated);
  EXPECT_EQ(allocated, 0);
  EXPECT_TRUE(std::isfinite(r.peak_energy));
}

// The separated streams (separate/separator.hpp): tracks that start (the pre-roll from the ring), continue, end
// (the overlap-add tail) and start again, with MVDR and the post-filter, allocate nothing after construction.
namespace {
void separator_allocates_nothing(const earshot::separate_options& o) {
  const earshot::settings s = earshot::test::config("roman.conf");
  earshot::pipeline p(s);
  earshot::separator sep(s, o);
  const earshot::audio_frame f = earshot::test::point_source_frame(s, {1.0, 0.5, 0.2}, 3);
  earshot::frame_result r;
  earshot::track_set tracks;
  auto set_tracks = [&](int count) {
    tracks.count = count;
    for (int i = 0; i < count; ++i) {
      tracks.items[static_cast<std::size_t>(i)].id = i + 1;
      tracks.items[static_cast<std::size_t>(i)].position =
          earshot::located_point::at(i == 0 ? earshot::vec3{1.0, 0.5, 0.2} : earshot::vec3{-0.5, 1.0, 0.0});
    }
  };
  for (int i = 0; i < 12; ++i) {  // fills the ring
    p.process(f, r);
    set_tracks(0);
    sep.process(p.last_spectra(), tracks, static_cast<std::int64_t>(i) * s.hop_samples);
  }
  long started = 0, ended = 0;
  bool finite = true;
  allocation_guard g;
  for (int i = 12; i < 40; ++i) {
    p.process(f, r);
    set_tracks(i < 20 ? 1 : i < 30 ? 2 : 1);
    sep.process(p.last_spectra(), tracks, static_cast<std::int64_t>(i) * s.hop_samples);
    for (int k = 0; k < sep.num_slots(); ++k) {
      const earshot::separated_stream& st = sep.stream(k);
      if (st.started) started += st.count;
      if (st.ended) ended += st.count;
      for (int j = 0; j < st.count; ++j) finite = finite && std::isfinite(st.samples[j]);
    }
  }
  const long allocated = g.count();
  EXPECT_EQ(allocated, 0);
  EXPECT_TRUE(finite);
  // Two starts, each with the pre-roll (10 frames) and its own frame; one end with the overlap-add tail.
  EXPECT_EQ(started, 2L * (sep.preroll_frames() + 1) * s.hop_samples);
  EXPECT_EQ(ended, static_cast<long>(sep.tail_samples()));
}
}  // namespace

TEST(rt, separator_allocates_nothing) { separator_allocates_nothing({}); }

// The same with the shares from a finer STFT (separate_options::share_stft_s).
TEST(rt, separator_with_finer_shares_allocates_nothing) {
  earshot::separate_options o;
  o.share_stft_s = 0.043;
  separator_allocates_nothing(o);
}

// The same with the separator's own, shorter STFT (separate_options::stft_s).
TEST(rt, separator_with_its_own_stft_allocates_nothing) {
  earshot::separate_options o;
  o.stft_s = 0.043;
  separator_allocates_nothing(o);
}
