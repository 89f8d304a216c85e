// SPDX-License-Identifier: MIT
// libFuzzer target: the audio reader (capture/file_source.hpp) on arbitrary bytes written to a file, i.e. on
// whatever libsndfile makes of them (WAV, FLAC and every other format it knows). The settings follow the file's
// own channel count and rate, so that the input reaches the frame loop: every frame must be whole and finite,
// and the run must end (at the end of the data or with an input_error).
#include <sndfile.h>
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "earshot/capture/file_source.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/config/tree.hpp"
#include "earshot/core/error.hpp"

namespace {

const earshot::settings& base_settings() {
  static const earshot::settings s = earshot::settings_from_tree(
      earshot::config::parse_text("jack{ max_number_of_channel: 2 sample_rate: 48000 capture_buffer_size: 256 "
                                  "micro_1{ posx: 0.1 posy: 0 posz: 0 } micro_2{ posx: -0.1 posy: 0 posz: 0 } }\n"
                                  "refinement_count{ refinement_distance_count: 1 "
                                  "refinement_distance_1{ refinement_distance: 1 } }\n",
                                  "fuzz.conf"),
      "fuzz.conf");
  return s;
}

const std::string& temp_path() {
  static const std::string p = "/tmp/earshot-fuzz-audio-" + std::to_string(::getpid());
  return p;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = temp_path();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  SF_INFO info{};
  SNDFILE* probe = sf_open(path.c_str(), SFM_READ, &info);
  if (!probe) return 0;
  sf_close(probe);
  if (info.channels < 1 || info.channels > 16 || info.samplerate < 1000 || info.samplerate > 192000) return 0;
  earshot::settings s = base_settings();
  s.num_channels = info.channels;
  s.sample_rate_hz = info.samplerate;
  try {
    earshot::file_source source(path, s, false);
    earshot::audio_frame frame(s.num_channels, s.frame_samples);
    for (int k = 0; k < 100000; ++k) {
      if (source.next(frame) != earshot::frame_source::status::frame) break;
      for (float v : frame.samples)
        if (!std::isfinite(v)) std::abort();  // NaN/Inf must have been zeroed
    }
  } catch (const earshot::input_error&) {
  }
  return 0;
}
