// SPDX-License-Identifier: MIT
#include "earshot/core/rounding.hpp"

#include <cmath>

namespace earshot {

double round_to(double x, double step) noexcept {
  if (!std::isfinite(x)) return 0.0;
  // Divide by the whole number 1/step (not multiply by step) so that the result is the double nearest the
  // decimal value and prints short (0.01308, not 0.013080000000000001).
  const double inv = std::round(1.0 / step);
  return std::round(x * inv) / inv;
}

}  // namespace earshot
