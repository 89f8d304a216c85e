// SPDX-License-Identifier: MIT
#include "earshot/dsp/fft.hpp"

#include <fftw3.h>

#include <cmath>
#include <cstring>
#include <mutex>
#include <new>
#include <numbers>

namespace earshot {

namespace {
// FFTW's planner is not thread-safe; stages may be built on different threads (tests, the JACK client).
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}
}  // namespace

template <typename T>
fft_buffer<T>::fft_buffer(std::size_t n) : size_(n) {
  void* p = fftwf_malloc(sizeof(T) * (n == 0 ? 1 : n));
  if (!p) throw std::bad_alloc();
  std::memset(p, 0, sizeof(T) * (n == 0 ? 1 : n));
  data_.reset(static_cast<T*>(p));
}

template <typename T>
void fft_buffer<T>::deleter::operator()(T* p) const noexcept {
  fftwf_free(p);
}

template class fft_buffer<float>;
template class fft_buffer<cfloat>;

real_fft::real_fft(std::size_t n, std::size_t count) : n_(n), in_(n * count), out_((n / 2 + 1) * count) {
  std::lock_guard lock(planner_mutex());
  const int size = static_cast<int>(n);
  plan_ =
      fftwf_plan_many_dft_r2c(1, &size, static_cast<int>(count), in_.data(), nullptr, 1, size,
                              reinterpret_cast<fftwf_complex*>(out_.data()), nullptr, 1, size / 2 + 1, FFTW_ESTIMATE);
  if (!plan_) throw std::bad_alloc();
}

real_fft::~real_fft() {
  std::lock_guard lock(planner_mutex());
  fftwf_destroy_plan(static_cast<fftwf_plan>(plan_));
}

void real_fft::execute() noexcept { fftwf_execute(static_cast<fftwf_plan>(plan_)); }

inverse_real_fft::inverse_real_fft(std::size_t n, std::size_t count, bool preserve_input)
    : n_(n), in_((n / 2 + 1) * count), out_(n * count) {
  std::lock_guard lock(planner_mutex());
  const int size = static_cast<int>(n);
  plan_ = fftwf_plan_many_dft_c2r(1, &size, static_cast<int>(count), reinterpret_cast<fftwf_complex*>(in_.data()),
                                  nullptr, 1, size / 2 + 1, out_.data(), nullptr, 1, size,
                                  FFTW_ESTIMATE | (preserve_input ? FFTW_PRESERVE_INPUT : 0u));
  if (!plan_) throw std::bad_alloc();
}

inverse_real_fft::~inverse_real_fft() {
  std::lock_guard lock(planner_mutex());
  fftwf_destroy_plan(static_cast<fftwf_plan>(plan_));
}

void inverse_real_fft::execute() noexcept { fftwf_execute(static_cast<fftwf_plan>(plan_)); }

std::unique_ptr<float[]> hann_window(std::size_t n) {
  auto w = std::make_unique<float[]>(n);
  for (std::size_t i = 0; i < n; ++i)
    w[i] = static_cast<float>(0.5 -
                              0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(n)));
  return w;
}

}  // namespace earshot
