// SPDX-License-Identifier: MIT
// Live capture from the JACK audio server (paper section 3.1; docs/architecture.md "Data flow and threads").
// - capture_path: what JACK's process callback does, without JACK types (so tests can drive it): copy the N
//   input buffers into a preallocated spsc_ring (stamped with their arrival time, microseconds) and copy them to
//   the N output ports: bit-exact, the same period, or band-passed (dsp/iir_bandpass.hpp) when the config's
//   jack_ports.passthrough is filtered. process() is noexcept, allocation-, lock- and syscall-free: real-time safe.
// - jack_source: a JACK client (default name "earshot") with ports in_1..in_N and out_1..out_N (renamed by the
//   config's jack_ports block), and track_1..track_K for the separated streams when asked (track_feed.hpp), opened with
//   JackNoStartServer. Checks the server's sample rate against the config (input_error, unless resampling is allowed),
//   optionally connects existing ports to its inputs, and counts xruns. When the server goes away, server_gone()
//   becomes true and the client is never closed afterwards.
// - jack_frame_source: the frames of a live run, on the processing thread (run/runner.hpp drives it). Not
//   real-time code.
// docs/jack.md describes the ports, the pass-through, the stats fields and the latency figure.
// Only src/capture/jack_*.cpp include <jack/jack.h>; this header does not. They are built twice: into the module
// libearshot_jack.so that the program loads for --jack, and into a static library for the tests.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "earshot/capture/frame_source.hpp"
#include "earshot/capture/spsc_ring.hpp"
#include "earshot/capture/track_feed.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/filter/iir_bandpass.hpp"

namespace earshot {

/// The body of the process callback, independent of JACK.
class capture_path {
 public:
  /// ring_frames is rounded up to a power of two. The pass-through filter (when s.passthrough_filtered) is
  /// designed for rate_hz, the rate the samples arrive at.
  /// With track_ports > 0, also the feed of the separated streams' ports (capture/track_feed.hpp), played in
  /// periods of period_frames.
  capture_path(const settings& s, double rate_hz, std::size_t ring_frames, int track_ports = 0,
               std::size_t period_frames = 0);

  /// in[c] and out[c] for c < num_channels, `frames` samples each (out[c] may be null: that port is skipped).
  /// `position` is the stream position of in[c][0] (from JACK's frame time, so that cycles the server skipped in
  /// an xrun show as a jump, counted as lost). Pushes the inputs into the ring stamped with time_us (dropped
  /// whole if the ring is full), then writes the outputs, and the track ports' buffers track_out[0..K) (when
  /// there is a track feed and track_out is not null). Real-time safe.
  void process(const float* const* in, float* const* out, std::size_t frames, std::int64_t position,
               std::int64_t time_us, float* const* track_out = nullptr) noexcept;

  void count_xrun() noexcept { xruns_.fetch_add(1, std::memory_order_relaxed); }
  std::uint64_t xruns() const noexcept { return xruns_.load(std::memory_order_relaxed); }
  std::uint64_t periods() const noexcept { return periods_.load(std::memory_order_relaxed); }
  /// Samples per channel that never reached the callback (jumps in position: cycles the server skipped).
  std::uint64_t lost_frames() const noexcept { return lost_.load(std::memory_order_relaxed); }
  spsc_ring& ring() noexcept { return ring_; }
  const spsc_ring& ring() const noexcept { return ring_; }
  int num_channels() const noexcept { return ring_.num_channels(); }
  bool filtered() const noexcept { return filter_ != nullptr; }
  /// The separated streams' feed, or null without track ports.
  track_feed* tracks() noexcept { return tracks_.get(); }

 private:
  spsc_ring ring_;
  std::unique_ptr<iir_bandpass> filter_;
  std::unique_ptr<track_feed> tracks_;
  std::atomic<std::uint64_t> xruns_{0}, periods_{0}, lost_{0};
  std::int64_t next_position_ = 0;  // callback thread only
};

struct jack_options {
  std::string client_name = "earshot";
  std::string server_name;  ///< empty: the default server
  /// Ports to connect to earshot's inputs, in order: "a:b,c:d" (exact names), or one extended regular expression
  /// matched against the server's output ports (jack_get_ports). Empty: connect nothing.
  std::string connect;
  bool resample = false;      ///< allow a server rate other than the config's (resampled by jack_frame_source)
  double ring_seconds = 1.0;  ///< ring capacity (rounded up to a power of two of samples: 65536 at 48 kHz)
  /// Output ports track_1 .. track_K for the separated streams (capture/track_feed.hpp); needs the config's rate.
  int track_ports = 0;
};

struct jack_connection {
  std::string from, to;
};

class jack_source {
 public:
  /// Opens the client, registers the ports, checks the rate, activates and connects. Throws runtime_failure when
  /// no server runs or the client cannot be made, input_error for a rate mismatch (without resample) or a
  /// --connect that names missing ports or matches none.
  jack_source(const settings& s, const jack_options& o);
  ~jack_source();
  jack_source(const jack_source&) = delete;
  jack_source& operator=(const jack_source&) = delete;

  capture_path& path() noexcept;
  double sample_rate_hz() const noexcept;  ///< the server's
  std::uint32_t period_frames() const noexcept;
  const std::string& client_name() const noexcept;  ///< as JACK named it (a taken name gets a suffix)
  const std::vector<jack_connection>& connections() const noexcept;
  /// The server shut down or was killed (jack_on_shutdown fired).
  bool server_gone() const noexcept;
  /// Whether the first period has arrived, and JACK's frame time (jack_last_frame_time) of its first sample, the
  /// capture position 0: another client can line its own stream up with earshot's with it.
  bool started() const noexcept;
  std::uint32_t start_frame_time() const noexcept;
  /// JACK's clock (jack_get_time), microseconds: the clock of the ring's stamps.
  std::int64_t now_us() const noexcept;
  /// Stops the callbacks (jack_deactivate), unless the server is gone. Idempotent.
  void stop() noexcept;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

/// The server's capture ports (output ports: physical and software), one name each. Throws runtime_failure when
/// no server runs.
std::vector<std::string> list_capture_ports(const std::string& server_name);

/// The live frame source (frame_source.hpp) over a jack_source: cuts frames of frame_samples every hop_samples
/// out of the ring on the grid of stream positions (JACK frame time; the period is not the hop; the framer of
/// capture/hop_framer.hpp), converting the rate (capture/resampler.hpp) when the server's is not the config's.
/// After dropped or lost samples it resumes at the next grid point and flags that frame as a gap. When stopped,
/// or when the server goes away, what the ring holds becomes frames and the samples no frame holds yet a last
/// zero-padded one. Its stats (docs/jack.md): captured = processed + dropped + buffered samples, lost samples,
/// xruns, latency p50/p99/max in ms (from a period's arrival in the callback to its frame handed to every
/// output), the server's rate and period, JACK's frame time of stream position 0.
class jack_frame_source final : public frame_source {
 public:
  /// Opens the client (throws like jack_source); `notice` gets messages for the user (client name, connections).
  jack_frame_source(const settings& s, const jack_options& jo, const std::function<void(const std::string&)>& notice);
  ~jack_frame_source() override;

  status next(audio_frame& out) override;
  void stop() noexcept override;
  bool live() const noexcept override { return true; }
  bool started() const noexcept override;
  const char* end_reason() const noexcept override;
  double audio_seconds() const noexcept override;
  void add_stats(nlohmann::json& stats) const override;
  void frame_done() noexcept override;
  /// The separated streams' feed of the track ports, or null without them.
  track_feed* tracks() noexcept;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

/// The JACK module's table (libearshot_jack.so, which the program loads only for `run --jack` and `ports`:
/// docs/architecture.md "Modules"). make_source throws as jack_frame_source's constructor and sets *tracks to its
/// tracks() (when tracks is not null).
struct jack_module {
  std::unique_ptr<frame_source> (*make_source)(const settings& s, const jack_options& jo,
                                               const std::function<void(const std::string&)>& notice,
                                               track_feed** tracks);
  std::vector<std::string> (*list_capture_ports)(const std::string& server_name);
};

}  // namespace earshot

extern "C" {
extern const earshot::jack_module earshot_jack_module;
}
