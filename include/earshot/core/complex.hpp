// SPDX-License-Identifier: MIT
// The complex sample type of spectra (FFTW's single precision layout).
#pragma once

#include <complex>

namespace earshot {

using cfloat = std::complex<float>;

}  // namespace earshot
