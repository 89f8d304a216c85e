// SPDX-License-Identifier: MIT
// Thin owners of FFTW3 (single precision) plans and aligned buffers. Plans are made once, in the constructor
// (FFTW planning is not thread-safe: construct stages on one thread), and executed many times; execute() is
// real-time safe (no allocation, no locks).
// Sizes: a real transform of n samples has n/2 + 1 complex bins.
#pragma once

#include <cmath>
#include <cstddef>
#include <memory>
#include <numbers>
#include <span>

#include "earshot/core/complex.hpp"

namespace earshot {

/// Aligned float storage from fftwf_malloc.
template <typename T>
class fft_buffer {
 public:
  fft_buffer() = default;
  explicit fft_buffer(std::size_t n);
  T* data() noexcept { return data_.get(); }
  const T* data() const noexcept { return data_.get(); }
  std::size_t size() const noexcept { return size_; }
  std::span<T> span() noexcept { return {data_.get(), size_}; }
  std::span<const T> span() const noexcept { return {data_.get(), size_}; }
  T& operator[](std::size_t i) noexcept { return data_[i]; }
  const T& operator[](std::size_t i) const noexcept { return data_[i]; }

 private:
  struct deleter {
    void operator()(T* p) const noexcept;
  };
  std::unique_ptr<T[], deleter> data_;
  std::size_t size_ = 0;
};

/// Batched real-to-complex forward transforms of `count` signals of `n` samples each, planar in and out.
class real_fft {
 public:
  real_fft(std::size_t n, std::size_t count);
  ~real_fft();
  real_fft(const real_fft&) = delete;
  real_fft& operator=(const real_fft&) = delete;

  std::size_t size() const noexcept { return n_; }
  std::size_t num_bins() const noexcept { return n_ / 2 + 1; }
  /// count x n input samples, signal c at [c * n, (c + 1) * n).
  float* input() noexcept { return in_.data(); }
  /// count x num_bins() output bins, signal c at [c * num_bins(), ...).
  cfloat* output() noexcept { return out_.data(); }
  void execute() noexcept;

 private:
  std::size_t n_;
  fft_buffer<float> in_;
  fft_buffer<cfloat> out_;
  void* plan_ = nullptr;
};

/// Batched complex-to-real inverse transforms (unnormalised, as FFTW: forward then inverse scales by n).
class inverse_real_fft {
 public:
  /// preserve_input: the input is left as it was (FFTW_PRESERVE_INPUT), so bins a caller never writes stay zero.
  inverse_real_fft(std::size_t n, std::size_t count, bool preserve_input = false);
  ~inverse_real_fft();
  inverse_real_fft(const inverse_real_fft&) = delete;
  inverse_real_fft& operator=(const inverse_real_fft&) = delete;

  std::size_t size() const noexcept { return n_; }
  std::size_t num_bins() const noexcept { return n_ / 2 + 1; }
  cfloat* input() noexcept { return in_.data(); }
  float* output() noexcept { return out_.data(); }
  const float* output() const noexcept { return out_.data(); }
  /// Note: without preserve_input, FFTW's c2r overwrites its input.
  void execute() noexcept;

 private:
  std::size_t n_;
  fft_buffer<cfloat> in_;
  fft_buffer<float> out_;
  void* plan_ = nullptr;
};

/// Sample i of the periodic Hann window of length n (what hann_window holds, in double).
inline double hann_weight(std::size_t i, std::size_t n) noexcept {
  return 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(n));
}

/// Step `step` (0 .. length - 1) of a raised-cosine ramp rising from 0 to 1 over `length` steps, both ends
/// excluded: 0.5 - 0.5 cos(pi (step + 1) / (length + 1)).
inline double raised_cosine_ramp(int step, int length) noexcept {
  return 0.5 - 0.5 * std::cos(std::numbers::pi * (step + 1) / (length + 1));
}

/// Periodic Hann window of length n.
std::unique_ptr<float[]> hann_window(std::size_t n);

}  // namespace earshot
