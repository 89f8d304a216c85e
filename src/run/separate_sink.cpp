// SPDX-License-Identifier: MIT
#include "earshot/run/separate_sink.hpp"

#include <sndfile.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "earshot/capture/resampler.hpp"
#include "earshot/core/error.hpp"

namespace earshot {

namespace {
separate_options with_band(separate_options o, double rate_hz) {
  o.max_freq_hz = std::min(o.max_freq_hz, 0.5 * rate_hz);
  return o;
}
}  // namespace

separate_sink::separate_sink(const settings& s, std::string dir, double rate_hz, const separate_options& o)
    : dir_(std::move(dir)),
      rate_hz_(rate_hz),
      fs_(s.sample_rate_hz),
      frame_samples_(s.frame_samples),
      sep_(s, with_band(o, rate_hz)) {
  if (!(rate_hz >= 8000.0 && rate_hz <= 192000.0))
    throw input_error(diagnostic{"", 0, 0, "--separate-rate", nlohmann::json(rate_hz).dump(),
                                 "expected a sample rate from 8000 to 192000 Hz"});
  if (dir_.empty()) return;  // the live ports only
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec || !std::filesystem::is_directory(dir_))
    throw runtime_failure("--separate: cannot create the folder " + dir_ + (ec ? ": " + ec.message() : ""));
}

void separate_sink::set_ports(track_feed* feed) {
  feed_ = feed;
  slot_ids_.assign(feed != nullptr ? static_cast<std::size_t>(feed->slots()) : 0, 0);
}

void separate_sink::annotate(frame_result& result, const pipeline& pipe) {
  const auto first = static_cast<std::int64_t>(std::llround(result.t_s * fs_ - 0.5 * frame_samples_));
  sep_.process(pipe.last_spectra(), result.tracks, first);
  if (feed_ != nullptr) route_to_ports(result);
  if (dir_.empty()) return;
  for (int s = 0; s < sep_.num_slots(); ++s) {
    const separated_stream& o = sep_.stream(s);
    if (o.id == 0 || o.count == 0) continue;
    auto it = std::find_if(streams_.begin(), streams_.end(), [&](const stream_data& d) { return d.id == o.id; });
    if (it == streams_.end()) {
      streams_.push_back({o.id, o.first_sample, {}});
      it = streams_.end() - 1;
    }
    const std::int64_t offset = std::max<std::int64_t>(0, o.first_sample - it->first_sample);
    const auto end = static_cast<std::size_t>(offset) + static_cast<std::size_t>(o.count);
    if (it->samples.size() < end) it->samples.resize(end, 0.0f);
    for (int i = 0; i < o.count; ++i)
      it->samples[static_cast<std::size_t>(offset) + static_cast<std::size_t>(i)] += o.samples[i];
  }
}

void separate_sink::route_to_ports(frame_result& result) noexcept {
  auto slot_of = [&](std::int64_t id) {
    for (std::size_t p = 0; p < slot_ids_.size(); ++p)
      if (slot_ids_[p] == id) return static_cast<int>(p);
    return -1;
  };
  std::array<std::int64_t, max_tracks> live{};  // ids whose stream goes on after this frame
  int num_live = 0;
  for (int s = 0; s < sep_.num_slots(); ++s) {
    const separated_stream& o = sep_.stream(s);
    if (o.id == 0) continue;
    int p = slot_of(o.id);
    if (p < 0 && !o.ended) {
      p = slot_of(0);
      if (p >= 0) slot_ids_[static_cast<std::size_t>(p)] = o.id;
    }
    if (p >= 0 && o.count > 0) feed_->append(p, o.samples, o.count);
    if (!o.ended && num_live < max_tracks) live[static_cast<std::size_t>(num_live++)] = o.id;
  }
  for (auto& id : slot_ids_)
    if (id != 0 && std::find(live.begin(), live.begin() + num_live, id) == live.begin() + num_live) id = 0;
  feed_->push_hop();
  for (int i = 0; i < result.tracks.count; ++i) {
    track& t = result.tracks.items[static_cast<std::size_t>(i)];
    t.slot = slot_of(t.id) + 1;
  }
}

void separate_sink::finish() {
  if (written_ || dir_.empty()) return;
  written_ = true;
  nlohmann::json list = nlohmann::json::array();
  std::sort(streams_.begin(), streams_.end(), [](const stream_data& a, const stream_data& b) { return a.id < b.id; });
  for (const auto& st : streams_) {
    std::vector<float> out;
    if (std::abs(rate_hz_ - fs_) < 1e-9) {
      out = st.samples;
    } else {
      resampler rs(1, rate_hz_ / fs_, resampler::quality::best);
      out.resize(static_cast<std::size_t>(std::ceil(st.samples.size() * rate_hz_ / fs_)) + 64);
      std::size_t used = 0, made = 0;
      while (true) {
        const auto res =
            rs.process(st.samples.data() + used, st.samples.size() - used, out.data() + made, out.size() - made, true);
        used += res.used;
        made += res.generated;
        if (res.generated == 0 || made == out.size()) break;
      }
      out.resize(made);
    }
    const std::string name = "track_" + std::to_string(st.id) + ".wav";
    const std::string path = (std::filesystem::path(dir_) / name).string();
    SF_INFO info{};
    info.samplerate = static_cast<int>(std::lround(rate_hz_));
    info.channels = 1;
    info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
    SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
    if (f == nullptr) throw runtime_failure("--separate: cannot create " + path + ": " + sf_strerror(nullptr));
    const auto n = static_cast<sf_count_t>(out.size());
    const sf_count_t w = sf_writef_float(f, out.data(), n);
    sf_close(f);
    if (w != n) throw runtime_failure("--separate: cannot write " + path);
    list.push_back({{"id", st.id},
                    {"file", name},
                    {"t0", static_cast<double>(st.first_sample) / fs_},
                    {"duration", static_cast<double>(out.size()) / rate_hz_}});
  }
  const std::string path = (std::filesystem::path(dir_) / "tracks.json").string();
  std::ofstream j(path);
  nlohmann::json doc;
  if (rate_hz_ == std::round(rate_hz_))
    doc["sample_rate"] = static_cast<long long>(rate_hz_);
  else
    doc["sample_rate"] = rate_hz_;
  doc["tracks"] = std::move(list);
  j << doc.dump(1) << "\n";
  if (!j) throw runtime_failure("--separate: cannot write " + path);
}

void separate_sink::add_stats(nlohmann::json& j, bool final) {
  if (!final) return;
  finish();
  if (!dir_.empty()) j["separate"] = {{"streams", streams_.size()}, {"dir", dir_}};
}

}  // namespace earshot
