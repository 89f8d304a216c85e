// SPDX-License-Identifier: MIT
// `earshot fuse --mqtt URL --arrays a,b[,c] [--output FILE|-]` (docs/fuse.md): subscribes to each array's frame,
// end and retained config topics, aligns the frames by stamp, fuses the tracks (src/fuse) and writes and
// publishes one fused line per step. And `earshot simulate` of a scene with several arrays.
#include "fuse.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>

#include "earshot/config/settings.hpp"
#include "earshot/core/error.hpp"
#include "earshot/core/rounding.hpp"
#include "earshot/fuse/aligner.hpp"
#include "earshot/fuse/fuser.hpp"
#include "earshot/fuse/lines.hpp"
#ifdef EARSHOT_HAVE_MQTT
#include "earshot/run/mqtt_subscriber.hpp"
#endif

namespace earshot::cli {

namespace {

namespace fs = std::filesystem;

/// PATH with SUFFIX before its extension: out/scene.wav, _left -> out/scene_left.wav.
std::string with_suffix(const std::string& path, const std::string& suffix, const std::string& extension = "") {
  const fs::path p(path);
  return (p.parent_path() / (p.stem().string() + suffix + (extension.empty() ? p.extension().string() : extension)))
      .string();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  if (!f) throw runtime_failure("cannot create " + path);
  f << text;
  if (!f) throw runtime_failure("cannot write " + path);
}

/// The last `capacity` samples of a measure, for its percentiles.
class samples {
 public:
  void add(double v) {
    if (v_.size() >= capacity) v_.pop_front();
    v_.push_back(v);
  }
  std::optional<double> quantile(double q) const {
    if (v_.empty()) return std::nullopt;
    std::vector<double> s(v_.begin(), v_.end());
    const auto k = static_cast<std::size_t>(std::floor(q * static_cast<double>(s.size() - 1) + 0.5));
    std::nth_element(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(k), s.end());
    return s[k];
  }
  nlohmann::json json(double q, double scale) const {
    const auto v = quantile(q);
    return v ? nlohmann::json(round_to(*v * scale, 1e-3)) : nlohmann::json(nullptr);
  }

 private:
  static constexpr std::size_t capacity = 6000;
  std::deque<double> v_;
};

bool is_array_name(const std::string& v) {
  return !v.empty() && std::all_of(v.begin(), v.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  });
}

std::vector<std::string> array_names(const std::string& list) {
  std::vector<std::string> names;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = list.find(',', start);
    names.push_back(list.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  std::set<std::string> seen;
  for (const auto& n : names) {
    if (!is_array_name(n))
      throw input_error(diagnostic{"", 0, 0, "--arrays", list,
                                   "'" + n +
                                       "' is not an array name; expected a comma list of array.name values "
                                       "(letters, digits, _ and -), e.g. left,right"});
    if (!seen.insert(n).second)
      throw input_error(diagnostic{"", 0, 0, "--arrays", list, "'" + n + "' is given twice; expected each array once"});
  }
  return names;
}

}  // namespace

double fit_full_scale(std::vector<float>& interleaved) {
  // Samples are in physical units (a 0 dB source is unit RMS at 1 m); integer formats such as FLAC clip at +-1.
  // Rather than write clipped audio, scale the whole rendering by one gain (invisible to PHAT) and record it.
  float peak = 0.0f;
  for (float v : interleaved) peak = std::max(peak, std::abs(v));
  if (peak <= 0.99f) return 1.0;
  const double gain = 0.9 / peak;
  for (float& v : interleaved) v = static_cast<float>(v * gain);
  std::cerr << "earshot simulate: peak " << peak << " would clip; scaled every channel by " << gain
            << " (recorded as output_gain in the truth)\n";
  return gain;
}

int command_simulate_arrays(const std::string& config, const sim::scene& sc, const std::string& output,
                            const std::string& truth) {
  const settings base = load_settings(config);
  std::vector<settings> per_array;
  for (const auto& a : sc.arrays) {
    settings s = a.config.empty() ? base : load_settings(a.config);
    s.array_name = a.name;
    s.has_pose = true;
    s.pose_position_m = a.position_m;
    s.pose_yaw_deg = a.yaw_deg;
    s.pose_pitch_deg = a.pitch_deg;
    s.pose_roll_deg = a.roll_deg;
    s.array_pose = a.world();
    per_array.push_back(std::move(s));
  }
  std::vector<sim::array_rendering> r = sim::render_arrays(sc, per_array);
  for (std::size_t k = 0; k < r.size(); ++k) {
    auto& audio = r[k].audio;
    audio.truth["output_gain"] = fit_full_scale(audio.interleaved);
    const std::string suffix = "_" + r[k].array.name;
    const std::string wav = with_suffix(output, suffix), conf = with_suffix(output, suffix, ".conf"),
                      own_truth = with_suffix(truth, suffix);
    sim::write_audio(wav, audio.interleaved, audio.num_channels, audio.sample_rate_hz);
    write_text(own_truth, audio.truth.dump(1) + "\n");
    write_text(conf, "# earshot simulate: array " + r[k].array.name + " of " + sc.source_file +
                         " (its pose in the world)\n" + to_config_text(per_array[k]));
    std::cerr << "earshot simulate: array " << r[k].array.name << ": " << wav << " " << conf << " " << own_truth
              << "\n";
  }
  write_text(truth, sim::world_truth(sc, r).dump(1) + "\n");
  std::cerr << "earshot simulate: world truth " << truth << "\n";
  return 0;
}

int command_fuse(const fuse_args& a, const std::atomic<bool>& stop) {
  const std::vector<std::string> names = array_names(a.arrays);
#ifndef EARSHOT_HAVE_MQTT
  (void)stop;
  throw input_error(diagnostic{"", 0, 0, "--mqtt", a.mqtt,
                               "this build has no MQTT support (install libmosquitto-dev, or run scripts/setup.sh, "
                               "and rebuild)"});
#else
  const mqtt_url url = parse_mqtt_url(a.mqtt);
  if (!(a.tolerance_s > 0.0) || !(a.max_wait_s > 0.0) || !(a.direction_sigma_deg > 0.0))
    throw input_error(
        diagnostic{"", 0, 0, "--tolerance-s/--max-wait-s/--direction-sigma-deg", "", "expected values > 0"});
  using clock = std::chrono::steady_clock;
  const auto t_start = clock::now();
  auto now_s = [&] { return std::chrono::duration<double>(clock::now() - t_start).count(); };

  struct message {
    std::string topic, payload;
    double arrival_s;
  };
  std::mutex mutex;
  std::condition_variable arrived;
  std::deque<message> inbox;
  std::vector<std::pair<std::string, int> > topics;
  for (const auto& n : names) {
    topics.push_back({"earshot/" + n + "/frame", 0});
    topics.push_back({"earshot/" + n + "/end", 1});
    topics.push_back({"earshot/" + n + "/config", 1});
  }
  mqtt_subscriber client(
      url, "fuse", topics,
      [&](const std::string& topic, std::string payload) {
        const double t = now_s();
        std::lock_guard lock(mutex);
        inbox.push_back({topic, std::move(payload), t});
        arrived.notify_one();
      },
      a.cafile);

  std::ofstream file;
  std::ostream* out = &std::cout;
  if (a.output != "-") {
    file.open(a.output);
    if (!file) throw runtime_failure("cannot create the output file " + a.output);
    out = &file;
  }
  auto emit = [&](const nlohmann::json& j, const std::string& topic, int qos) {
    const std::string line = j.dump();
    *out << line << '\n';
    out->flush();
    if (!*out) throw runtime_failure("cannot write the output " + a.output);
    client.publish(topic, line, qos, false);
  };

  fuse::aligner_options ao;
  ao.tolerance_s = a.tolerance_s;
  ao.max_wait_s = a.max_wait_s;
  fuse::aligner align(names, ao);
  fuse::fuser_options fo;
  fo.direction_sigma_deg = a.direction_sigma_deg;
  fuse::fuser fusion(fo);

  struct array_state {
    std::optional<fuse::array_pose> pose;
    std::uint64_t bad_lines = 0, without_config = 0;
    bool warned_bad = false, warned_config = false;
    samples stamp_offset, arrival_lag;
  };
  std::vector<array_state> state(names.size());
  samples latency;
  std::uint64_t fused_frames = 0, max_sources = 0;
  auto index_of = [&](const std::string& topic, std::string& kind) -> std::ptrdiff_t {
    for (std::size_t i = 0; i < names.size(); ++i) {
      const std::string prefix = "earshot/" + names[i] + "/";
      if (topic.rfind(prefix, 0) == 0) {
        kind = topic.substr(prefix.size());
        return static_cast<std::ptrdiff_t>(i);
      }
    }
    return -1;
  };
  auto stats = [&](bool final) {
    nlohmann::json arrays = nlohmann::json::object();
    for (std::size_t i = 0; i < names.size(); ++i) {
      const auto& c = align.counts()[i];
      const auto& s = state[i];
      arrays[names[i]] = {{"frames", c.frames},
                          {"used_frames", c.used},
                          {"late_frames", c.late},
                          {"overflow_frames", c.overflow},
                          {"missing_steps", c.missing},
                          {"bad_lines", s.bad_lines},
                          {"frames_without_config", s.without_config},
                          {"has_pose", s.pose ? nlohmann::json(s.pose->has_pose) : nlohmann::json(nullptr)},
                          {"live", c.live},
                          {"ended", c.ended},
                          {"stamp_offset_ms_p50", s.stamp_offset.json(0.5, 1e3)},
                          {"arrival_lag_ms_p50", s.arrival_lag.json(0.5, 1e3)},
                          {"arrival_lag_ms_p99", s.arrival_lag.json(0.99, 1e3)}};
    }
    nlohmann::json j = {{"type", "stats"},
                        {"final", final},
                        {"fused_frames", fused_frames},
                        {"max_sources", max_sources},
                        {"latency_ms_p50", latency.json(0.5, 1e3)},
                        {"latency_ms_p99", latency.json(0.99, 1e3)},
                        {"wall_seconds", round_to(now_s(), 1e-3)},
                        {"mqtt_connected", client.connected()},
                        {"mqtt_reconnections", client.reconnections()},
                        {"arrays", std::move(arrays)}};
    emit(j, "earshot/fused/stats", 1);
  };

  double next_stats_s = 1.0;
  while (!stop.load()) {
    std::deque<message> batch;
    {
      std::unique_lock lock(mutex);
      arrived.wait_for(lock, std::chrono::milliseconds(20), [&] { return !inbox.empty(); });
      batch.swap(inbox);
    }
    for (auto& m : batch) {
      std::string kind;
      const std::ptrdiff_t i = index_of(m.topic, kind);
      if (i < 0) continue;
      auto& s = state[static_cast<std::size_t>(i)];
      const std::string& name = names[static_cast<std::size_t>(i)];
      if (kind == "config") {
        try {
          s.pose = fuse::pose_from_config_text(m.payload, m.topic);
          if (!s.pose->has_pose)
            std::fprintf(stderr,
                         "earshot fuse: array %s has no array.pose in its config: its world frame is taken to be its "
                         "array frame\n",
                         name.c_str());
        } catch (const input_error& e) {
          std::fprintf(stderr, "earshot fuse: the config of array %s at %s is not valid (%s); its frames are ignored\n",
                       name.c_str(), m.topic.c_str(), e.problems().empty() ? "" : e.problems()[0].to_string().c_str());
          s.pose.reset();
        }
      } else if (kind == "end") {
        align.end(static_cast<std::size_t>(i));
      } else if (kind == "frame") {
        if (!s.pose) {
          ++s.without_config;
          if (!s.warned_config)
            std::fprintf(stderr,
                         "earshot fuse: frames of array %s but no config at earshot/%s/config yet (earshot run "
                         "--mqtt publishes it, retained); they are ignored until it comes\n",
                         name.c_str(), name.c_str());
          s.warned_config = true;
          continue;
        }
        const nlohmann::json j = nlohmann::json::parse(m.payload, nullptr, false);
        std::string why;
        const auto obs = j.is_discarded() ? std::nullopt : fuse::observations_from_frame(j, *s.pose, why);
        if (!obs) {
          ++s.bad_lines;
          if (!s.warned_bad)
            std::fprintf(stderr,
                         "earshot fuse: %s: a message that is not a frame line (%s); such messages are counted "
                         "as bad_lines\n",
                         m.topic.c_str(), j.is_discarded() ? "not JSON" : why.c_str());
          s.warned_bad = true;
          continue;
        }
        align.push(static_cast<std::size_t>(i), *obs, m.arrival_s);
      }
    }
    for (const auto& st : align.poll(now_s())) {
      const auto sources = fusion.step(st.t_s, st.frames, std::max(1, st.num_live));
      emit(fuse::fused_json(st, sources), "earshot/fused/frame", 0);
      ++fused_frames;
      max_sources = std::max<std::uint64_t>(max_sources, sources.size());
      latency.add(now_s() - st.last_arrival_s);
      for (std::size_t k = 0; k < st.frames.size(); ++k)
        for (std::size_t i = 0; i < names.size(); ++i)
          if (names[i] == st.frames[k].array) {
            state[i].stamp_offset.add(st.frames[k].t_s - st.t_s);
            state[i].arrival_lag.add(st.arrival_s[k] - st.first_arrival_s);
          }
    }
    if (now_s() >= next_stats_s) {
      stats(false);
      next_stats_s += 1.0;
    }
    if (a.until_end && align.finished()) break;
  }
  stats(true);
  emit({{"type", "end"}, {"reason", stop.load() ? "interrupted" : "end_of_input"}, {"fused_frames", fused_frames}},
       "earshot/fused/end", 1);
  client.flush(2.0);
  return 0;
#endif
}

}  // namespace earshot::cli
