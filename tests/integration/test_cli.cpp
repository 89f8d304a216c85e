// SPDX-License-Identifier: MIT
// The earshot program end to end on real files: the output contract, bad input (exit 2 with a message naming
// the file and what was expected), NaN handling, the padded last frame, resampling.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <sstream>

#include "earshot/sim/scene.hpp"
#include "support.hpp"

using namespace earshot;

namespace {

// A file of white noise from one direction, rendered by the simulator library.
void write_scene_audio(const std::string& path, double seconds, double rate = 48000, int channels = 6) {
  std::vector<float> data = test::one_source_noise(seconds);
  if (channels != 6) {
    std::vector<float> d;
    for (std::size_t i = 0; i < data.size(); i += 6)
      for (int c = 0; c < channels; ++c) d.push_back(data[i + static_cast<std::size_t>(c % 6)]);
    data = d;
  }
  sim::write_audio(path, data, channels, rate);
}

const std::string roman = test::source_path("configs/roman.conf");

}  // namespace

TEST(cli, frame_lines_follow_the_contract_then_stats_and_end) {
  const auto dir = test::temp_dir("contract");
  write_scene_audio(dir + "/in.wav", 2.0);
  ASSERT_EQ(test::run_command(test::earshot_cmd() + " run --config " + roman + " --input " + dir + "/in.wav --output " +
                              dir + "/out.jsonl --sector-maps"),
            0);
  const auto lines = test::read_lines(dir + "/out.jsonl");
  ASSERT_GE(lines.size(), 3u);
  // 96000 samples, 4096 per frame, hop 2400: ceil((96000 - 4096) / 2400) + 1 = 40 frames.
  const std::size_t frames = lines.size() - 2;
  EXPECT_EQ(frames, 40u);
  for (std::size_t i = 0; i < frames; ++i) {
    const auto& j = lines[i];
    ASSERT_EQ(j["type"], "frame");
    EXPECT_EQ(j["frame"].get<int>(), static_cast<int>(i));
    EXPECT_NEAR(j["t"].get<double>(), (i * 2400 + 2048) / 48000.0, 1e-4);
    EXPECT_TRUE(j["active"].is_boolean());
    for (const char* k : {"x", "y", "z", "azimuth", "elevation", "distance", "energy"})
      EXPECT_TRUE(j["peak"][k].is_number()) << k;
    EXPECT_TRUE(j["tracks"].is_array());
    if (i < 19) {
      EXPECT_TRUE(j["estimate"].is_null()) << i;
    } else {
      for (const char* k : {"x", "y", "z", "azimuth", "elevation", "distance"})
        EXPECT_TRUE(j["estimate"][k].is_number());
      EXPECT_NEAR(j["estimate"]["azimuth"].get<double>(), 30.0, 3.0);
    }
    // Sector maps: 3 layers x 36 sectors x 5 fields, values in [0, 1].
    ASSERT_EQ(j["sector_maps"].size(), 3u);
    EXPECT_EQ(j["sector_maps"][1]["height"].get<double>(), 0.5);
    ASSERT_EQ(j["sector_maps"][0]["values"].size(), 36u);
    ASSERT_EQ(j["sector_maps"][0]["values"][0].size(), 5u);
    for (const auto& layer : j["sector_maps"])
      for (const auto& sector : layer["values"])
        for (const auto& v : sector) ASSERT_TRUE(v.get<double>() >= 0.0 && v.get<double>() <= 1.0);
  }
  EXPECT_TRUE(lines[frames - 1].value("padded", false));
  EXPECT_EQ(lines[frames]["type"], "stats");
  EXPECT_EQ(lines[frames]["frames"].get<int>(), 40);
  EXPECT_GT(lines[frames]["realtime_factor"].get<double>(), 1.0);
  EXPECT_EQ(lines.back()["type"], "end");
  // The sector that holds the source (azimuth 30 degrees: sector 3, centred on 30) is the brightest at height 0.
  const auto& last = lines[frames - 2]["sector_maps"][0]["values"];
  int best = -1;
  double best_v = -1;
  for (int s = 0; s < 36; ++s)
    for (int f = 0; f < 5; ++f)
      if (last[s][f].get<double>() > best_v) best_v = last[s][f].get<double>(), best = s;
  EXPECT_EQ(best, 3);
}

TEST(cli, output_to_stdout_and_paper_only_config) {
  const auto dir = test::temp_dir("stdout");
  write_scene_audio(dir + "/in.wav", 1.0);
  std::string out;
  ASSERT_EQ(test::run_command(test::earshot_cmd() + " run --config " + test::source_path("configs/paper_only.conf") +
                                  " --input " + dir + "/in.wav --output -",
                              &out),
            0);
  std::istringstream in(out);
  std::string line, last;
  int frames = 0;
  while (std::getline(in, line)) {
    const auto j = nlohmann::json::parse(line);
    frames += j["type"] == "frame";
    last = line;
  }
  EXPECT_EQ(frames, 20);  // ceil((48000 - 4096) / 2400) + 1
  EXPECT_EQ(nlohmann::json::parse(last)["type"], "end");
}

TEST(cli, print_config_round_trips) {
  const auto dir = test::temp_dir("printcfg");
  std::string out;
  ASSERT_EQ(test::run_command(test::earshot_cmd() + " run --config " + test::source_path("configs/paper_only.conf") +
                                  " --print-config",
                              &out),
            0);
  test::write_file(dir + "/effective.conf", out);
  const settings a = load_settings(test::source_path("configs/paper_only.conf"));
  const settings b = load_settings(dir + "/effective.conf");
  EXPECT_EQ(a.hop_samples, b.hop_samples);
  EXPECT_EQ(a.radii_m, b.radii_m);
  EXPECT_NE(out.find("hop_ms"), std::string::npos);
}

TEST(cli, a_pose_adds_world_positions_and_no_pose_adds_none) {
  const auto dir = test::temp_dir("pose");
  write_scene_audio(dir + "/in.wav", 1.5);
  // roman.conf already holds an array{} block; the pose goes into it (a second array{} would be a duplicate).
  std::string text = test::read_text(roman);
  const std::string block = "array{\n  origin: centroid\n}\n";
  const auto at = text.find(block);
  ASSERT_NE(at, std::string::npos) << "roman.conf's array{} block changed; update this test";
  text.replace(at, block.size(),
               "array{\n  origin: centroid\n  name: left_head\n"
               "  pose{ posx: 1.0 posy: 2.0 posz: 1.2 yaw: 30 pitch: -10 roll: 5 }\n}\n");
  test::write_file(dir + "/posed.conf", text);
  const pose q = pose::from_euler_deg({1.0, 2.0, 1.2}, 30, -10, 5);

  ASSERT_EQ(test::run_command(test::earshot_cmd() + " run --config " + dir + "/posed.conf --input " + dir +
                              "/in.wav --output " + dir + "/posed.jsonl"),
            0);
  const auto lines = test::read_lines(dir + "/posed.jsonl");
  const auto expect_world = [&](const nlohmann::json& o, const std::string& what) {
    ASSERT_TRUE(o.contains("world")) << what;
    const vec3 p{o["x"].get<double>(), o["y"].get<double>(), o["z"].get<double>()};
    const vec3 w{o["world"]["x"].get<double>(), o["world"]["y"].get<double>(), o["world"]["z"].get<double>()};
    EXPECT_LE(norm(w - q.to_world(p)), 2e-4) << what;
  };
  int frames = 0, tracks = 0;
  for (const auto& j : lines) {
    if (j["type"] != "frame") continue;
    ++frames;
    expect_world(j["peak"], "peak");
    expect_world(j["refined"], "refined");
    if (!j["estimate"].is_null()) expect_world(j["estimate"], "estimate");
    for (const auto& t : j["tracks"]) expect_world(t, "track"), ++tracks;
  }
  EXPECT_EQ(frames, 30);  // ceil((72000 - 4096) / 2400) + 1
  EXPECT_GT(tracks, 0) << "the scene's source is tracked, so track objects are checked too";

  std::string printed;
  ASSERT_EQ(test::run_command(test::earshot_cmd() + " run --config " + dir + "/posed.conf --print-config", &printed),
            0);
  EXPECT_NE(printed.find("pose{ posx: 1 posy: 2 posz: 1.2 yaw: 30 pitch: -10 roll: 5 }"), std::string::npos) << printed;

  ASSERT_EQ(test::run_command(test::earshot_cmd() + " run --config " + roman + " --input " + dir + "/in.wav --output " +
                              dir + "/plain.jsonl"),
            0);
  EXPECT_EQ(test::read_text(dir + "/plain.jsonl").find("world"), std::string::npos) << "no pose, no world objects";
}

TEST(cli, bad_config_exits_2_naming_file_line_key_and_suggestion) {
  const auto dir = test::temp_dir("badcfg");
  test::write_file(dir + "/bad.conf",
                   "jack{\n  max_number_of_channel: 2\n  sample_rate: 48000\n  micro_1{ posx: 0.1 posy: 0 posz: 0 }\n"
                   "  micro_2{ posx: -0.1 posY: 0 posz: 0 }\n}\nrefinement_count{ refinement_distance_count: 1\n"
                   "  refinement_distance_1{ refinement_distance: 1 } }\n");
  std::string out;
  EXPECT_EQ(test::run_command(test::earshot_cmd() + " run --config " + dir + "/bad.conf --input x.wav 2>&1", &out), 2);
  EXPECT_NE(out.find("bad.conf:5"), std::string::npos) << out;
  EXPECT_NE(out.find("posY"), std::string::npos) << out;
  EXPECT_NE(out.find("posy"), std::string::npos) << out;  // the suggestion
}

TEST(cli, bad_input_files_exit_2_with_a_clear_message) {
  const auto dir = test::temp_dir("badinput");
  const std::string run = test::earshot_cmd() + " run --config " + roman + " --output " + dir + "/o.jsonl --input ";
  std::string out;
  EXPECT_EQ(test::run_command(run + dir + "/missing.wav 2>&1", &out), 2);
  EXPECT_NE(out.find("missing.wav"), std::string::npos) << out;

  test::write_file(dir + "/text.wav", "this is not audio\n");
  EXPECT_EQ(test::run_command(run + dir + "/text.wav 2>&1", &out), 2);
  EXPECT_NE(out.find("text.wav"), std::string::npos) << out;

  write_scene_audio(dir + "/four.wav", 1.0, 48000, 4);
  EXPECT_EQ(test::run_command(run + dir + "/four.wav 2>&1", &out), 2);
  EXPECT_NE(out.find("4 channels"), std::string::npos) << out;

  write_scene_audio(dir + "/short.wav", 0.05);
  EXPECT_EQ(test::run_command(run + dir + "/short.wav 2>&1", &out), 2);
  EXPECT_NE(out.find("shorter than one"), std::string::npos) << out;

  write_scene_audio(dir + "/rate.wav", 1.0, 44100);
  EXPECT_EQ(test::run_command(run + dir + "/rate.wav 2>&1", &out), 2);
  EXPECT_NE(out.find("--resample"), std::string::npos) << out;
}

TEST(cli, unwritable_output_is_a_runtime_failure) {
  const auto dir = test::temp_dir("unwritable");
  write_scene_audio(dir + "/in.wav", 1.0);
  std::string out;
  EXPECT_EQ(test::run_command(test::earshot_cmd() + " run --config " + roman + " --input " + dir +
                                  "/in.wav --output /nonexistent-dir/o.jsonl 2>&1",
                              &out),
            1);
  EXPECT_NE(out.find("/nonexistent-dir/o.jsonl"), std::string::npos) << out;
}

TEST(cli, resample_converts_another_rate) {
  const auto dir = test::temp_dir("resample");
  // Rendered at 48 kHz but labelled 44.1 kHz: after resampling, the delays scale by 48/44.1, so the direction
  // changes; what must hold is that the run works, frames cover the converted length and nothing is NaN.
  write_scene_audio(dir + "/rate.wav", 2.0, 44100);
  ASSERT_EQ(test::run_command(test::earshot_cmd() + " run --resample --config " + roman + " --input " + dir +
                              "/rate.wav --output " + dir + "/o.jsonl"),
            0);
  const auto lines = test::read_lines(dir + "/o.jsonl");
  const auto& stats = lines[lines.size() - 2];
  EXPECT_NEAR(stats["samples"].get<double>(), 96000.0 * 48000.0 / 44100.0, 50.0);
}

TEST(cli, nan_samples_are_zeroed_counted_and_never_reach_the_output) {
  const auto dir = test::temp_dir("nan");
  settings s = test::config("roman.conf");
  sim::scene sc;
  sc.duration_s = 1.0;
  sim::source_spec src;
  src.positions.push_back({0, from_spherical_deg(-60, 0, 1.5)});
  sc.sources.push_back(src);
  auto r = sim::render(sc, s);
  for (std::size_t i = 1000; i < 1000 + 600; ++i) r.interleaved[i] = std::numeric_limits<float>::quiet_NaN();
  r.interleaved[20000] = std::numeric_limits<float>::infinity();
  sim::write_audio(dir + "/nan.wav", r.interleaved, 6, 48000);
  std::string out;
  ASSERT_EQ(test::run_command(
                test::earshot_cmd() + " run --config " + roman + " --input " + dir + "/nan.wav --output -", &out),
            0);
  EXPECT_EQ(out.find("NaN"), std::string::npos);
  std::istringstream in(out);
  std::string line;
  nlohmann::json stats;
  while (std::getline(in, line)) {
    const auto j = nlohmann::json::parse(line);
    if (j["type"] == "stats") stats = j;
    if (j["type"] == "frame") {
      ASSERT_TRUE(j["peak"]["energy"].is_number());
      EXPECT_NEAR(j["peak"]["azimuth"].get<double>(), -60.0, 4.0);
    }
  }
  EXPECT_EQ(stats["nan_samples_zeroed"].get<int>(), 601);
}

TEST(cli, eval_prints_a_table_for_a_person) {
  const auto dir = test::temp_dir("evaltable");
  const std::string scene =
      "scene{ duration: 3 seed: 1 snr_db: 30 source_1{ signal: white position_1{ azimuth: 45 "
      "elevation: 0 distance: 2 } } }\n";
  test::write_file(dir + "/s.scene", scene);
  const std::string e = test::earshot_cmd();
  ASSERT_EQ(test::run_command(e + " simulate --config " + roman + " --scene " + dir + "/s.scene --output " + dir +
                              "/a.flac --truth " + dir + "/t.json"),
            0);
  ASSERT_EQ(
      test::run_command(e + " run --config " + roman + " --input " + dir + "/a.flac --output " + dir + "/o.jsonl"), 0);
  std::string out;
  ASSERT_EQ(test::run_command(e + " eval --truth " + dir + "/t.json --estimates " + dir + "/o.jsonl", &out), 0);
  EXPECT_NE(out.find("median"), std::string::npos) << out;
  EXPECT_NE(out.find("peak"), std::string::npos) << out;
  EXPECT_NE(out.find("detection"), std::string::npos) << out;
}
