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
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>

#include "earshot/config/settings.hpp"
#include "earshot/core/error.hpp"
#include "earshot/core/rounding.hpp"
#include "earshot/fuse/aligner.hpp"
#include "earshot/fuse/fuser.hpp"
#include "earshot/fuse/lines.hpp"
#ifdef EARSHOT_HAVE_MQTT
#include "earshot/run/mqtt_subscriber.hpp"
#include "modules.hpp"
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

namespace {

/// What both ways of feeding `earshot fuse` share: each array's pose and counts, the aligner, the fuser, the fused,
/// stats and end lines (written to --output and handed to `publish`, which the replay leaves empty).
class fusion_session {
 public:
  using publisher = std::function<void(const std::string& topic, const std::string& line, int qos)>;

  fusion_session(const fuse_args& a, std::vector<std::string> names, publisher publish)
      : a_(a),
        names_(std::move(names)),
        publish_(std::move(publish)),
        align_(names_, aligner_opts(a)),
        fusion_(fuser_opts(a)),
        state_(names_.size()) {
    if (a.output != "-") {
      file_.open(a.output);
      if (!file_) throw runtime_failure("cannot create the output file " + a.output);
      out_ = &file_;
    }
  }

  const std::vector<std::string>& names() const noexcept { return names_; }

  /// The array's effective config text (its pose); a text that is not a config makes its frames ignored.
  void config(std::size_t i, const std::string& text, const std::string& where) {
    auto& s = state_[i];
    try {
      s.pose = fuse::pose_from_config_text(text, where);
      if (!s.pose->has_pose)
        std::fprintf(stderr,
                     "earshot fuse: array %s has no array.pose in its config: its world frame is taken to be its "
                     "array frame\n",
                     names_[i].c_str());
    } catch (const input_error& e) {
      std::fprintf(stderr, "earshot fuse: the config of array %s at %s is not valid (%s); its frames are ignored\n",
                   names_[i].c_str(), where.c_str(), e.problems().empty() ? "" : e.problems()[0].to_string().c_str());
      s.pose.reset();
    }
  }

  /// One frame line of array i from `where` (a topic or file:line), arrived at `arrival_s`.
  void frame(std::size_t i, const std::string& payload, const std::string& where, double arrival_s) {
    auto& s = state_[i];
    const std::string& name = names_[i];
    if (!s.pose) {
      ++s.without_config;
      if (!s.warned_config)
        std::fprintf(stderr,
                     "earshot fuse: frames of array %s but no config at earshot/%s/config yet (earshot run "
                     "--mqtt publishes it, retained); they are ignored until it comes\n",
                     name.c_str(), name.c_str());
      s.warned_config = true;
      return;
    }
    const nlohmann::json j = nlohmann::json::parse(payload, nullptr, false);
    std::string why;
    const auto obs = j.is_discarded() ? std::nullopt : fuse::observations_from_frame(j, *s.pose, why);
    if (!obs) {
      ++s.bad_lines;
      if (!s.warned_bad)
        std::fprintf(stderr,
                     "earshot fuse: %s: a message that is not a frame line (%s); such messages are counted "
                     "as bad_lines\n",
                     where.c_str(), j.is_discarded() ? "not JSON" : why.c_str());
      s.warned_bad = true;
      return;
    }
    align_.push(i, *obs, arrival_s);
  }

  void end(std::size_t i) { align_.end(i); }
  bool finished() const noexcept { return align_.finished(); }

  /// Fuses and writes every step that can be made at `now_s`; `clock`, when given, tells the time each fused
  /// line was written (for the latency; the replay has none).
  void poll(double now_s, const std::function<double()>& clock) {
    for (const auto& st : align_.poll(now_s)) {
      const auto sources = fusion_.step(st.t_s, st.frames, std::max(1, st.num_live));
      emit(fuse::fused_json(st, sources), "earshot/fused/frame", 0);
      ++fused_frames_;
      max_sources_ = std::max<std::uint64_t>(max_sources_, sources.size());
      if (clock) latency_.add(clock() - st.last_arrival_s);
      for (std::size_t k = 0; k < st.frames.size(); ++k)
        for (std::size_t i = 0; i < names_.size(); ++i)
          if (names_[i] == st.frames[k].array) {
            state_[i].stamp_offset.add(st.frames[k].t_s - st.t_s);
            state_[i].arrival_lag.add(st.arrival_s[k] - st.first_arrival_s);
          }
    }
  }

  /// A stats line; `extra` adds the driver's own fields (wall time, the broker's state).
  void stats(bool final, const nlohmann::json& extra) {
    nlohmann::json arrays = nlohmann::json::object();
    for (std::size_t i = 0; i < names_.size(); ++i) {
      const auto& c = align_.counts()[i];
      const auto& s = state_[i];
      arrays[names_[i]] = {{"frames", c.frames},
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
                        {"fused_frames", fused_frames_},
                        {"max_sources", max_sources_},
                        {"latency_ms_p50", latency_.json(0.5, 1e3)},
                        {"latency_ms_p99", latency_.json(0.99, 1e3)}};
    for (const auto& [k, v] : extra.items()) j[k] = v;
    j["arrays"] = std::move(arrays);
    emit(j, "earshot/fused/stats", 1);
  }

  void finish(bool interrupted, const nlohmann::json& extra) {
    stats(true, extra);
    emit({{"type", "end"}, {"reason", interrupted ? "interrupted" : "end_of_input"}, {"fused_frames", fused_frames_}},
         "earshot/fused/end", 1);
  }

 private:
  static fuse::aligner_options aligner_opts(const fuse_args& a) {
    fuse::aligner_options ao;
    ao.tolerance_s = a.tolerance_s;
    ao.max_wait_s = a.max_wait_s;
    return ao;
  }
  static fuse::fuser_options fuser_opts(const fuse_args& a) {
    fuse::fuser_options fo;
    fo.direction_sigma_deg = a.direction_sigma_deg;
    return fo;
  }
  void emit(const nlohmann::json& j, const std::string& topic, int qos) {
    const std::string line = j.dump();
    *out_ << line << '\n';
    out_->flush();
    if (!*out_) throw runtime_failure("cannot write the output " + a_.output);
    if (publish_) publish_(topic, line, qos);
  }

  struct array_state {
    std::optional<fuse::array_pose> pose;
    std::uint64_t bad_lines = 0, without_config = 0;
    bool warned_bad = false, warned_config = false;
    samples stamp_offset, arrival_lag;
  };
  const fuse_args& a_;
  std::vector<std::string> names_;
  publisher publish_;
  fuse::aligner align_;
  fuse::fuser fusion_;
  std::vector<array_state> state_;
  std::ofstream file_;
  std::ostream* out_ = &std::cout;
  samples latency_;
  std::uint64_t fused_frames_ = 0, max_sources_ = 0;
};

void check_fuse_options(const fuse_args& a) {
  if (!(a.tolerance_s > 0.0) || !(a.max_wait_s > 0.0) || !(a.direction_sigma_deg > 0.0))
    throw input_error(
        diagnostic{"", 0, 0, "--tolerance-s/--max-wait-s/--direction-sigma-deg", "", "expected values > 0"});
}

std::string read_whole(const std::string& path, const std::string& field) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw input_error(diagnostic{path, 0, 0, field, path, "cannot open the file; expected a readable file"});
  std::ostringstream text;
  text << f.rdbuf();
  return text.str();
}

/// `--replay CONFIG FRAMES` (repeated): each array's effective config (its name and pose) and its recorded frame
/// lines (an `earshot run` output), fused as if they had come through the broker in stamp order: a frame arrives
/// at its own stamp, so the steps are those of a live run whose arrays share a clock, and nothing is late.
int command_fuse_replay(const fuse_args& a, const std::atomic<bool>& stop) {
  struct recorded {
    double t_s;
    std::size_t array;
    std::string line, where;
  };
  std::vector<std::string> names, configs;
  std::vector<recorded> frames;
  for (const auto& [config, file] : a.replay) {
    const std::string text = read_whole(config, "--replay");
    const fuse::array_pose pose = fuse::pose_from_config_text(text, config);
    if (std::find(names.begin(), names.end(), pose.name) != names.end())
      throw input_error(diagnostic{config, 0, 0, "array.name", pose.name,
                                   "another --replay config has this array name; expected one config per array"});
    names.push_back(pose.name);
    configs.push_back(text);
    std::ifstream f(file);
    if (!f) throw input_error(diagnostic{file, 0, 0, "--replay", file, "cannot open the file; expected JSON Lines"});
    std::string line;
    for (int n = 1; std::getline(f, line); ++n) {
      if (line.find("\"type\":\"frame\"") == std::string::npos) continue;
      const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
      if (j.is_discarded() || !j.contains("t") || !j["t"].is_number() || !std::isfinite(j["t"].get<double>()))
        throw input_error(
            diagnostic{file, n, 0, "t", "", "a frame line without a number t; expected earshot run's frame lines"});
      frames.push_back({j["t"].get<double>(), names.size() - 1, std::move(line), file + ":" + std::to_string(n)});
    }
  }
  if (!a.arrays.empty() && array_names(a.arrays) != names)
    throw input_error(diagnostic{"", 0, 0, "--arrays", a.arrays,
                                 "the --replay configs name other arrays; expected their array.name values in order, "
                                 "or no --arrays"});
  std::stable_sort(frames.begin(), frames.end(), [](const recorded& x, const recorded& y) { return x.t_s < y.t_s; });
  fusion_session session(a, names, nullptr);
  for (std::size_t i = 0; i < names.size(); ++i) session.config(i, configs[i], a.replay[i].first);
  for (const auto& r : frames) {
    if (stop.load()) break;
    session.frame(r.array, r.line, r.where, r.t_s);
    session.poll(r.t_s, {});
  }
  for (std::size_t i = 0; i < names.size(); ++i) session.end(i);
  session.poll(std::numeric_limits<double>::infinity(), {});
  session.finish(stop.load(), {{"replay", true}});
  return 0;
}

}  // namespace

int command_fuse(const fuse_args& a, const std::atomic<bool>& stop) {
  check_fuse_options(a);
  if (!a.replay.empty()) {
    if (!a.mqtt.empty())
      throw input_error(diagnostic{"", 0, 0, "--mqtt", a.mqtt,
                                   "--replay fuses recorded frames from files; expected either --mqtt or --replay"});
    return command_fuse_replay(a, stop);
  }
  if (a.mqtt.empty() || a.arrays.empty())
    throw input_error(diagnostic{"", 0, 0, a.mqtt.empty() ? "--mqtt" : "--arrays", "",
                                 "expected --mqtt URL --arrays a,b (or --replay CONFIG FRAMES per array)"});
  const std::vector<std::string> names = array_names(a.arrays);
#ifndef EARSHOT_HAVE_MQTT
  (void)stop;
  throw input_error(diagnostic{"", 0, 0, "--mqtt", a.mqtt,
                               "this build has no MQTT support (install libmosquitto-dev, or run scripts/setup.sh, "
                               "and rebuild)"});
#else
  const auto& mqtt = load_module<mqtt_module>("mqtt", diagnostic{"", 0, 0, "--mqtt", a.mqtt, ""});
  const mqtt_url url = mqtt.parse_url(a.mqtt);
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
  const std::unique_ptr<message_client> client = mqtt.make_subscriber(
      url, "fuse", topics,
      [&](const std::string& topic, std::string payload) {
        const double t = now_s();
        std::lock_guard lock(mutex);
        inbox.push_back({topic, std::move(payload), t});
        arrived.notify_one();
      },
      a.cafile);
  fusion_session session(a, names, [&](const std::string& topic, const std::string& line, int qos) {
    client->publish(topic, line, qos, false);
  });
  auto extra = [&] {
    return nlohmann::json{{"wall_seconds", round_to(now_s(), 1e-3)},
                          {"mqtt_connected", client->connected()},
                          {"mqtt_reconnections", client->reconnections()}};
  };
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
      const auto k = static_cast<std::size_t>(i);
      if (kind == "config")
        session.config(k, m.payload, m.topic);
      else if (kind == "end")
        session.end(k);
      else if (kind == "frame")
        session.frame(k, m.payload, m.topic, m.arrival_s);
    }
    session.poll(now_s(), now_s);
    if (now_s() >= next_stats_s) {
      session.stats(false, extra());
      next_stats_s += 1.0;
    }
    if (a.until_end && session.finished()) break;
  }
  session.finish(stop.load(), extra());
  client->flush(2.0);
  return 0;
#endif
}

}  // namespace earshot::cli
