// SPDX-License-Identifier: MIT
// Several arrays in one scene (docs/scene.md "Several arrays"): the scene's sources are in world coordinates; each
// array hears them through its own pose (the same room, the same signals, its own sensor noise), and the truth of
// the whole scene is written once in world coordinates for `earshot eval` of fused positions.
#include <cmath>
#include <stdexcept>
#include <string>

#include "earshot/core/error.hpp"
#include "earshot/sim/scene.hpp"

namespace earshot::sim {

namespace {

/// Sensor-noise streams of array k start here (array 1 keeps a single-array scene's 1000 + m).
constexpr std::uint64_t noise_streams_per_array = 100000;

double rounded(double v) { return std::round(v * 1e6) / 1e6; }

/// R^T (w - t): a world point in the array frame of `p`.
vec3 to_array_frame(const pose& p, vec3 w) {
  const vec3 d = w - p.translation_m;
  const auto& r = p.rotation;
  return {r[0].x * d.x + r[1].x * d.y + r[2].x * d.z, r[0].y * d.x + r[1].y * d.y + r[2].y * d.z,
          r[0].z * d.x + r[1].z * d.y + r[2].z * d.z};
}

nlohmann::json xyz(vec3 p) { return {{"x", rounded(p.x)}, {"y", rounded(p.y)}, {"z", rounded(p.z)}}; }

}  // namespace

scene scene_for_array(const scene& sc, std::size_t k) {
  if (k >= sc.arrays.size()) throw std::out_of_range("scene_for_array: no array " + std::to_string(k + 1));
  const array_placement& a = sc.arrays[k];
  const pose world = a.world();
  scene out = sc;
  out.arrays.clear();
  out.room.array_position_m = a.position_m;
  out.room.array_yaw_deg = a.yaw_deg;
  out.room.array_pitch_deg = a.pitch_deg;
  out.room.array_roll_deg = a.roll_deg;
  out.sensor_noise_stream = sc.sensor_noise_stream + noise_streams_per_array * k;
  for (auto& src : out.sources)
    for (auto& w : src.positions) w.position_m = to_array_frame(world, w.position_m);
  return out;
}

std::vector<array_rendering> render_arrays(const scene& sc, const std::vector<settings>& per_array) {
  if (per_array.size() != sc.arrays.size())
    throw std::invalid_argument("render_arrays: one settings per array expected");
  // Places checked in the world, so that the messages name the scene's own keys.
  std::vector<diagnostic> problems;
  if (sc.room.enabled) {
    const vec3 size = sc.room.size_m;
    auto inside = [&](vec3 p) {
      return p.x > 0.0 && p.y > 0.0 && p.z > 0.0 && p.x < size.x && p.y < size.y && p.z < size.z;
    };
    for (std::size_t k = 0; k < sc.arrays.size(); ++k) {
      const pose world = sc.arrays[k].world();
      const auto mics = per_array[k].mics_array_frame();
      for (std::size_t m = 0; m < mics.size(); ++m)
        if (!inside(world.to_world(mics[m])))
          problems.push_back({sc.source_file, 0, 0, "scene.array_" + std::to_string(sc.arrays[k].id), "",
                              "microphone " + std::to_string(m + 1) +
                                  " is outside the room; expected posx/posy/posz inside size_x/y/z"});
    }
    for (std::size_t i = 0; i < sc.sources.size(); ++i) {
      const auto& src = sc.sources[i];
      const int id = src.id > 0 ? src.id : static_cast<int>(i) + 1;
      for (std::size_t j = 0; j < src.positions.size(); ++j)
        if (!inside(src.positions[j].position_m))
          problems.push_back({sc.source_file, 0, 0,
                              "scene.source_" + std::to_string(id) + ".position_" + std::to_string(j + 1), "",
                              "outside the room (with array_N blocks positions are room coordinates); expected a "
                              "point inside size_x/y/z"});
    }
  }
  if (!problems.empty()) throw input_error(std::move(problems));
  std::vector<array_rendering> out;
  for (std::size_t k = 0; k < sc.arrays.size(); ++k)
    out.push_back({sc.arrays[k], render(scene_for_array(sc, k), per_array[k])});
  return out;
}

nlohmann::json world_truth(const scene& sc, const std::vector<array_rendering>& arrays) {
  if (arrays.empty()) throw std::invalid_argument("world_truth: no arrays");
  nlohmann::json truth = arrays.front().audio.truth;
  truth["frame"] = "world";
  truth.erase("mics");
  truth.erase("output_gain");
  if (truth["room"].is_object()) {
    truth["room"].erase("array");
    truth["room"].erase("array_yaw_deg");
  }
  // Every position again from the scene's world coordinates, at the truth's own sample times.
  auto to_world = [&](nlohmann::json& list) {
    for (auto& s : list) {
      const int id = s["id"].get<int>();
      const source_spec* src = nullptr;
      for (std::size_t i = 0; i < sc.sources.size(); ++i)
        if ((sc.sources[i].id > 0 ? sc.sources[i].id : static_cast<int>(i) + 1) == id) src = &sc.sources[i];
      if (src == nullptr) continue;
      for (auto& p : s["positions"]) {
        const vec3 w = position_at(*src, p["t"].get<double>());
        p["x"] = rounded(w.x);
        p["y"] = rounded(w.y);
        p["z"] = rounded(w.z);
      }
      s.erase("mic_level_db");  // per array, below
    }
  };
  to_world(truth["sources"]);
  to_world(truth["noise_sources"]);
  nlohmann::json list = nlohmann::json::array();
  for (const auto& a : arrays) {
    const pose world = a.array.world();
    nlohmann::json mics = nlohmann::json::array();
    for (const auto& m : a.audio.truth["mics"])
      mics.push_back(xyz(world.to_world({m["x"].get<double>(), m["y"].get<double>(), m["z"].get<double>()})));
    nlohmann::json levels = nlohmann::json::object();
    for (const char* key : {"sources", "noise_sources"})
      for (const auto& s : a.audio.truth[key]) levels[std::to_string(s["id"].get<int>())] = s["mic_level_db"];
    nlohmann::json entry = {{"id", a.array.id},
                            {"name", a.array.name},
                            {"pose",
                             {{"posx", a.array.position_m.x},
                              {"posy", a.array.position_m.y},
                              {"posz", a.array.position_m.z},
                              {"yaw", a.array.yaw_deg},
                              {"pitch", a.array.pitch_deg},
                              {"roll", a.array.roll_deg}}},
                            {"mics", std::move(mics)},
                            {"mic_level_db", std::move(levels)},
                            {"noise_rms", a.audio.truth["noise_rms"]}};
    if (a.audio.truth.contains("output_gain")) entry["output_gain"] = a.audio.truth["output_gain"];
    list.push_back(std::move(entry));
  }
  truth["arrays"] = std::move(list);
  return truth;
}

}  // namespace earshot::sim
