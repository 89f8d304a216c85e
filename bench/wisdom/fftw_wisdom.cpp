// SPDX-License-Identifier: MIT
// Prints FFTW wisdom for the default chain's transforms (configs/roman.conf), planned as src/dsp/fft.cpp plans
// them (fftwf_malloc'd, out of place, batched): 6 forward r2c of 4096, 15 inverse c2r of 4096 (input destroyed),
// one inverse c2r of 16384 (the point spread, 4 x 4096). The output was pasted once into src/dsp/fft.cpp
// (chain_wisdom); planning by timing is not repeatable, so this is not run by the build. Not part of
// earshot_bench (bench/CMakeLists.txt globs bench/*.cpp only). Build and run on an idle core:
//   g++ -O2 bench/wisdom/fftw_wisdom.cpp -o /tmp/fftw_wisdom -lfftw3f && taskset -c 1 /tmp/fftw_wisdom
// (--patient for FFTW_PATIENT instead of FFTW_MEASURE). The chosen plans go to stderr.
#include <fftw3.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

int main(int argc, char** argv) {
  const unsigned flags = (argc > 1 && std::strcmp(argv[1], "--patient") == 0) ? FFTW_PATIENT : FFTW_MEASURE;
  int n = 4096, m = 4 * 4096;
  float* r = fftwf_alloc_real(static_cast<std::size_t>(n) * 15);
  fftwf_complex* c = fftwf_alloc_complex(static_cast<std::size_t>(n / 2 + 1) * 15);
  float* r2 = fftwf_alloc_real(static_cast<std::size_t>(m));
  fftwf_complex* c2 = fftwf_alloc_complex(static_cast<std::size_t>(m / 2 + 1));
  fftwf_plan plans[3] = {
      fftwf_plan_many_dft_r2c(1, &n, 6, r, nullptr, 1, n, c, nullptr, 1, n / 2 + 1, flags),
      fftwf_plan_many_dft_c2r(1, &n, 15, c, nullptr, 1, n / 2 + 1, r, nullptr, 1, n, flags),
      fftwf_plan_many_dft_c2r(1, &m, 1, c2, nullptr, 1, m / 2 + 1, r2, nullptr, 1, m, flags)};
  char* wisdom = fftwf_export_wisdom_to_string();
  std::fputs(wisdom, stdout);
  for (fftwf_plan p : plans) {
    fftwf_fprint_plan(p, stderr);
    std::fputs("\n", stderr);
    fftwf_destroy_plan(p);
  }
  std::free(wisdom);
  fftwf_free(r);
  fftwf_free(c);
  fftwf_free(r2);
  fftwf_free(c2);
  return 0;
}
