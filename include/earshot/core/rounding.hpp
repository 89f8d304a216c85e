// SPDX-License-Identifier: MIT
// Rounding of figures for output lines: positions to 0.1 mm, angles to 0.01 degree, and so on.
#pragma once

namespace earshot {

/// x rounded to a multiple of step (step = 10^-k); 0 for NaN or infinity.
double round_to(double x, double step) noexcept;

}  // namespace earshot
