// SPDX-License-Identifier: MIT
#include "earshot/dsp/fft.hpp"

#include <fftw3.h>

#include <cmath>
#include <cstring>
#include <mutex>
#include <new>

namespace earshot {

namespace {
// FFTW's planner is not thread-safe; stages may be built on different threads (tests, the JACK client).
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}

// FFTW_MEASURE's plans for the default chain's transforms (configs/roman.conf: 6 forward and 15 inverse transforms
// of 4096 samples, the point spread's inverse of 16384), measured once on the project's machine by
// bench/wisdom/fftw_wisdom.cpp and kept here, so that every process plans them alike (FFTW_ESTIMATE takes a plan from
// wisdom where it holds one): the same plans run to run, so the same outputs, without planning by timing in each
// process. The measured inverse plans take about 0.65x FFTW_ESTIMATE's time (docs/BENCHMARKS.md). Other sizes,
// and a CPU on which a wisdom entry's codelets do not run (FFTW then forgets the entry), plan as before.
constexpr const char* chain_wisdom = R"((fftw-3.3.10 fftwf_wisdom #x9e7d4dee #xdb14fed1 #x34bf76a4 #xeb6e8fdf
  (fftwf_rdft2_vrank_geq1_register 0 #x11bdd #x11bdd #x0 #x9f49b09d #x111b45a3 #x45ca4c4d #xcd5bb41f)
  (fftwf_codelet_r2cbIII_2 2 #x10bdd #x10bdd #x0 #x1cdcbb11 #x610ef8f4 #xf6e536ee #x4736c58d)
  (fftwf_codelet_r2cfII_32 2 #x11bdd #x11bdd #x0 #x98892b64 #xc6bd1dd9 #x42646b4e #x03e7bc5a)
  (fftwf_codelet_t2bv_64_avx 0 #x10bdd #x10bdd #x0 #x8c10a1e3 #x6ad6b65e #x27e771eb #x43fc2c0d)
  (fftwf_codelet_hc2cbdftv_2_sse2 0 #x10bdd #x10bdd #x0 #x8aca1ed4 #xcecda7ff #xd608cfd5 #xa46252f3)
  (fftwf_codelet_hc2cfdftv_32_sse2 0 #x11bdd #x11bdd #x0 #x1a5d03cf #x02e7393c #xe77ce853 #x8b5ec7f2)
  (fftwf_dft_vrank_geq1_register 0 #x10bdd #x10bdd #x0 #xb2c3c9fa #xd38b8fd8 #xa222b9c2 #x396eb78b)
  (fftwf_codelet_t2bv_64_avx 0 #x10bdd #x10bdd #x0 #x5ff9bccd #xdc2a85f0 #x61c44a1b #xc9c85ea2)
  (fftwf_codelet_n1fv_128_avx 0 #x11bdd #x11bdd #x0 #x6e6ee1b6 #x17374e7f #xb6a207c8 #x669dde41)
  (fftwf_rdft2_vrank_geq1_register 0 #x10bdd #x10bdd #x0 #xc7120a51 #x0ae26736 #x3afe2ad5 #x2619bac8)
  (fftwf_codelet_n1bv_64_avx 0 #x10bdd #x10bdd #x0 #x961ce71f #x59de6052 #x66f939c8 #xfcc9299f)
  (fftwf_codelet_r2cbIII_2 2 #x10bdd #x10bdd #x0 #x874d670c #xe7d8400c #x3bfb8e58 #x9fce3d23)
  (fftwf_codelet_r2cf_32 2 #x11bdd #x11bdd #x0 #xcd9fbd30 #xe04ffd37 #xa4502a69 #xd532a2fc)
  (fftwf_codelet_r2cb_2 2 #x10bdd #x10bdd #x0 #x4b806cf0 #xfd3bacb6 #xa2130310 #xb952ac82)
  (fftwf_codelet_t2bv_2_avx 0 #x10bdd #x10bdd #x0 #xf06b0ac4 #x8ab72ac2 #x63b670d4 #xf83e4dff)
  (fftwf_codelet_r2cb_2 2 #x10bdd #x10bdd #x0 #x47168e7b #xed4b14f8 #xcd14ccbd #xebfeb361)
  (fftwf_codelet_hc2cbdftv_2_sse2 0 #x10bdd #x10bdd #x0 #x12ee1888 #xa6d7816e #x44445183 #x348c667d)
  (fftwf_codelet_n1bv_32_avx 0 #x10bdd #x10bdd #x0 #x67196b63 #xe5dceb24 #x513ec401 #xc34633db)
))";

// Called with planner_mutex() held, before the first plan.
void import_chain_wisdom() noexcept {
  static bool imported = false;
  if (imported) return;
  imported = true;
  fftwf_import_wisdom_from_string(chain_wisdom);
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
  import_chain_wisdom();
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
  import_chain_wisdom();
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
  for (std::size_t i = 0; i < n; ++i) w[i] = static_cast<float>(hann_weight(i, n));
  return w;
}

}  // namespace earshot
