// SPDX-License-Identifier: MIT
#include "commands.hpp"
#include "jack_commands.hpp"
#include "serve.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "earshot/config/settings.hpp"
#include "earshot/core/error.hpp"
#include "earshot/default_config.hpp"
#include "earshot/eval/eval.hpp"
#include "earshot/eval/suite.hpp"
#include "earshot/pipeline/run.hpp"
#include "earshot/sim/scene.hpp"

namespace earshot::cli {

namespace {

nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw input_error(diagnostic{path, 0, 0, "", "", "cannot open the file (missing or unreadable)"});
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw input_error(diagnostic{path, 0, 0, "", "", std::string("not valid JSON: ") + e.what()});
  }
}

}  // namespace

int command_run(const run_args& a, const std::atomic<bool>& stop) {
  const settings s = load_settings(a.config);
  if (a.print_config) {
    std::cout << to_config_text(s);
    return 0;
  }
  if (a.jack) return command_run_jack(a, s, stop);  // live; serves --serve PORT itself, with the same feed
  line_writer out(a.output);
  run_options opt;
  opt.sector_maps = a.sector_maps;
  opt.resample = a.resample;
  opt.realtime = a.realtime;
  opt.progress = !a.no_progress && isatty(STDERR_FILENO);
  opt.stop = &stop;
  std::unique_ptr<net_server> server;  // --serve PORT (serve.hpp)
  if (a.serve_port > 0) {
    server = start_server(s, a.bind, a.serve_port);
    feed_server(opt, *server, a.sector_maps);
  }
  run_file(s, a.input, out, opt);
  return 0;
}

int command_simulate(const simulate_args& a) {
  const settings s = load_settings(a.config);
  const sim::scene sc = sim::load_scene(a.scene);
  sim::rendering r = sim::render(sc, s);
  // Samples are in physical units (a 0 dB source is unit RMS at 1 m); integer formats such as FLAC clip at +-1.
  // Rather than write clipped audio, scale the whole rendering by one gain (invisible to PHAT) and record it.
  float peak = 0.0f;
  for (float v : r.interleaved) peak = std::max(peak, std::abs(v));
  double gain = 1.0;
  if (peak > 0.99f) {
    gain = 0.9 / peak;
    for (float& v : r.interleaved) v = static_cast<float>(v * gain);
    std::cerr << "earshot simulate: peak " << peak << " would clip; scaled every channel by " << gain
              << " (recorded as output_gain in the truth)\n";
  }
  r.truth["output_gain"] = gain;
  sim::write_audio(a.output, r.interleaved, r.num_channels, r.sample_rate_hz);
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
  eval::options opt;
  if (!a.configs.empty()) opt.radii_m = load_settings(a.configs.front()).radii_m;
  opt.azimuth_only = a.azimuth_only;
  opt.truth_name = a.truth;
  opt.estimates_name = a.estimates;
  const eval::report r = eval::evaluate(truth, est, opt);
  if (a.json)
    std::cout << r.to_json().dump(1) << "\n";
  else
    std::cout << r.to_table();
  return 0;
}

namespace {

// A compact live view: the current estimate and the centre-height sector map unrolled (rows: distance fields,
// columns: the sectors from -180 to 180 degrees).
void draw_view(const frame_result& r, const pipeline& p, bool first) {
  static const char* shades = " .:-=+*#%@";
  const sector_mapper& m = p.sectors();
  std::string s;
  if (!first) s += "\x1b[" + std::to_string(m.num_fields() + 3) + "F";
  char line[256];
  std::snprintf(line, sizeof line, "t=%6.2fs %-8s peak az %7.1f el %6.1f d %5.2f m", r.t_s,
                r.active ? "ACTIVE" : "silent", r.peak.azimuth_deg, r.peak.elevation_deg, r.peak.distance_m);
  s += std::string(line) + "\x1b[K\n";
  if (r.has_estimate)
    std::snprintf(line, sizeof line, "estimate   az %7.1f el %6.1f d %5.2f m", r.estimate.azimuth_deg,
                  r.estimate.elevation_deg, r.estimate.distance_m);
  else
    std::snprintf(line, sizeof line, "estimate   (averaging)");
  s += std::string(line) + "\x1b[K\n";
  s += "sector map, height 0 (columns: azimuth -180..180, rows: near..far)\x1b[K\n";
  const int half = m.num_sectors() / 2;
  for (int f = 0; f < m.num_fields(); ++f) {
    std::snprintf(line, sizeof line, "  %5.2f m |", p.grid().radii()[static_cast<std::size_t>(f)]);
    s += line;
    for (int i = 0; i < m.num_sectors(); ++i) {
      const int sector = (i + half) % m.num_sectors();
      const float v = m.values()[m.cell_index(0, sector, f)];
      s += shades[std::clamp(static_cast<int>(v * 9.99f), 0, 9)];
    }
    s += "|\x1b[K\n";
  }
  std::fputs(s.c_str(), stderr);
  std::fflush(stderr);
}

}  // namespace

int command_demo(const demo_args& a, const std::atomic<bool>& stop) {
  const settings s = settings_from_tree(config::parse_text(default_config_text, "<embedded roman.conf>"),
                                        "<embedded roman.conf>");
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
    line_writer out(out_path);
    run_options opt;
    opt.sector_maps = true;
    opt.realtime = a.realtime;
    opt.stop = &stop;
    const bool view = !a.no_view && isatty(STDERR_FILENO);
    bool first = true;
    int count = 0;
    if (view)
      opt.on_frame = [&](const frame_result& fr, const pipeline& p) {
        if (count++ % 4 != 0) return;
        draw_view(fr, p, first);
        first = false;
      };
    // The viewer server, only while the run lasts (so `make demo` ends by itself on machines without a browser).
    std::unique_ptr<net_server> server;
    if (!a.no_serve) {
      try {
        server = start_server(s, "127.0.0.1", 8765);
      } catch (const runtime_failure&) {
        server = start_server(s, "127.0.0.1", 0);  // 8765 is taken: any free port
      }
      if (!a.realtime) std::cerr << "earshot demo: (add --realtime to watch it in the viewer)\n";
      feed_server(opt, *server, true);
    }
    summary = run_file(s, wav, out, opt);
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
    std::printf("\nScene: office %g x %g x %g m, RT60 %.2f s (wall absorption %.2f), the robot's head at %.1f m; "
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
