// SPDX-License-Identifier: MIT
// Writing a rendering to disk: WAV (32-bit float) or FLAC (24-bit, clipped to [-1, 1]) by extension, via
// libsndfile. Failures are runtime_failure naming the path.
#include <sndfile.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>

#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"

namespace earshot::sim {

void write_audio(const std::string& path, const std::vector<float>& interleaved, int num_channels,
                 double sample_rate_hz) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return std::tolower(ch); });
  SF_INFO info{};
  if (ext == ".wav") {
    info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
  } else if (ext == ".flac") {
    info.format = SF_FORMAT_FLAC | SF_FORMAT_PCM_24;
  } else {
    throw runtime_failure(path + ": cannot write audio: unknown extension '" + ext + "'; expected .wav or .flac");
  }
  if (num_channels < 1 || interleaved.size() % static_cast<std::size_t>(num_channels) != 0)
    throw runtime_failure(path + ": cannot write audio: " + std::to_string(interleaved.size()) +
                          " samples do not fill whole frames of " + std::to_string(num_channels) + " channels");
  if (!(sample_rate_hz >= 1.0) || sample_rate_hz != std::round(sample_rate_hz))
    throw runtime_failure(path + ": cannot write audio: the sample rate must be a whole number of Hz, got " +
                          std::to_string(sample_rate_hz));
  info.channels = num_channels;
  info.samplerate = static_cast<int>(sample_rate_hz);
  if (!sf_format_check(&info))
    throw runtime_failure(path + ": cannot write audio: " + std::to_string(num_channels) + " channels at " +
                          std::to_string(info.samplerate) + " Hz are not possible in this format");
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  if (f == nullptr) throw runtime_failure(path + ": cannot write audio: " + sf_strerror(nullptr));
  sf_command(f, SFC_SET_CLIPPING, nullptr, SF_TRUE);
  const auto frames = static_cast<sf_count_t>(interleaved.size() / static_cast<std::size_t>(num_channels));
  const sf_count_t written = sf_writef_float(f, interleaved.data(), frames);
  const std::string why = written == frames ? std::string() : std::string(sf_strerror(f));
  if (sf_close(f) != 0 && why.empty()) throw runtime_failure(path + ": cannot write audio: closing failed");
  if (written != frames) throw runtime_failure(path + ": cannot write audio: " + why);
}

}  // namespace earshot::sim
