// SPDX-License-Identifier: MIT
// The lines of `earshot fuse` (fuse/lines.hpp).
#include "earshot/fuse/lines.hpp"

#include <cmath>

#include "earshot/config/settings.hpp"
#include "earshot/config/tree.hpp"
#include "earshot/core/rounding.hpp"

namespace earshot::fuse {

array_pose pose_from_config_text(const std::string& text, const std::string& where) {
  const settings s = settings_from_tree(config::parse_text(text, where), where);
  array_pose p;
  p.name = s.array_name;
  p.has_pose = s.has_pose;
  p.world = s.array_pose;
  return p;
}

namespace {
bool number(const nlohmann::json& j, const char* key, double& out) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return false;
  out = it->get<double>();
  return std::isfinite(out);
}
}  // namespace

std::optional<array_observations> observations_from_frame(const nlohmann::json& frame, const array_pose& pose,
                                                          std::string& why) {
  array_observations out;
  if (!frame.is_object() || frame.value("type", "") != "frame") {
    why = "not a frame line (\"type\":\"frame\")";
    return std::nullopt;
  }
  if (!number(frame, "t", out.t_s)) {
    why = "field t: expected a number (s)";
    return std::nullopt;
  }
  const auto tracks = frame.find("tracks");
  if (tracks == frame.end() || !tracks->is_array()) {
    why = "field tracks: expected an array";
    return std::nullopt;
  }
  for (const auto& t : *tracks) {
    observation o;
    vec3 p;
    if (!t.is_object() || !number(t, "x", p.x) || !number(t, "y", p.y) || !number(t, "z", p.z)) {
      why = "a track without numbers x, y, z";
      return std::nullopt;
    }
    const auto id = t.find("id");
    if (id == t.end() || !id->is_number_integer()) {
      why = "a track without an integer id";
      return std::nullopt;
    }
    o.track_id = id->get<long long>();
    o.range_m = norm(p);
    if (!(o.range_m > 0.0)) continue;  // no direction
    o.origin = pose.world.translation_m;
    o.direction = normalized(pose.world.to_world(p) - pose.world.translation_m);
    double v = 0.0;
    if (number(t, "activity", v)) o.activity = v;
    if (number(t, "speech", v)) o.speech = v;
    out.tracks.push_back(o);
  }
  return out;
}

nlohmann::json fused_json(const aligned_step& step, const std::vector<fused_source>& sources) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& s : sources) {
    list.push_back({{"id", s.id},
                    {"x", round_to(s.position.x, 1e-4)},
                    {"y", round_to(s.position.y, 1e-4)},
                    {"z", round_to(s.position.z, 1e-4)},
                    {"sigma_m", round_to(s.sigma_m, 1e-4)},
                    {"arrays", s.arrays},
                    {"speech", s.speech ? nlohmann::json(round_to(*s.speech, 1e-3)) : nlohmann::json(nullptr)}});
  }
  nlohmann::json stamps = nlohmann::json::object();
  for (const auto& f : step.frames) stamps[f.array] = f.t_s;
  return {
      {"type", "fused"}, {"t", round_to(step.t_s, 1e-4)}, {"sources", std::move(list)}, {"stamps", std::move(stamps)}};
}

}  // namespace earshot::fuse
