// SPDX-License-Identifier: MIT
// Several arrays in one scene (docs/scene.md "Several arrays") and the scoring of fused positions
// (docs/eval.md "Fused positions").
#include <gtest/gtest.h>

#include <sstream>

#include "earshot/config/tree.hpp"
#include "earshot/core/error.hpp"
#include "earshot/eval/fused.hpp"
#include "earshot/sim/scene.hpp"

namespace {

using namespace earshot;

sim::scene parse(const std::string& text) {
  return sim::scene_from_tree(config::parse_text(text, "t.scene"), "t.scene");
}

const char* const two_arrays = R"(scene{
  duration: 1
  room{ size_x: 7 size_y: 6 size_z: 3 rt60: 0.3 }
  array_1{ name: left posx: 2 posy: 1 posz: 1.2 yaw: 90 }
  array_2{ name: right posx: 5 posy: 1 posz: 1.2 yaw: 180 pitch: 10 }
  source_1{ signal: white position_1{ x: 2 y: 4 z: 1.2 } }
})";

TEST(fuse_scene, array_blocks_put_sources_in_the_world_and_each_array_sees_them_in_its_frame) {
  const sim::scene sc = parse(two_arrays);
  ASSERT_EQ(sc.arrays.size(), 2u);
  EXPECT_EQ(sc.arrays[0].name, "left");
  EXPECT_EQ(sc.arrays[1].pitch_deg, 10.0);
  const sim::scene left = sim::scene_for_array(sc, 0);
  EXPECT_TRUE(left.arrays.empty());
  // 3 m straight ahead of the left array (its x axis is the world's y).
  const vec3 p = left.sources[0].positions[0].position_m;
  EXPECT_NEAR(p.x, 3.0, 1e-12);
  EXPECT_NEAR(p.y, 0.0, 1e-12);
  EXPECT_NEAR(p.z, 0.0, 1e-12);
  // And placed back in the room by the array's pose, pitch included.
  const sim::scene right = sim::scene_for_array(sc, 1);
  const vec3 back = sim::room_point(right.room, right.sources[0].positions[0].position_m);
  EXPECT_NEAR(back.x, 2.0, 1e-12);
  EXPECT_NEAR(back.y, 4.0, 1e-12);
  EXPECT_NEAR(back.z, 1.2, 1e-12);
  EXPECT_NE(left.sensor_noise_stream, right.sensor_noise_stream);
  EXPECT_EQ(left.sensor_noise_stream, 1000u);  // the first array's noise is a single-array scene's
}

TEST(fuse_scene, world_truth_holds_world_positions_and_the_arrays) {
  sim::scene sc = parse(two_arrays);
  sc.room.rt60_s = 0.2;
  settings s = settings_from_tree(config::parse_text(R"(jack{ max_number_of_channel: 2 sample_rate: 16000
      micro_1{ posx: 0.05 posy: 0 posz: 0 } micro_2{ posx: -0.05 posy: 0 posz: 0 } }
      refinement_count{ refinement_distance_count: 1 refinement_distance_1{ refinement_distance: 1 } })",
                                                     "c.conf"),
                                  "c.conf");
  const auto r = sim::render_arrays(sc, {s, s});
  ASSERT_EQ(r.size(), 2u);
  // Each array's own truth is in its array frame, the world truth in the room's.
  EXPECT_NEAR(r[0].audio.truth["sources"][0]["positions"][0]["x"].get<double>(), 3.0, 1e-6);
  const auto w = sim::world_truth(sc, r);
  EXPECT_EQ(w["frame"], "world");
  EXPECT_FALSE(w.contains("mics"));
  EXPECT_NEAR(w["sources"][0]["positions"][0]["y"].get<double>(), 4.0, 1e-6);
  ASSERT_EQ(w["arrays"].size(), 2u);
  EXPECT_EQ(w["arrays"][1]["name"], "right");
  EXPECT_NEAR(w["arrays"][0]["mics"][0]["y"].get<double>(), 1.05, 1e-6);  // mic 1 is 5 cm ahead of the left array
  // The two renderings differ (other place, other noise), the sources' signals are the same.
  EXPECT_NE(r[0].audio.interleaved, r[1].audio.interleaved);
}

TEST(fuse_scene, errors_name_the_array_keys) {
  try {
    parse(R"(scene{ room{ array_x: 2 } array_1{ name: a posx: 1 } array_2{ name: a yaw: 400 } array_4{ } })");
    FAIL() << "expected input_error";
  } catch (const input_error& e) {
    std::string all;
    for (const auto& p : e.problems()) all += p.to_string() + "\n";
    EXPECT_NE(all.find("scene.array_2.name = a"), std::string::npos) << all;
    EXPECT_NE(all.find("scene.array_2.yaw = 400"), std::string::npos) << all;
    EXPECT_NE(all.find("expected array_3"), std::string::npos) << all;
    EXPECT_NE(all.find("scene.room.array_x"), std::string::npos) << all;
  }
}

nlohmann::json world_truth_two_static() {
  auto src = [](int id, double x, double y) {
    return nlohmann::json{
        {"id", id},
        {"positions", {{{"t", 0.0}, {"x", x}, {"y", y}, {"z", 1.5}}, {{"t", 10.0}, {"x", x}, {"y", y}, {"z", 1.5}}}},
        {"changes", nlohmann::json::array()},
        {"active", {{0.0, 10.0}}}};
  };
  return {{"frame", "world"}, {"duration", 10.0}, {"sources", {src(1, 2.0, 3.0), src(2, 5.0, 4.0)}}};
}

TEST(fuse_eval, fused_positions_are_scored_in_metres_with_id_switches) {
  std::ostringstream lines;
  for (int k = 0; k < 100; ++k) {
    const double t = 0.05 * k;
    const int id2 = k < 50 ? 2 : 7;  // source 2's fused id switches once
    lines << nlohmann::json{{"type", "fused"},
                            {"t", t},
                            {"sources",
                             {{{"id", 1}, {"x", 2.1}, {"y", 3.0}, {"z", 1.5}, {"sigma_m", 0.2}},
                              {{"id", id2}, {"x", 5.0}, {"y", 4.3}, {"z", 1.5}, {"sigma_m", 0.3}}}}}
                 .dump()
          << "\n";
  }
  lines << R"({"type":"end"})"
        << "\n";
  std::istringstream in(lines.str());
  ASSERT_TRUE(eval::has_fused_lines(in));
  std::istringstream in2(lines.str());
  const auto r = eval::evaluate_fused(world_truth_two_static(), in2, {});
  EXPECT_EQ(r.frames, 100u);
  ASSERT_EQ(r.sources.size(), 2u);
  EXPECT_NEAR(r.sources[0].median_m, 0.1, 1e-9);
  EXPECT_NEAR(r.sources[1].median_m, 0.3, 1e-9);
  EXPECT_EQ(r.sources[0].id_switches, 0u);
  EXPECT_EQ(r.sources[1].id_switches, 1u);
  EXPECT_EQ(r.sources[1].fused_ids, (std::vector<long long>{2, 7}));
  EXPECT_DOUBLE_EQ(r.detection_share, 1.0);
  EXPECT_NEAR(r.p90_m, 0.3, 1e-9);
  EXPECT_NE(r.to_table().find("id_switches"), std::string::npos);
  EXPECT_EQ(r.to_json()["id_switches"], 1);
}

TEST(fuse_eval, an_array_frame_truth_or_a_bad_line_is_an_input_error) {
  nlohmann::json t = world_truth_two_static();
  t.erase("frame");
  std::istringstream in(R"({"type":"fused","t":0,"sources":[]})");
  EXPECT_THROW(eval::evaluate_fused(t, in, {}), input_error);
  std::istringstream bad(R"({"type":"fused","t":0,"sources":[{"id":1,"x":"a","y":0,"z":0}]})");
  try {
    eval::evaluate_fused(world_truth_two_static(), bad, {});
    FAIL();
  } catch (const input_error& e) {
    ASSERT_FALSE(e.problems().empty());
    EXPECT_NE(e.problems()[0].to_string().find("sources[0].x"), std::string::npos) << e.problems()[0].to_string();
  }
}

}  // namespace
