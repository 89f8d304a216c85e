// SPDX-License-Identifier: MIT
// Where every grid point reads the pairs' upsampled cross-correlations, and the search for the grid's largest
// energies without computing the whole map (coarse to fine).
//
// The energy of grid point p is E(p) = sum over pairs q of R_q at p's TDOA, read with linear interpolation on the
// upsampled lags (beam/srp.hpp). Each sphere's fine directions are grouped into cells around the directions of a
// coarser icosphere (depth - 2: 162 cells of about 16 directions per sphere at depth 4; the icosphere's vertices
// are nested, so the coarse directions are the first fine ones). For a cell and a pair, its points' TDOAs cover
// a short interval of lags; the sum over pairs of each pair's largest correlation on its interval bounds the
// energy of every point of the cell from above. best() computes these bounds for every cell (each a constant-time
// range maximum on a sparse table of the rows), then evaluates the cells' points in the order of decreasing bound
// and stops when the next bound is below the k-th energy found: the result is then exactly the whole map's k
// largest. Where many cells have bounds above it (a frame of noise only: every pair's largest value on an
// interval adds up to about twice the map's maximum), it stops after 64 cells (of 810 at depth 4; chosen on a 60 s
// speech run: 2 of 791 active frames then peak elsewhere than the whole map's maximum, 10 with 24 cells), and the
// maximum found is the largest among the most promising cells (last_exact() says which happened). Costs about
// cells x pairs x 2 reads for the bounds and 16 x pairs reads per cell evaluated, against points x pairs x 2
// for the whole map.
//
// energy() and map() give exactly the values the pair-by-pair map gave (same float operations in the same
// order). Not thread-safe (best() uses scratch); noexcept and allocation-free after construction.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "earshot/beam/grid.hpp"
#include "earshot/beam/tdoa.hpp"

namespace earshot {

/// The upsampled lag axis of the frequency-domain beamformer: lags [-max_lag, max_lag] at `up` values per sample,
/// `row` values per pair (two more than the lags, for the interpolation's right neighbour).
struct lag_layout {
  lag_layout(const tdoa_table& tdoa, int up);
  int max_lag, up, row;
  /// Position of a TDOA (samples) on the upsampled axis.
  double position(double tau) const noexcept { return (tau + max_lag) * up; }
};

class lag_search {
 public:
  struct hit {
    std::uint32_t index = 0;  ///< grid point
    float energy = 0.0f;      ///< sum over pairs (not normalised)
  };
  /// `max_cells`: cells evaluated at most before the search settles for the best found.
  lag_search(const sphere_grid& grid, const tdoa_table& tdoa, const lag_layout& layout, int max_cells = 64);

  std::size_t num_points() const noexcept { return slot_.size(); }
  std::size_t num_cells() const noexcept { return cell_begin_.size() - 1; }
  /// E(p) of rows (num_pairs x layout.row values).
  float energy(const float* rows, std::size_t p) const noexcept { return member_energy(rows, slot_[p]); }
  /// Every point: out[p] = E(p) * scale.
  void map(const float* rows, float scale, float* out) const noexcept;
  /// The k largest E(p) (k <= num_points()), largest first (ties: lower index first), into out[k]; returns k.
  int best(const float* rows, int k, hit* out) noexcept;
  /// Whether the last best() was exact (its result equals the whole map's), and how many cells it evaluated.
  bool last_exact() const noexcept { return exact_; }
  int last_cells() const noexcept { return evaluated_; }

 private:
  int num_pairs_, row_, levels_, max_cells_;
  std::vector<std::uint32_t> point_;              // members, cell by cell: grid point index
  std::vector<std::uint32_t> slot_;               // grid point -> member
  std::vector<std::uint32_t> cell_begin_;         // cells + 1
  std::vector<std::uint16_t> index_;              // members x pairs: upsampled lag index
  std::vector<float> frac_;                       // members x pairs: its fractional part
  std::vector<std::uint32_t> range_a_, range_b_;  // pairs x cells: the two sparse-table reads of the interval
  std::vector<float> table_;                      // levels x pairs x row: range maxima over 2^level lags
  std::vector<float> bound_;                      // cells
  std::vector<std::uint32_t> order_;              // cells, by decreasing bound (ties: lower index first)
  std::vector<std::uint64_t> key_, key_swap_;     // cells: complemented ordered bound bits above the index
  std::vector<std::uint32_t> counts_;             // 4 x 256: the radix sort's byte counts
  bool exact_ = true;
  int evaluated_ = 0;
  // Four consecutive members' energies, each summed over the pairs in the same order as member_energy (the
  // same values); the four independent sums hide the float adds' latency that one sum waits on.
  void member_energies4(const float* rows, std::uint32_t m, float* out) const noexcept {
    const auto P = static_cast<std::size_t>(num_pairs_);
    const std::uint16_t* idx = index_.data() + static_cast<std::size_t>(m) * P;
    const float* fr = frac_.data() + static_cast<std::size_t>(m) * P;
    float acc[4] = {0.0f, 0.0f, 0.0f, 0.0f};
    const float* u = rows;
    for (std::size_t q = 0; q < P; ++q, u += row_)
      for (std::size_t j = 0; j < 4; ++j) {
        const float a = u[idx[j * P + q]], b = u[idx[j * P + q] + 1];
        acc[j] += a + fr[j * P + q] * (b - a);
      }
    for (std::size_t j = 0; j < 4; ++j) out[j] = acc[j];
  }
  // The energies of members m .. m + count - 1 (count <= 4): four at a time where there are four.
  void member_energies(const float* rows, std::uint32_t m, std::uint32_t count, float* out) const noexcept {
    if (count == 4) {
      member_energies4(rows, m, out);
      return;
    }
    for (std::uint32_t j = 0; j < count; ++j) out[j] = member_energy(rows, m + j);
  }
  float member_energy(const float* rows, std::uint32_t m) const noexcept {
    const std::uint16_t* idx = index_.data() + static_cast<std::size_t>(m) * num_pairs_;
    const float* fr = frac_.data() + static_cast<std::size_t>(m) * num_pairs_;
    float acc = 0.0f;
    for (int q = 0; q < num_pairs_; ++q) {
      const float* u = rows + static_cast<std::size_t>(q) * row_;
      const float a = u[idx[q]], b = u[idx[q] + 1];
      acc += a + fr[q] * (b - a);
    }
    return acc;
  }
};

}  // namespace earshot
