// SPDX-License-Identifier: MIT
// What every input gives the run layer (run/runner.hpp): analysis frames of frame_samples, one every
// hop_samples, frame k starting at stream sample k * hop. A file (capture/file_source.hpp) and a live JACK client
// (capture/jack_source.hpp) are frame sources; so is anything later (a network stream, another audio server).
// Also here: the one place input samples are checked (NaN/Inf zeroed and counted, full scale counted as clipped).
// Not real-time code: sources run on the processing thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "earshot/core/blocks.hpp"

namespace earshot {

/// Counters of what the input held, per channel-sample unless said otherwise.
struct input_counters {
  std::int64_t samples_read = 0;  ///< per channel, at the configured rate
  std::int64_t nan_zeroed = 0;    ///< individual samples (all channels)
  std::int64_t clipped = 0;       ///< individual samples at |x| >= 0.999 (all channels)
  std::int64_t padded_frames = 0;
};

/// Zeroes NaN/Inf samples of p[0..n) and counts them, and counts samples at |x| >= 0.999 as clipped.
void sanitize_samples(float* p, std::size_t n, input_counters& c) noexcept;

class frame_source {
 public:
  enum class status {
    frame,  ///< `out` holds the next frame
    idle,   ///< nothing yet (a live source between periods): ask again soon
    end     ///< no more frames
  };
  virtual ~frame_source() = default;

  /// The next frame, if one is ready.
  virtual status next(audio_frame& out) = 0;
  /// Stops taking new input: next() then delivers what was already captured (a live source's last frame
  /// zero-padded), then end. A file ends at once.
  virtual void stop() noexcept = 0;
  /// Live sources run at the audio's own pace (stats lines at start and periodically; latency measured).
  virtual bool live() const noexcept = 0;
  /// Whether the input has begun (a live source's first period arrived): the clock of live runs starts then.
  virtual bool started() const noexcept { return true; }
  /// Why the input ended by itself ("end_of_input", "server_shutdown"), or nullptr when it ended because
  /// stop() was called.
  virtual const char* end_reason() const noexcept = 0;
  /// What went wrong when the input ended on an error (end reason "input_error"); empty otherwise.
  virtual std::string end_message() const { return {}; }
  /// Audio seconds taken in so far (captured, for a live source; read, for a file).
  virtual double audio_seconds() const noexcept = 0;
  /// Adds the source's counters to a stats line (docs/output.md, docs/jack.md).
  virtual void add_stats(nlohmann::json& stats) const = 0;
  /// Called once the last frame given by next() has been handed to every output (a live source takes its
  /// latency here).
  virtual void frame_done() noexcept {}
};

}  // namespace earshot
