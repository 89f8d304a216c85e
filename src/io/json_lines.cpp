// SPDX-License-Identifier: MIT
#include "earshot/io/json_lines.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "earshot/core/error.hpp"

namespace earshot {

line_writer::line_writer(const std::string& path) : path_(path) {
  if (path == "-") {
    std::fflush(stdout);  // whatever stdio holds goes first; from here on the lines go straight to the descriptor
    fd_ = STDOUT_FILENO;
    owned_ = false;
  } else {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) throw runtime_failure("cannot create the output file " + path + ": " + std::strerror(errno));
    owned_ = true;
  }
}

line_writer::~line_writer() {
  if (owned_) ::close(fd_);
}

std::string json_line_text(const nlohmann::json& line) {
  return line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

void line_writer::write(const nlohmann::json& line) { write_line(json_line_text(line)); }

void line_writer::write_line(const std::string& text) {
  // The line and its newline in one buffer, given to the kernel by one write(): a kill -9 (or a reader of the
  // file) sees whole lines only. A short write (a signal, a full pipe) is continued, never left half done.
  buffer_.assign(text);
  buffer_.push_back('\n');
  const char* p = buffer_.data();
  std::size_t left = buffer_.size();
  while (left > 0) {
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      throw runtime_failure("cannot write to " + (path_ == "-" ? std::string("standard output") : path_) + ": " +
                            std::strerror(n < 0 ? errno : EIO));
    p += n;
    left -= static_cast<std::size_t>(n);
  }
}

nlohmann::json point_json(const located_point& p) {
  return {{"x", round_to(p.position.x, 1e-4)},
          {"y", round_to(p.position.y, 1e-4)},
          {"z", round_to(p.position.z, 1e-4)},
          {"azimuth", round_to(p.azimuth_deg, 1e-2)},
          {"elevation", round_to(p.elevation_deg, 1e-2)},
          {"distance", round_to(p.distance_m, 1e-4)}};
}

namespace {
std::atomic<std::uint64_t> frame_lines_built{0};

// A point's json with its "world" object added when there is a pose.
nlohmann::json located_json(const located_point& p, const pose* world) {
  nlohmann::json j = point_json(p);
  if (world != nullptr) {
    const vec3 w = world->to_world(p.position);
    j["world"] = {{"x", round_to(w.x, 1e-4)}, {"y", round_to(w.y, 1e-4)}, {"z", round_to(w.z, 1e-4)}};
  }
  return j;
}
}  // namespace

std::uint64_t frame_json_count() noexcept { return frame_lines_built.load(std::memory_order_relaxed); }

nlohmann::json frame_json(const frame_result& r, const sector_mapper* maps, const pose* world) {
  frame_lines_built.fetch_add(1, std::memory_order_relaxed);
  nlohmann::json j;
  j["type"] = "frame";
  j["frame"] = r.frame;
  j["t"] = round_to(r.t_s, 1e-4);
  j["active"] = r.active;
  j["activity"] = round_to(r.activity.probability, 1e-3);
  nlohmann::json peak = located_json(r.peak, world);
  peak["energy"] = round_to(r.peak_energy, 1e-5);
  peak["snr"] = round_to(r.activity.snr, 1e-2);
  j["peak"] = std::move(peak);
  nlohmann::json refined = located_json(r.refined, world);
  refined["energy"] = round_to(r.refined_energy, 1e-5);
  refined["distance_sigma"] = round_to(r.refined_distance_sigma, 1e-4);
  j["refined"] = std::move(refined);
  if (r.has_estimate) {
    nlohmann::json estimate = located_json(r.estimate, world);
    estimate["distance_sigma"] = round_to(r.estimate_distance_sigma, 1e-4);
    j["estimate"] = std::move(estimate);
  } else {
    j["estimate"] = nullptr;
  }
  nlohmann::json tracks = nlohmann::json::array();
  for (int i = 0; i < r.tracks.count; ++i) {
    const track& t = r.tracks.items[static_cast<std::size_t>(i)];
    nlohmann::json jt = located_json(t.position, world);
    jt["id"] = t.id;
    jt["distance_sigma"] = round_to(t.distance_sigma_m, 1e-4);
    jt["vx"] = round_to(t.velocity_m_s.x, 1e-3);
    jt["vy"] = round_to(t.velocity_m_s.y, 1e-3);
    jt["vz"] = round_to(t.velocity_m_s.z, 1e-3);
    jt["activity"] = round_to(t.activity, 1e-3);
    jt["speech"] = round_to(t.speech, 1e-3);
    if (t.slot > 0) jt["slot"] = t.slot;
    tracks.push_back(std::move(jt));
  }
  j["tracks"] = std::move(tracks);
  if (r.padded) j["padded"] = true;
  if (r.gap) j["gap"] = true;
  if (maps) {
    std::vector<float> cell_speech(maps->values().size());
    sector_speech(*maps, r.tracks, cell_speech.data());
    nlohmann::json layers = nlohmann::json::array();
    for (int l = 0; l < maps->num_layers(); ++l) {
      nlohmann::json sectors = nlohmann::json::array(), speech = nlohmann::json::array();
      for (int s = 0; s < maps->num_sectors(); ++s) {
        nlohmann::json fields = nlohmann::json::array(), speech_fields = nlohmann::json::array();
        for (int f = 0; f < maps->num_fields(); ++f) {
          fields.push_back(round_to(maps->values()[maps->cell_index(l, s, f)], 1e-4));
          speech_fields.push_back(round_to(cell_speech[maps->cell_index(l, s, f)], 1e-3));
        }
        sectors.push_back(std::move(fields));
        speech.push_back(std::move(speech_fields));
      }
      layers.push_back({{"height", maps->heights()[static_cast<std::size_t>(l)]},
                        {"values", std::move(sectors)},
                        {"speech", std::move(speech)}});
    }
    j["sector_maps"] = std::move(layers);
  }
  return j;
}

}  // namespace earshot
