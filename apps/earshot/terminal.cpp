// SPDX-License-Identifier: MIT
#include "terminal.hpp"

#include <algorithm>
#include <cstdio>
#include <string>

namespace earshot::cli {

void progress_sink::frame(const frame_record&) {
  if (++frames_ % 20 == 0)
    std::fprintf(stderr, "\r%lld/%lld frames", static_cast<long long>(frames_), static_cast<long long>(total_));
}

void progress_sink::line(const output_line& l) {
  if (l.json.value("type", "") == "end")
    std::fprintf(stderr, "\r%lld frames done      \n", static_cast<long long>(frames_));
}

void terminal_view_sink::frame(const frame_record& rec) {
  if (frames_++ % every_ != 0) return;
  static const char* shades = " .:-=+*#%@";
  const frame_result& r = rec.result;
  const sector_mapper& m = rec.pipe.sectors();
  std::string s;
  if (!first_) s += "\x1b[" + std::to_string(m.num_fields() + 4) + "F";
  first_ = false;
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
  // Tracks: a talking one (speech >= 0.5) in bold green with "talking", the others dim.
  s += "tracks";
  if (r.tracks.count == 0) s += " (none)";
  for (int i = 0; i < r.tracks.count; ++i) {
    const track& t = r.tracks.items[static_cast<std::size_t>(i)];
    const bool talking = t.speech >= 0.5f;
    std::snprintf(line, sizeof line, " %s#%lld az %.0f %s %.2f\x1b[0m", talking ? "\x1b[1;32m" : "\x1b[2m",
                  static_cast<long long>(t.id), t.position.azimuth_deg, talking ? "talking, speech" : "speech",
                  t.speech);
    s += line;
  }
  s += "\x1b[K\n";
  s += "sector map, height 0 (columns: azimuth -180..180, rows: near..far)\x1b[K\n";
  const int half = m.num_sectors() / 2;
  for (int f = 0; f < m.num_fields(); ++f) {
    std::snprintf(line, sizeof line, "  %5.2f m |", rec.pipe.grid().radii()[static_cast<std::size_t>(f)]);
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

}  // namespace earshot::cli
