// SPDX-License-Identifier: MIT
#include "commands.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <optional>
#include <sstream>

#include "earshot/capture/file_source.hpp"
#include "earshot/config/settings.hpp"
#include "earshot/core/diagnostics.hpp"
#include "earshot/core/error.hpp"
#include "earshot/default_config.hpp"
#include "earshot/eval/eval.hpp"
#include "earshot/eval/fused.hpp"
#include "earshot/eval/suite.hpp"
#include "earshot/io/run_reader.hpp"
#include "earshot/run/json_lines_sink.hpp"
#ifdef EARSHOT_HAVE_ROS
#include "earshot/run/ros_sink.hpp"
#endif
#ifdef EARSHOT_HAVE_MQTT
#include "earshot/run/mqtt_subscriber.hpp"
#endif
#include "earshot/run/runner.hpp"
#include "earshot/run/separate_sink.hpp"
#include "earshot/run/server_sink.hpp"
#include "earshot/sim/scene.hpp"
#include "fuse.hpp"
#include "jack_commands.hpp"
#include "modules.hpp"
#include "serve.hpp"
#include "terminal.hpp"

namespace earshot::cli {

namespace {

// A truth file: FILE:LINE:COL for a syntax error, the file named for a number out of range (io/run_reader.hpp).
nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in || std::filesystem::is_directory(path))
    throw input_error(diagnostic{path, 0, 0, "", "", "cannot open the file (missing or unreadable)"});
  const std::string text{std::istreambuf_iterator<char>(in), {}};
  io::problem_list problems(path);
  std::optional<nlohmann::json> j =
      io::parse_json(text, 0, "expected the truth JSON written by earshot simulate", problems);
  problems.throw_if_any();
  return std::move(*j);
}

}  // namespace

std::unique_ptr<frame_sink> ros_output(const run_args& a, const settings& s) {
  if (!a.ros) return nullptr;
#ifdef EARSHOT_HAVE_ROS
  const std::string ns = a.ros_namespace.empty() ? "/earshot/" + s.array_name : a.ros_namespace;
  const auto& ros = load_module<ros_module>("ros", diagnostic{"--ros", 0, 0, "", "", ""});
  return ros.make_sink(ros_sink_options{ns, a.ros_frame_id, a.sector_maps});
#else
  (void)s;
  throw input_error(diagnostic{"--ros", 0, 0, "", "",
                               "this build has no ROS support (install libroscpp-dev libstd-msgs-dev "
                               "libgeometry-msgs-dev libsensor-msgs-dev, or run scripts/setup.sh, and rebuild)"});
#endif
}

std::unique_ptr<frame_sink> make_mqtt_sink(const run_args& a, const settings& s) {
  if (a.mqtt.empty()) return nullptr;
#ifdef EARSHOT_HAVE_MQTT
  mqtt_options o;
  o.prefix = a.mqtt_prefix;
  o.cafile = a.mqtt_cafile;
  const auto& mqtt = load_module<mqtt_module>("mqtt", diagnostic{"", 0, 0, "--mqtt", a.mqtt, ""});
  return mqtt.make_sink(mqtt.parse_url(a.mqtt), s, o);
#else
  (void)s;
  throw input_error(diagnostic{"", 0, 0, "--mqtt", a.mqtt,
                               "this build has no MQTT support (install libmosquitto-dev, or run scripts/setup.sh, "
                               "and rebuild)"});
#endif
}

std::unique_ptr<frame_sink> make_separate_sink(const run_args& a, const settings& s, bool live_ports) {
  if (a.separate_dir.empty() && !live_ports) return nullptr;
  separate_options so;
  so.method = a.separate_method == "ds" ? separate_method::ds : separate_method::mvdr;
  so.post_filter = !a.separate_no_postfilter;
  return std::make_unique<separate_sink>(s, a.separate_dir, a.separate_rate, so);
}

int command_run(const run_args& a, const std::atomic<bool>& stop) {
  const settings s = load_settings(a.config);
  if (a.print_config) {
    std::cout << to_config_text(s);
    return 0;
  }
  if (a.jack) return command_run_jack(a, s, stop);    // live: the same runner and sinks, a JACK source
  file_source source(a.input, s, a.resample, &stop);  // the input is checked before the output is touched
  runner r(s);
  run_options opt;
  opt.sector_maps = a.sector_maps;
  opt.realtime = a.realtime;
  opt.stop = &stop;
  const std::unique_ptr<frame_sink> mqtt = make_mqtt_sink(a, s);
  json_lines_sink out(a.output);
  r.add_sink(out);
  const std::unique_ptr<frame_sink> ros = ros_output(a, s);  // --ros
  if (ros) r.add_sink(*ros);
  if (mqtt) r.add_sink(*mqtt);
  const std::unique_ptr<frame_sink> separate = make_separate_sink(a, s);  // --separate DIR
  if (separate) r.add_sink(*separate);
  std::unique_ptr<net_server> server;  // --serve PORT
  std::unique_ptr<server_sink> serve;
  if (a.serve_port > 0) {
    server = start_server(r.pipe(), a.bind, a.serve_port);
    serve = std::make_unique<server_sink>(*server);
    r.add_sink(*serve);
  }
  const double hop_s = s.hop_samples / s.sample_rate_hz;
  progress_sink progress(static_cast<std::int64_t>(source.duration_s() / hop_s) + 1);
  if (!a.no_progress && isatty(STDERR_FILENO)) r.add_sink(progress);
  const run_summary sum = r.run(source, opt);
  if (sum.end_reason == "input_error") {  // the output holds every frame before it, then stats and end
    std::cerr << "earshot: failure: " << printable(a.input) << ": " << printable(sum.end_message) << "\n";
    return 1;
  }
  return 0;
}

int command_simulate(const simulate_args& a) {
  const settings s = load_settings(a.config);
  const sim::scene sc = sim::load_scene(a.scene);
  if (!sc.arrays.empty() && !a.images.empty())
    throw input_error(diagnostic{a.scene, 0, 0, "--images", a.images,
                                 "expected a scene without array_N{} blocks (--images renders one array)"});
  if (!sc.arrays.empty()) return command_simulate_arrays(a.config, sc, a.output, a.truth);
  sim::rendering r = sim::render(sc, s, !a.images.empty());
  const double gain = fit_full_scale(r.interleaved);
  r.truth["output_gain"] = gain;
  sim::write_audio(a.output, r.interleaved, r.num_channels, r.sample_rate_hz);
  if (!a.images.empty()) {  // the same gain as the mix, so that the images add up to it (less the noises)
    std::filesystem::create_directories(a.images);
    for (auto& [id, image] : r.images) {
      for (float& v : image) v = static_cast<float>(v * gain);
      sim::write_audio((std::filesystem::path(a.images) / ("image_" + std::to_string(id) + ".wav")).string(), image,
                       r.num_channels, r.sample_rate_hz);
    }
  }
  std::ofstream t(a.truth);
  if (!t) throw runtime_failure("cannot create the truth file " + a.truth);
  t << r.truth.dump(1) << "\n";
  if (!t) throw runtime_failure("cannot write the truth file " + a.truth);
  return 0;
}

int command_eval(const eval_args& a) {
  if (!a.suite.empty()) {
    eval::suite_options so;
    so.scenes = a.scenes;
    so.work_dir = a.work_dir;
    const bool tty = isatty(STDERR_FILENO);
    so.on_start = [tty](const std::string& scene, const std::string& array, int index, int total) {
      if (tty) std::fprintf(stderr, "\r\x1b[K[%d/%d] %s x %s", index, total, scene.c_str(), array.c_str());
    };
    const auto rows = eval::run_suite(a.suite, a.configs, so);
    if (tty) std::fprintf(stderr, "\r\x1b[K");
    if (a.json)
      std::cout << eval::suite_json(rows).dump(1) << "\n";
    else
      std::cout << eval::suite_table(rows);
    return 0;
  }
  const nlohmann::json truth = read_json_file(a.truth);
  std::ifstream est(a.estimates);
  if (!est) throw input_error(diagnostic{a.estimates, 0, 0, "", "", "cannot open the file (missing or unreadable)"});
  if (eval::has_fused_lines(est)) {  // earshot fuse's output: positions in metres against the world truth
    est.clear();
    est.seekg(0);
    eval::fused_options fo;
    fo.truth_name = a.truth;
    fo.estimates_name = a.estimates;
    const eval::fused_report r = eval::evaluate_fused(truth, est, fo);
    std::cout << (a.json ? r.to_json().dump(1) + "\n" : r.to_table());
    return 0;
  }
  est.clear();
  est.seekg(0);
  eval::options opt;
  if (!a.configs.empty()) opt.radii_m = load_settings(a.configs.front()).radii_m;
  opt.azimuth_only = a.azimuth_only;
  opt.estimate_settle_s = a.estimate_settle_s;
  opt.truth_name = a.truth;
  opt.estimates_name = a.estimates;
  const eval::report r = eval::evaluate(truth, est, opt);
  if (a.json)
    std::cout << r.to_json().dump(1) << "\n";
  else
    std::cout << r.to_table();
  return 0;
}

int command_demo(const demo_args& a, const std::atomic<bool>& stop) {
  const settings s =
      settings_from_tree(config::parse_text(default_config_text, "<embedded roman.conf>"), "<embedded roman.conf>");
  std::filesystem::create_directories(a.output_dir);
  const std::string wav = a.output_dir + "/demo.wav", truth_path = a.output_dir + "/demo-truth.json",
                    out_path = a.output_dir + "/demo.jsonl";
  const sim::scene sc = sim::demo_scene();
  std::fprintf(stderr,
               "earshot demo: simulating the paper's third experiment in a reverberant office (%g x %g x %g m, "
               "RT60 %g s, a fan; 13 positions, 2.5 s each) ...\n",
               sc.room.size_m.x, sc.room.size_m.y, sc.room.size_m.z, sc.room.rt60_s);
  const sim::rendering r = sim::render(sc, s);
  sim::write_audio(wav, r.interleaved, r.num_channels, r.sample_rate_hz);
  {
    std::ofstream t(truth_path);
    t << r.truth.dump(1) << "\n";
  }
  std::cerr << "earshot demo: localizing " << wav << " -> " << out_path << "\n";
  run_summary summary;
  {
    file_source source(wav, s, false);
    runner run(s);
    run_options opt;
    opt.sector_maps = true;
    opt.realtime = a.realtime;
    opt.stop = &stop;
    json_lines_sink out(out_path);
    run.add_sink(out);
    terminal_view_sink view;
    if (!a.no_view && isatty(STDERR_FILENO)) run.add_sink(view);
    // The viewer server, only while the run lasts (so `make demo` ends by itself on machines without a browser).
    std::unique_ptr<net_server> server;
    std::unique_ptr<server_sink> serve;
    if (!a.no_serve) {
      try {
        server = start_server(run.pipe(), "127.0.0.1", 8765);
      } catch (const runtime_failure&) {
        server = start_server(run.pipe(), "127.0.0.1", 0);  // 8765 is taken: any free port
      }
      if (!a.realtime) std::cerr << "earshot demo: (add --realtime to watch it in the viewer)\n";
      serve = std::make_unique<server_sink>(*server);
      run.add_sink(*serve);
    }
    summary = run.run(source, opt);
  }
  std::ifstream est(out_path);
  eval::options eo;
  eo.radii_m = s.radii_m;
  const auto rows = eval::per_position(r.truth, est, eo);
  {
    // The scene, as rendered: the office, the fan's place and level, and the noise.
    const auto& room = r.truth["room"];
    const auto& fan = r.truth["noise_sources"][0];
    const auto& fp = fan["positions"][0];
    const vec3 fan_at{fp["x"].get<double>(), fp["y"].get<double>(), fp["z"].get<double>()};
    std::printf(
        "\nScene: office %g x %g x %g m, RT60 %.2f s (wall absorption %.2f), the robot's head at %.1f m; "
        "talker (speech-like) moved every 2.5 s among 13 positions 0.5-2.9 m away; fan at azimuth %.0f, "
        "elevation %.0f, %.1f m, %.1f dB below the talker at the microphones; sensor noise %g dB below the "
        "talker\n",
        room["size"][0].get<double>(), room["size"][1].get<double>(), room["size"][2].get<double>(),
        room["rt60"].get<double>(), room["absorption"].get<double>(), room["array"][2].get<double>(),
        azimuth_deg(fan_at), elevation_deg(fan_at), norm(fan_at),
        r.truth["sources"][0]["mic_level_db"].get<double>() - fan["mic_level_db"].get<double>(), sc.snr_db);
  }
  std::cout << "\nError per position (estimate = the paper's two-step average; peak = the best grid point)\n";
  std::cout << eval::per_position_table(rows);
  std::ifstream est2(out_path);
  const eval::report rep = eval::evaluate(r.truth, est2, eo);
  std::cout << "\nWhole run\n" << rep.to_table();
  std::printf("\n%lld frames, %.1f s of audio in %.2f s (%.0fx real time, %.4f CPU-s per audio-s)\n",
              static_cast<long long>(summary.frames), summary.audio_s, summary.wall_s,
              summary.wall_s > 0 ? summary.audio_s / summary.wall_s : 0.0,
              summary.audio_s > 0 ? summary.cpu_s / summary.audio_s : 0.0);
  std::printf("files: %s %s %s\n", wav.c_str(), truth_path.c_str(), out_path.c_str());
  return 0;
}

}  // namespace earshot::cli
