// SPDX-License-Identifier: MIT
// Stamp alignment of several arrays' frames (fuse/aligner.hpp).
#include "earshot/fuse/aligner.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace earshot::fuse {

aligner::aligner(std::vector<std::string> arrays, aligner_options opt)
    : arrays_(std::move(arrays)),
      opt_(opt),
      buffers_(arrays_.size()),
      last_arrival_s_(arrays_.size(), -std::numeric_limits<double>::infinity()),
      counts_(arrays_.size()) {}

void aligner::push(std::size_t index, array_observations frame, double arrival_s) {
  if (index >= arrays_.size()) return;
  if (!std::isfinite(first_arrival_s_)) first_arrival_s_ = arrival_s;
  auto& c = counts_[index];
  ++c.frames;
  last_arrival_s_[index] = arrival_s;
  auto& b = buffers_[index];
  // Late: its step (or a later one) was already made; or out of order within the array.
  if ((any_step_ && frame.t_s <= last_step_t_) || (!b.empty() && frame.t_s <= b.back().frame.t_s)) {
    ++c.late;
    return;
  }
  if (b.size() >= opt_.max_buffered) {
    b.pop_front();
    ++c.overflow;
  }
  frame.array = arrays_[index];
  b.push_back({std::move(frame), arrival_s});
}

void aligner::end(std::size_t index) {
  if (index < arrays_.size()) counts_[index].ended = true;
}

bool aligner::finished() const noexcept {
  for (std::size_t i = 0; i < arrays_.size(); ++i)
    if (!counts_[i].ended || !buffers_[i].empty()) return false;
  return true;
}

std::vector<aligned_step> aligner::poll(double now_s) {
  std::vector<aligned_step> out;
  // An array not heard from yet is waited for as long as one that went silent: from the first frame of any.
  for (std::size_t i = 0; i < arrays_.size(); ++i)
    counts_[i].live =
        !counts_[i].ended &&
        now_s - std::max(last_arrival_s_[i], counts_[i].frames == 0 ? first_arrival_s_ : last_arrival_s_[i]) <=
            opt_.max_wait_s;
  for (;;) {
    double t0 = std::numeric_limits<double>::infinity();
    for (const auto& b : buffers_)
      if (!b.empty()) t0 = std::min(t0, b.front().frame.t_s);
    if (!std::isfinite(t0)) break;
    // Wait for a live array that has nothing buffered yet.
    bool wait = false;
    for (std::size_t i = 0; i < arrays_.size(); ++i)
      if (buffers_[i].empty() && counts_[i].live) wait = true;
    if (wait) break;
    aligned_step st;
    double sum_t = 0.0;
    st.first_arrival_s = std::numeric_limits<double>::infinity();
    st.last_arrival_s = -std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < arrays_.size(); ++i) {
      if (counts_[i].live) ++st.num_live;
      auto& b = buffers_[i];
      if (!b.empty() && b.front().frame.t_s - t0 <= opt_.tolerance_s) {
        sum_t += b.front().frame.t_s;
        st.first_arrival_s = std::min(st.first_arrival_s, b.front().arrival_s);
        st.last_arrival_s = std::max(st.last_arrival_s, b.front().arrival_s);
        st.frames.push_back(std::move(b.front().frame));
        st.arrival_s.push_back(b.front().arrival_s);
        b.pop_front();
        ++counts_[i].used;
      } else {
        st.missing.push_back(arrays_[i]);
        ++counts_[i].missing;
      }
    }
    st.t_s = sum_t / static_cast<double>(st.frames.size());
    last_step_t_ = std::max(last_step_t_, t0);
    any_step_ = true;
    out.push_back(std::move(st));
  }
  return out;
}

}  // namespace earshot::fuse
