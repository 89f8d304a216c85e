// SPDX-License-Identifier: MIT
#include "earshot/beam/lag_search.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <stdexcept>

namespace earshot {

namespace {

// The loops of lag_search::best that vectorise, cloned for AVX2 (chosen once at load time; its gathers serve the
// bounds): maxima and sums in the same order per element as the SSE2 baseline's, so the same values.
__attribute__((target_clones("avx2", "default"))) float range_maxima(const float* rows, std::size_t n, int levels,
                                                                     float* table) noexcept {
  float magnitude = 0.0f;
  std::copy(rows, rows + n, table);
  for (std::size_t t = 0; t < n; ++t) magnitude = std::max(magnitude, std::abs(rows[t]));
  for (int j = 1; j < levels; ++j) {
    const float* prev = table + static_cast<std::size_t>(j - 1) * n;
    float* cur = table + static_cast<std::size_t>(j) * n;
    const std::size_t half = std::size_t{1} << (j - 1);
    for (std::size_t t = 0; t + half < n; ++t) cur[t] = std::max(prev[t], prev[t + half]);
  }
  return magnitude;
}

// bound[c] = sum over pairs q, in order, of max(T[a[q][c]], T[b[q][c]]).
__attribute__((target_clones("avx2", "default"))) void cell_bounds(const float* __restrict table,
                                                                   const std::uint32_t* __restrict a,
                                                                   const std::uint32_t* __restrict b, std::size_t pairs,
                                                                   std::size_t cells,
                                                                   float* __restrict bound) noexcept {
  for (std::size_t c = 0; c < cells; ++c) bound[c] = 0.0f;
  for (std::size_t q = 0; q < pairs; ++q)
    for (std::size_t c = 0; c < cells; ++c) bound[c] += std::max(table[a[q * cells + c]], table[b[q * cells + c]]);
}

// A float's bits as an unsigned number in the float's order (negative values reversed below the positive ones);
// x + 0.0f first makes -0 into +0, which compare equal as floats. Bounds are sums of finite values here (a NaN
// would have no place in the float order either).
std::uint32_t ordered_bits(float x) noexcept {
  const auto u = std::bit_cast<std::uint32_t>(x + 0.0f);
  return (u & 0x80000000u) != 0 ? ~u : u | 0x80000000u;
}

}  // namespace

lag_layout::lag_layout(const tdoa_table& tdoa, int up_factor)
    : max_lag(static_cast<int>(std::ceil(tdoa.max_abs())) + 1), up(up_factor), row(2 * max_lag * up_factor + 2) {
  if (row > 65535) throw std::invalid_argument("array too large for the lag table (more than 65535 upsampled lags)");
}

lag_search::lag_search(const sphere_grid& grid, const tdoa_table& tdoa, const lag_layout& layout, int max_cells)
    : num_pairs_(static_cast<int>(tdoa.num_pairs())), row_(layout.row), levels_(1), max_cells_(max_cells) {
  const std::size_t per_sphere = grid.points_per_sphere();
  // The coarse directions: the first ones of the icosphere two subdivisions coarser (its vertices are nested).
  int depth = 0;
  while (static_cast<std::size_t>(10 * (1ull << (2 * depth)) + 2) < per_sphere) ++depth;
  const std::size_t coarse = depth >= 2 ? 10 * (1ull << (2 * (depth - 2))) + 2 : std::min<std::size_t>(12, per_sphere);
  std::vector<std::uint32_t> nearest(per_sphere);
  for (std::size_t k = 0; k < per_sphere; ++k) {
    double best = -2;
    for (std::size_t c = 0; c < coarse; ++c) {
      const double d = dot(grid.directions()[k], grid.directions()[c]);
      if (d > best) best = d, nearest[k] = static_cast<std::uint32_t>(c);
    }
  }
  const std::size_t cells = grid.num_spheres() * coarse;
  std::vector<std::uint32_t> count(cells, 0);
  for (std::size_t p = 0; p < grid.num_points(); ++p)
    ++count[grid.sphere_of(p) * coarse + nearest[grid.direction_of(p)]];
  cell_begin_.assign(cells + 1, 0);
  for (std::size_t c = 0; c < cells; ++c) cell_begin_[c + 1] = cell_begin_[c] + count[c];
  point_.resize(grid.num_points());
  slot_.resize(grid.num_points());
  std::vector<std::uint32_t> fill(cell_begin_.begin(), cell_begin_.end() - 1);
  for (std::size_t p = 0; p < grid.num_points(); ++p) {
    const std::uint32_t m = fill[grid.sphere_of(p) * coarse + nearest[grid.direction_of(p)]]++;
    point_[m] = static_cast<std::uint32_t>(p);
    slot_[p] = m;
  }
  const auto P = static_cast<std::size_t>(num_pairs_);
  index_.resize(point_.size() * P);
  frac_.resize(point_.size() * P);
  for (std::size_t m = 0; m < point_.size(); ++m)
    for (std::size_t q = 0; q < P; ++q) {
      const double pos = layout.position(tdoa.at(point_[m], q));
      const int i0 = std::clamp(static_cast<int>(std::floor(pos)), 0, row_ - 2);
      index_[m * P + q] = static_cast<std::uint16_t>(i0);
      frac_[m * P + q] = static_cast<float>(pos - i0);
    }
  // Each cell's interval per pair: the lags its points interpolate between.
  std::vector<int> lo(cells * P, row_), hi(cells * P, 0);
  for (std::size_t c = 0; c < cells; ++c)
    for (std::uint32_t m = cell_begin_[c]; m < cell_begin_[c + 1]; ++m)
      for (std::size_t q = 0; q < P; ++q) {
        lo[c * P + q] = std::min<int>(lo[c * P + q], index_[m * P + q]);
        hi[c * P + q] = std::max<int>(hi[c * P + q], index_[m * P + q] + 1);
      }
  for (std::size_t i = 0; i < lo.size(); ++i)
    if (hi[i] >= lo[i])
      levels_ = std::max(levels_, static_cast<int>(std::bit_width(static_cast<unsigned>(hi[i] - lo[i] + 1))));
  range_a_.resize(cells * P);
  range_b_.resize(cells * P);
  for (std::size_t c = 0; c < cells; ++c)
    for (std::size_t q = 0; q < P; ++q) {
      const std::size_t i = c * P + q, r = q * cells + c;
      if (hi[i] < lo[i]) lo[i] = hi[i] = 0;  // an empty cell: never evaluated, any bound will do
      const int level = static_cast<int>(std::bit_width(static_cast<unsigned>(hi[i] - lo[i] + 1))) - 1;
      const std::size_t base = (static_cast<std::size_t>(level) * P + q) * static_cast<std::size_t>(row_);
      range_a_[r] = static_cast<std::uint32_t>(base + static_cast<std::size_t>(lo[i]));
      range_b_[r] = static_cast<std::uint32_t>(base + static_cast<std::size_t>(hi[i] - (1 << level) + 1));
    }
  table_.assign(static_cast<std::size_t>(levels_) * P * static_cast<std::size_t>(row_), 0.0f);
  bound_.assign(cells, 0.0f);
  order_.resize(cells);
  key_.resize(cells);
  key_swap_.resize(cells);
  counts_.resize(4 * 256);
}

void lag_search::map(const float* rows, float scale, float* out) const noexcept {
  const auto n = static_cast<std::uint32_t>(point_.size());
  float e[4];
  for (std::uint32_t m = 0; m < n; m += 4) {
    const std::uint32_t count = std::min<std::uint32_t>(4, n - m);
    member_energies(rows, m, count, e);
    for (std::uint32_t j = 0; j < count; ++j) out[point_[m + j]] = e[j] * scale;
  }
}

int lag_search::best(const float* rows, int k, hit* out) noexcept {
  const auto P = static_cast<std::size_t>(num_pairs_);
  const auto R = static_cast<std::size_t>(row_);
  const std::size_t cells = num_cells();
  k = std::clamp(k, 0, static_cast<int>(point_.size()));
  if (k == 0) return 0;
  // Sparse table of range maxima: level j holds the maximum of 2^j lags from each position.
  const float magnitude = range_maxima(rows, P * R, levels_, table_.data());
  cell_bounds(table_.data(), range_a_.data(), range_b_.data(), P, cells, bound_.data());
  // Round-off: a point's interpolated sum may exceed its cell's bound by a few units in the last place.
  const float slack = 1e-5f * magnitude * static_cast<float>(P);
  // Enough cells to hold k points twice over, and at least max_cells_.
  const std::size_t per_cell = std::max<std::size_t>(1, point_.size() / cells);
  const std::size_t cap =
      std::min(cells, std::max(static_cast<std::size_t>(max_cells_), 2 * static_cast<std::size_t>(k) / per_cell + 1));
  // The cells by decreasing bound, ties lower index first: a stable radix sort (four passes of 8 bits, least
  // significant first) of each cell's bound bits turned into an unsigned number that orders as the float does,
  // complemented, on the cells in index order. Branch-free, and cheaper than a heap even when the search takes
  // only a few cells; passes whose byte is the same for every cell are skipped.
  std::uint32_t* counts = counts_.data();
  std::fill(counts_.begin(), counts_.end(), 0u);
  for (std::size_t c = 0; c < cells; ++c) {
    const std::uint32_t d = ~ordered_bits(bound_[c]);
    key_[c] = std::uint64_t{d} << 32 | static_cast<std::uint32_t>(c);
    ++counts[d & 0xff];
    ++counts[256 + (d >> 8 & 0xff)];
    ++counts[512 + (d >> 16 & 0xff)];
    ++counts[768 + (d >> 24)];
  }
  std::uint64_t* from = key_.data();
  std::uint64_t* to = key_swap_.data();
  for (int pass = 0; pass < 4; ++pass) {
    std::uint32_t* h = counts + 256 * pass;
    const int shift = 32 + 8 * pass;
    if (h[from[0] >> shift & 0xff] == cells) continue;  // every cell has this byte: already in order
    std::uint32_t sum = 0;
    for (int b = 0; b < 256; ++b) {
      const std::uint32_t n = h[b];
      h[b] = sum;
      sum += n;
    }
    for (std::size_t c = 0; c < cells; ++c) to[h[from[c] >> shift & 0xff]++] = from[c];
    std::swap(from, to);
  }
  for (std::size_t c = 0; c < cells; ++c) order_[c] = static_cast<std::uint32_t>(from[c]);
  int count = 0;
  auto better = [](const hit& a, const hit& b) {
    return a.energy > b.energy || (a.energy == b.energy && a.index < b.index);
  };
  std::size_t i = 0;
  exact_ = false;
  for (; i < cap; ++i) {
    const std::uint32_t c = order_[i];
    if (count == k && bound_[c] + slack < out[k - 1].energy) {
      exact_ = true;
      break;
    }
    const std::uint32_t end = cell_begin_[c + 1];
    float e[4];
    for (std::uint32_t m = cell_begin_[c]; m < end; m += 4) {
      const std::uint32_t n = std::min<std::uint32_t>(4, end - m);
      member_energies(rows, m, n, e);
      for (std::uint32_t j = 0; j < n; ++j) {
        const hit h{point_[m + j], e[j]};
        if (count == k && !better(h, out[k - 1])) continue;
        int at = count < k ? count++ : k - 1;
        while (at > 0 && better(h, out[at - 1])) {
          out[at] = out[at - 1];
          --at;
        }
        out[at] = h;
      }
    }
  }
  evaluated_ = static_cast<int>(i);
  if (i == cells || (i < cells && count == k && bound_[order_[i]] + slack < out[k - 1].energy)) exact_ = true;
  return count;
}

}  // namespace earshot
