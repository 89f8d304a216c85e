// SPDX-License-Identifier: MIT
// Alignment of several arrays' frames by their stamps (docs/fuse.md "Alignment"). Each array stamps its frames
// with its own clock (t, seconds); frames of one array arrive in order. A step is made for the earliest stamp
// buffered, T: each array contributes its first buffered frame when that lies within the tolerance of T (its
// later frames are farther), and otherwise is missing from the step. A step waits for an array with nothing
// buffered while that array is live (something arrived within max_wait_s of wall time, or, for an array not heard
// from yet, the first frame of any array did) and has not ended; so a slower array is waited for, and a silent one
// is skipped after max_wait_s. A frame that arrives after a step
// later than its stamp was made is late: dropped and counted.
// Pure: the caller gives the wall-clock times (seconds, any monotonic origin). Not real-time code.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <limits>
#include <string>
#include <vector>

#include "earshot/fuse/fuser.hpp"

namespace earshot::fuse {

struct aligner_options {
  double tolerance_s = 0.05;         ///< largest |t_array - T| in one step
  double max_wait_s = 0.5;           ///< wall time an array may be silent before steps stop waiting for it
  std::size_t max_buffered = 12000;  ///< frames held per array (the oldest dropped beyond)
};

struct aligned_step {
  double t_s = 0.0;                                    ///< mean stamp of the frames in it
  std::vector<array_observations> frames;              ///< the arrays present, in the aligner's array order
  std::vector<double> arrival_s;                       ///< wall time each of them arrived
  std::vector<std::string> missing;                    ///< the arrays not in it
  double first_arrival_s = 0.0, last_arrival_s = 0.0;  ///< wall time its first and its last frame arrived
  int num_live = 0;                                    ///< arrays live when it was made
};

class aligner {
 public:
  aligner(std::vector<std::string> arrays, aligner_options opt = {});

  /// A frame of array `index` that arrived at wall time `arrival_s`.
  void push(std::size_t index, array_observations frame, double arrival_s);
  /// Array `index` sent its end line: steps no longer wait for it.
  void end(std::size_t index);
  /// The steps that can be made at wall time `now_s`, in stamp order.
  std::vector<aligned_step> poll(double now_s);
  /// Every array ended and nothing is buffered.
  bool finished() const noexcept;

  struct array_counts {
    std::uint64_t frames = 0;    ///< pushed
    std::uint64_t used = 0;      ///< in a step
    std::uint64_t late = 0;      ///< arrived after their step was made
    std::uint64_t overflow = 0;  ///< dropped from a full buffer
    std::uint64_t missing = 0;   ///< steps without this array
    bool ended = false;
    bool live = false;
  };
  const std::vector<array_counts>& counts() const noexcept { return counts_; }
  const std::vector<std::string>& arrays() const noexcept { return arrays_; }

 private:
  struct buffered {
    array_observations frame;
    double arrival_s = 0.0;
  };
  std::vector<std::string> arrays_;
  aligner_options opt_;
  std::vector<std::deque<buffered>> buffers_;
  std::vector<double> last_arrival_s_;
  std::vector<array_counts> counts_;
  double first_arrival_s_ = -std::numeric_limits<double>::infinity();  ///< of the first frame of any array
  bool any_step_ = false;
  double last_step_t_ = 0.0;
};

}  // namespace earshot::fuse
