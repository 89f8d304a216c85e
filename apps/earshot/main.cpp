// SPDX-License-Identifier: MIT
// The earshot command-line program: run, simulate, eval, demo, plot, ports, fuse (docs/contracts.md "Commands").
// Exit codes: 0 at a clean end (or SIGINT/SIGTERM handled), 2 for usage, config and input-file errors,
// 1 for runtime failures.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "earshot/core/diagnostics.hpp"
#include "earshot/core/error.hpp"
#include "fuse.hpp"
#include "jack_commands.hpp"
#include "plot.hpp"

namespace {
std::atomic<bool> stop_requested{false};
void on_signal(int) { stop_requested.store(true); }
}  // namespace

int main(int argc, char** argv) {
  using namespace earshot::cli;
  CLI::App app{"earshot: 3D sound source localization for robots (SRP-PHAT over concentric spheres)"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Help for every command");

  run_args run;
  auto* run_cmd = app.add_subcommand("run", "Localize sound sources in a recording (or live from JACK)");
  run_cmd->add_option("--config", run.config, "Configuration file (brace syntax; see docs/config.md)")->required();
  auto* input_opt =
      run_cmd->add_option("--input", run.input, "Multichannel WAV or FLAC file, one channel per microphone");
  auto* jack_opt = run_cmd->add_flag("--jack", run.jack, "Capture live from the JACK audio server");
  input_opt->excludes(jack_opt);
  run_cmd->add_option("--jack-server", run.jack_server, "JACK server name (default: the usual one)");
  run_cmd->add_option("--connect", run.connect, "JACK ports to connect to earshot's inputs (comma list or pattern)");
  run_cmd->add_option("--output", run.output, "JSON Lines output file, - for standard output")->capture_default_str();
  run_cmd->add_flag("--sector-maps", run.sector_maps, "Add the sector maps to every frame line");
  run_cmd->add_flag("--resample", run.resample, "Convert an input at another sample rate (libsamplerate)");
  run_cmd->add_flag("--realtime", run.realtime, "Pace a file at the speed of its audio");
  run_cmd->add_flag("--print-config", run.print_config, "Print the effective settings and exit");
  run_cmd->add_flag("--no-progress", run.no_progress, "No progress on stderr");
  run_cmd->add_option("--serve", run.serve_port, "Serve the viewer and streams on this port");
  run_cmd->add_option("--bind", run.bind, "Address to serve on")->capture_default_str();
  auto* ros_opt = run_cmd->add_flag("--ros", run.ros, "Publish on ROS 1 topics (ROS_MASTER_URI, ROS_IP; docs/ros.md)");
  run_cmd
      ->add_option("--ros-namespace", run.ros_namespace,
                   "The ROS node's name and its topics' namespace (default: /earshot/<array.name>)")
      ->needs(ros_opt);
  run_cmd->add_option("--ros-frame-id", run.ros_frame_id, "header.frame_id of the stamped ROS messages")
      ->capture_default_str()
      ->needs(ros_opt);
  auto* mqtt_opt = run_cmd->add_option("--mqtt", run.mqtt,
                                       "Also publish every line to this MQTT broker: mqtt://host[:port] or "
                                       "mqtts://host[:port] (docs/mqtt.md)");
  run_cmd->add_option("--mqtt-prefix", run.mqtt_prefix, "MQTT topic prefix (default: earshot/<array.name>)")
      ->needs(mqtt_opt);
  run_cmd->add_option("--mqtt-cafile", run.mqtt_cafile, "mqtts: CA certificates (PEM) to trust (default: the system's)")
      ->needs(mqtt_opt);

  auto* sep_opt = run_cmd->add_option("--separate", run.separate_dir,
                                      "Write a separated mono WAV per track, DIR/track_<id>.wav, and DIR/tracks.json");
  run_cmd->add_option("--separate-rate", run.separate_rate, "Sample rate of the separated WAVs (Hz)")
      ->capture_default_str()
      ->needs(sep_opt);
  run_cmd->add_option("--separate-method", run.separate_method, "Beamformer of the separated streams: mvdr or ds")
      ->check(CLI::IsMember({"mvdr", "ds"}))
      ->capture_default_str()
      ->needs(sep_opt);
  run_cmd->add_flag("--separate-no-postfilter", run.separate_no_postfilter, "No Wiener post-filter on the streams")
      ->needs(sep_opt);
  run_cmd
      ->add_option("--track-ports", run.track_ports,
                   "With --jack: K output ports track_1..K carrying the separated streams (default 2 with --separate, "
                   "else 0)")
      ->check(CLI::Range(0, 8))
      ->needs(jack_opt);

  simulate_args sim;
  auto* sim_cmd = app.add_subcommand("simulate", "Render a simulated scene to a multichannel file and its truth");
  sim_cmd->add_option("--config", sim.config, "Configuration file (the array and sample rate)")->required();
  sim_cmd->add_option("--scene", sim.scene, "Scene file (brace syntax; see docs/scene.md)")->required();
  sim_cmd->add_option("--output", sim.output, "Audio file to write (.wav float or .flac 24-bit)")->required();
  sim_cmd->add_option("--truth", sim.truth, "Truth JSON to write")->required();
  sim_cmd->add_option("--images", sim.images,
                      "Also write each source's own image at the microphones (no noise): DIR/image_<id>.wav");

  eval_args ev;
  auto* eval_cmd = app.add_subcommand(
      "eval", "Score a run's output against a simulator truth, or render, run and score a scene suite (--suite)");
  auto* truth_opt = eval_cmd->add_option("--truth", ev.truth, "Truth JSON from earshot simulate");
  auto* estimates_opt = eval_cmd->add_option("--estimates", ev.estimates, "JSON Lines from earshot run");
  eval_cmd->add_option("--config", ev.configs,
                       "Config of the run (enables the right-sphere share); with --suite one per array, repeatable");
  eval_cmd->add_flag("--json", ev.json, "Machine-readable output");
  auto* azimuth_opt =
      eval_cmd->add_flag("--azimuth-only", ev.azimuth_only, "Score azimuth only (planar arrays: up/down ambiguity)");
  eval_cmd->add_option("--estimate-settle", ev.estimate_settle_s,
                       "Seconds after a source changes before `estimate` is scored (default: the average's window)");
  auto* suite_opt = eval_cmd->add_option(
      "--suite", ev.suite, "Folder of scene files: render each for every --config, run it, score it, one table");
  eval_cmd->add_option("--scene", ev.scenes, "With --suite: only these scenes (file names without .scene), repeatable")
      ->needs(suite_opt);
  eval_cmd
      ->add_option("--work-dir", ev.work_dir,
                   "With --suite: keep the renderings, truths and runs here (default: a temporary folder, removed)")
      ->needs(suite_opt);
  suite_opt->excludes(truth_opt)->excludes(estimates_opt)->excludes(azimuth_opt);

  demo_args demo;
  auto* demo_cmd =
      app.add_subcommand("demo", "The embedded default: the paper's third experiment, simulated and localized");
  demo_cmd->add_option("--output-dir", demo.output_dir, "Where to keep the demo's audio, truth and output")
      ->capture_default_str();
  demo_cmd->add_flag("--realtime", demo.realtime, "Run at the speed of the audio");
  demo_cmd->add_flag("--no-view", demo.no_view, "No live terminal view");
  demo_cmd->add_flag("--no-serve", demo.no_serve, "Do not start the viewer server");

  plot_args plot;
  auto* plot_cmd = app.add_subcommand("plot", "Plot a run (and its truth) as a self-contained HTML page and PNGs");
  plot_cmd->add_option("input", plot.input, "JSON Lines from earshot run")->required();
  plot_cmd->add_option("--truth", plot.truth, "Truth JSON from earshot simulate, overlaid on the figures");
  plot_cmd->add_option("--output", plot.output, "HTML page to write (default with --png: DIR/report.html)");
  plot_cmd->add_option("--png", plot.png_dir, "Also write each figure as DIR/<figure>.png (headless Chromium)");

  fuse_args fuse;
  auto* fuse_cmd =
      app.add_subcommand("fuse", "Fuse several arrays' tracks from an MQTT broker into world positions (docs/fuse.md)");
  fuse_cmd->add_option("--mqtt", fuse.mqtt, "MQTT broker: mqtt://host[:port] or mqtts://host[:port]");
  fuse_cmd->add_option("--arrays", fuse.arrays, "The arrays' names (array.name), comma-separated: a,b[,c]");
  fuse_cmd->add_option("--replay", fuse.replay,
                       "Instead of a broker: an array's config and its recorded frames (earshot run's JSON Lines), "
                       "CONFIG FRAMES, once per array");
  fuse_cmd->add_option("--output", fuse.output, "JSON Lines output file, - for standard output")->capture_default_str();
  fuse_cmd->add_option("--mqtt-cafile", fuse.cafile, "mqtts: CA certificates (PEM) to trust (default: the system's)");
  fuse_cmd->add_option("--tolerance-s", fuse.tolerance_s, "Largest stamp difference of frames fused together (s)")
      ->capture_default_str();
  fuse_cmd->add_option("--max-wait-s", fuse.max_wait_s, "Wall time a silent array is waited for (s)")
      ->capture_default_str();
  fuse_cmd
      ->add_option("--direction-sigma-deg", fuse.direction_sigma_deg,
                   "Floor of every array track's direction uncertainty (degrees)")
      ->capture_default_str();
  fuse_cmd->add_flag("--until-end", fuse.until_end, "Exit once every array has sent its end line");

  std::string ports_server;
  auto* ports_cmd = app.add_subcommand("ports", "List the JACK server's capture ports (for run --connect)");
  ports_cmd->add_option("--jack-server", ports_server, "JACK server name (default: the usual one)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGPIPE, SIG_IGN);
  try {
    if (*run_cmd) {
      if (!run.print_config && run.input.empty() && !run.jack) {
        std::cerr << "earshot run: give --input FILE or --jack\n";
        return 2;
      }
      return command_run(run, stop_requested);
    }
    if (*sim_cmd) return command_simulate(sim);
    if (*eval_cmd) {
      if (ev.suite.empty() && (ev.truth.empty() || ev.estimates.empty())) {
        std::cerr << "earshot eval: give --truth FILE and --estimates FILE, or --suite DIR with --config\n";
        return 2;
      }
      if (ev.suite.empty() && ev.configs.size() > 1) {
        std::cerr << "earshot eval: --config is given once with --truth (several only with --suite)\n";
        return 2;
      }
      if (!ev.suite.empty() && ev.configs.empty()) {
        std::cerr << "earshot eval: --suite needs at least one --config (an array)\n";
        return 2;
      }
      return command_eval(ev);
    }
    if (*plot_cmd) {
      if (plot.output.empty() && plot.png_dir.empty()) {
        std::cerr << "earshot plot: give --output report.html and/or --png DIR\n";
        return 2;
      }
      return command_plot(plot);
    }
    if (*demo_cmd) return command_demo(demo, stop_requested);
    if (*ports_cmd) return command_ports(ports_server);
    if (*fuse_cmd) return command_fuse(fuse, stop_requested);
  } catch (const earshot::interrupted& e) {
    std::cerr << "earshot: " << earshot::printable(e.what(), 2000) << "; nothing written\n";
    return 0;
  } catch (const earshot::input_error& e) {
    for (const auto& p : e.problems()) std::cerr << "earshot: error: " << p.to_string() << "\n";
    return 2;
  } catch (const earshot::runtime_failure& e) {
    std::cerr << "earshot: failure: " << earshot::printable(e.what(), 2000) << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "earshot: failure: " << earshot::printable(e.what(), 2000) << "\n";
    return 1;
  }
  return 2;
}
