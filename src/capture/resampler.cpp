// SPDX-License-Identifier: MIT
#include "earshot/capture/resampler.hpp"

#include <samplerate.h>

#include <string>

#include "earshot/core/error.hpp"

namespace earshot {

resampler::resampler(int channels, double ratio, quality q) : ratio_(ratio) {
  int err = 0;
  state_ = src_new(q == quality::best ? SRC_SINC_BEST_QUALITY : SRC_SINC_MEDIUM_QUALITY, channels, &err);
  if (state_ == nullptr) throw runtime_failure(std::string("cannot start the resampler: ") + src_strerror(err));
}

resampler::~resampler() { src_delete(static_cast<SRC_STATE*>(state_)); }

resampler::result resampler::process(const float* in, std::size_t in_frames, float* out, std::size_t out_frames,
                                     bool end_of_input) {
  SRC_DATA d{};
  d.data_in = in;
  d.input_frames = static_cast<long>(in_frames);
  d.data_out = out;
  d.output_frames = static_cast<long>(out_frames);
  d.src_ratio = ratio_;
  d.end_of_input = end_of_input ? 1 : 0;
  if (const int err = src_process(static_cast<SRC_STATE*>(state_), &d); err != 0)
    throw runtime_failure(std::string("resampler failed: ") + src_strerror(err));
  return {static_cast<std::size_t>(d.input_frames_used), static_cast<std::size_t>(d.output_frames_gen)};
}

void resampler::reset() noexcept { src_reset(static_cast<SRC_STATE*>(state_)); }

}  // namespace earshot
