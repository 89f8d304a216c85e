// SPDX-License-Identifier: MIT
// `earshot run ... --separate DIR [--separate-rate HZ]` (docs/contracts.md "Separated streams"): a separated
// voice per track (separate/separator.hpp), one mono 16-bit WAV per track id, DIR/track_<id>.wav, at rate_hz
// (default 16 kHz, libsamplerate), and DIR/tracks.json listing each file with its track id and start time t0
// (seconds from the input's start). A track id that comes back (re-identification) continues its file, with
// silence for the time it was gone, so that sample n of a file is always at t0 + n / rate_hz.
// The separation runs on the processing thread, allocation-free; the samples are kept in memory and the files
// are written after the last frame (the final stats line), off the per-frame path.
// Live (set_ports): the streams also go to JACK's ports earshot:track_1..K (capture/track_feed.hpp). A track gets
// the first free slot when its stream starts and keeps it while it lives (its last frame's tail included); the
// frame line's track object carries "slot" (1..K); a track with no free slot has none. With an empty dir, no files.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "earshot/capture/track_feed.hpp"
#include "earshot/run/sink.hpp"
#include "earshot/separate/separator.hpp"

namespace earshot {

class separate_sink final : public frame_sink {
 public:
  /// Checks the rate (8000..192000 Hz) and creates dir; throws input_error / runtime_failure.
  separate_sink(const settings& s, std::string dir, double rate_hz, const separate_options& o = {});
  /// The live ports' feed (it must outlive the sink's frames).
  void set_ports(track_feed* feed);
  void annotate(frame_result& result, const pipeline& pipe) override;
  void frame(const frame_record&) override {}
  void add_stats(nlohmann::json& j, bool final) override;
  /// Writes the files now (also done by the final stats line); idempotent.
  void finish();

 private:
  void route_to_ports(frame_result& result) noexcept;
  struct stream_data {
    std::int64_t id = 0;
    std::int64_t first_sample = 0;
    std::vector<float> samples;  // at the input's rate
  };
  std::string dir_;
  double rate_hz_, fs_;
  int frame_samples_;
  separator sep_;
  std::vector<stream_data> streams_;
  track_feed* feed_ = nullptr;
  std::vector<std::int64_t> slot_ids_;  // track id per port slot (0: free)
  bool written_ = false;
};

}  // namespace earshot
