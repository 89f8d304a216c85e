// SPDX-License-Identifier: MIT
#include "earshot/io/plot.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "earshot/core/error.hpp"
#include "earshot/core/geometry.hpp"
#include "earshot/io/json_lines.hpp"
#include "earshot/io/run_reader.hpp"

namespace earshot::plot {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

double r4(double v) { return round_to(v, 1e-4); }
double r2(double v) { return round_to(v, 1e-2); }

struct series {
  json t = json::array(), x = json::array(), y = json::array(), z = json::array(), azimuth = json::array(),
       elevation = json::array(), distance = json::array();
  void push(double time, vec3 p, double azimuth_deg, double elevation_deg, double distance_m) {
    t.push_back(r4(time));
    x.push_back(r4(p.x));
    y.push_back(r4(p.y));
    z.push_back(r4(p.z));
    azimuth.push_back(r2(azimuth_deg));
    elevation.push_back(r2(elevation_deg));
    distance.push_back(r4(distance_m));
  }
  void push(double time, const io::point& q) { push(time, q.p, q.azimuth_deg, q.elevation_deg, q.distance_m); }
  json to_json() const {
    return {
        {"t", t}, {"x", x}, {"y", y}, {"z", z}, {"azimuth", azimuth}, {"elevation", elevation}, {"distance", distance}};
  }
};

// The page's run fields (plot.hpp load_report_data).
void run_json(const std::string& path, const io::run_output& run, json& out) {
  series est;
  json energy = json::array(), est_frame = json::array();
  std::map<long long, series> tracks;
  json maps_t = json::array(), heights = json::array(), q8 = json::array();  // q8: [layer][frame][sector]
  std::size_t num_sectors = 0, num_fields = 0;
  for (std::size_t i = 0; i < run.frames.size(); ++i) {
    const io::frame_line& f = run.frames[i];
    if (f.estimate) {
      est.push(f.t_s, *f.estimate);
      energy.push_back(f.peak && f.peak->energy ? json(round_to(*f.peak->energy, 1e-4)) : json(nullptr));
      est_frame.push_back(f.frame.value_or(static_cast<std::int64_t>(i)));
    }
    for (const io::track_point& tr : f.tracks) tracks[tr.id].push(f.t_s, tr.at);
    if (f.sector_maps.empty()) continue;
    if (q8.empty()) {  // the reader checked that every line has this shape
      num_sectors = f.sector_maps[0].values.size();
      num_fields = f.sector_maps[0].values[0].size();
      for (const io::sector_layer& l : f.sector_maps) {
        heights.push_back(round_to(l.height_m, 1e-4));
        q8.push_back(json::array());
      }
    }
    maps_t.push_back(r4(f.t_s));
    for (std::size_t l = 0; l < f.sector_maps.size(); ++l) {
      json row = json::array();
      for (const std::vector<double>& cells : f.sector_maps[l].values) {
        const double mx = std::max(0.0, *std::max_element(cells.begin(), cells.end()));
        row.push_back(static_cast<int>(std::lround(std::clamp(mx, 0.0, 1.0) * 255.0)));
      }
      q8[l].push_back(std::move(row));
    }
  }
  json e = est.to_json();
  e["energy"] = std::move(energy);
  e["frame"] = std::move(est_frame);
  json tr = json::array();
  for (const auto& [id, s] : tracks) {
    json o = s.to_json();
    o["id"] = id;
    tr.push_back(std::move(o));
  }
  out["run"] = path;
  out["frames"] = run.frames.size();
  out["hop_s"] = run.end.hop_s.value_or(0.0);
  out["estimate"] = std::move(e);
  out["tracks"] = std::move(tr);
  if (q8.empty())
    out["sector_maps"] = nullptr;
  else
    out["sector_maps"] = {{"heights", std::move(heights)},
                          {"num_sectors", num_sectors},
                          {"num_fields", num_fields},
                          {"t", std::move(maps_t)},
                          {"q8", std::move(q8)}};
}

// The page's truth: positions with their angles, and the microphones.
json truth_json(const io::truth& t) {
  json sources = json::array();
  for (const io::truth_source& s : t.sources) {
    series ser;
    for (std::size_t k = 0; k < s.t_s.size(); ++k) {
      const vec3 p = s.positions_m[k];
      ser.push(s.t_s[k], p, azimuth_deg(p), elevation_deg(p), norm(p));
    }
    json active = json::array();
    for (const auto& [start, end] : s.active_s) active.push_back({start, end});
    json o = ser.to_json();
    o["id"] = s.id;
    o["changes"] = s.changes_s;
    o["active"] = std::move(active);
    sources.push_back(std::move(o));
  }
  json mics = json::array();
  for (const vec3& m : t.mics_m) mics.push_back({r4(m.x), r4(m.y), r4(m.z)});
  return {{"sources", std::move(sources)}, {"mics", std::move(mics)}};
}

void replace_all(std::string& s, std::string_view from, std::string_view to) {
  for (std::size_t k = s.find(from); k != std::string::npos; k = s.find(from, k + to.size()))
    s.replace(k, from.size(), to);
}

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '&':
        o += "&amp;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

std::string file_url(const std::string& path) {
  const std::string abs = fs::absolute(path).lexically_normal().string();
  std::string u = "file://";
  static const char hex[] = "0123456789ABCDEF";
  for (unsigned char c : abs) {
    if (std::isalnum(c) || c == '/' || c == '-' || c == '_' || c == '.' || c == '~') {
      u += static_cast<char>(c);
    } else {
      u += '%';
      u += hex[c >> 4];
      u += hex[c & 15];
    }
  }
  return u;
}

std::vector<std::uint8_t> base64_decode(std::string_view s) {
  auto val = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::vector<std::uint8_t> out;
  out.reserve(s.size() * 3 / 4);
  std::uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    const int v = val(c);
    if (v < 0) continue;  // padding and line breaks
    acc = (acc << 6) | static_cast<std::uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<std::uint8_t>((acc >> bits) & 0xFF));
    }
  }
  return out;
}

bool executable(const std::string& p) { return !p.empty() && ::access(p.c_str(), X_OK) == 0 && !fs::is_directory(p); }

}  // namespace

nlohmann::json load_report_data(const std::string& jsonl_path, const std::string& truth_path) {
  json out = json::object();
  io::problem_list run_problems(jsonl_path);
  const io::run_output run = io::read_run_file(jsonl_path, run_problems);
  if (run.frames.empty() && run_problems.empty())
    run_problems.add(0, 0, "", "", "holds no frame lines; expected the JSON Lines output of earshot run");
  // The run's and the truth's problems are reported together.
  std::vector<diagnostic> all = run_problems.take();
  out["truth_file"] = truth_path.empty() ? json(nullptr) : json(truth_path);
  out["truth"] = nullptr;
  if (!truth_path.empty()) {
    io::problem_list truth_problems(truth_path);
    const io::truth t = io::read_truth_file(truth_path, truth_problems);
    if (truth_problems.empty())
      out["truth"] = truth_json(t);
    else
      for (diagnostic& d : truth_problems.take()) all.push_back(std::move(d));
  }
  if (!all.empty()) throw input_error(std::move(all));
  run_json(jsonl_path, run, out);
  return out;
}

std::string report_html(const nlohmann::json& data, std::string_view page_template, std::string_view script) {
  std::string d = data.dump(-1, ' ', false, json::error_handler_t::replace);
  // "<" only occurs inside JSON strings, where \u003c means the same: the data cannot close its script element.
  replace_all(d, "<", "\\u003c");
  std::string title = "earshot plot: " + data.value("run", std::string("run"));
  std::string page(page_template);
  replace_all(page, "{{EARSHOT_PLOT_TITLE}}", html_escape(title));
  // The script and the data go in last, so their text is never searched for placeholders.
  const std::string data_mark = "{{EARSHOT_PLOT_DATA}}", script_mark = "{{EARSHOT_PLOT_SCRIPT}}";
  const std::size_t kd = page.find(data_mark);
  if (kd != std::string::npos) page.replace(kd, data_mark.size(), d);
  const std::size_t ks = page.find(script_mark, kd == std::string::npos ? 0 : kd + d.size());
  if (ks != std::string::npos) page.replace(ks, script_mark.size(), script);
  return page;
}

std::string find_chromium() {
  if (const char* env = std::getenv("EARSHOT_CHROMIUM"); env && *env) return executable(env) ? env : "";
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  for (const char* name : {"chromium", "chromium-browser"}) {
    std::size_t start = 0;
    while (start <= dirs.size()) {
      const std::size_t end = std::min(dirs.find(':', start), dirs.size());
      const std::string dir = dirs.substr(start, end - start);
      const std::string cand = (dir.empty() ? "." : dir) + "/" + name;
      if (executable(cand)) return cand;
      start = end + 1;
    }
  }
  return "";
}

std::vector<std::string> write_pngs(const std::string& html_path, const std::string& dir, double timeout_s) {
  const std::string chromium = find_chromium();
  if (chromium.empty())
    throw runtime_failure(
        "cannot write PNG files: no headless Chromium found (looked for $EARSHOT_CHROMIUM, then chromium and "
        "chromium-browser on PATH); install Debian's chromium (apt-get install chromium, or scripts/setup.sh full)");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    throw runtime_failure("cannot create the PNG directory " + dir + ": " + ec.message());
  char tmpl[] = "/tmp/earshot-plot-XXXXXX";
  if (!::mkdtemp(tmpl))
    throw runtime_failure(std::string("cannot create a temporary directory: ") + std::strerror(errno));
  const std::string profile = tmpl;
  const std::string err_path = profile + "/chromium.stderr";
  // Flags from docs/viewer.md: a fresh profile, no sandbox (root in containers), software rendering.
  std::vector<std::string> args = {chromium,
                                   "--headless=new",
                                   "--no-sandbox",
                                   "--disable-dev-shm-usage",
                                   "--enable-unsafe-swiftshader",
                                   "--use-angle=swiftshader",
                                   "--no-first-run",
                                   "--disable-extensions",
                                   "--user-data-dir=" + profile + "/profile",
                                   "--dump-dom",
                                   file_url(html_path) + "#png"};
  int out_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) {
    fs::remove_all(profile, ec);
    throw runtime_failure(std::string("cannot create a pipe: ") + std::strerror(errno));
  }
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    fs::remove_all(profile, ec);
    throw runtime_failure(std::string("cannot start chromium: ") + std::strerror(errno));
  }
  if (pid == 0) {
    ::dup2(out_pipe[1], STDOUT_FILENO);
    const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (err >= 0) ::dup2(err, STDERR_FILENO);
    const int nul = ::open("/dev/null", O_RDONLY);
    if (nul >= 0) ::dup2(nul, STDIN_FILENO);
    ::setpgid(0, 0);  // its own process group, so the whole browser can be stopped on a timeout
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    _exit(127);
  }
  ::close(out_pipe[1]);
  std::string dom;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  bool timed_out = false;
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd pfd{out_pipe[0], POLLIN, 0};
    const int r = ::poll(&pfd, 1, static_cast<int>(std::min<long long>(left.count(), 1000)));
    if (r < 0 && errno != EINTR) break;
    if (r <= 0) continue;
    char buf[65536];
    const ssize_t n = ::read(out_pipe[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    dom.append(buf, static_cast<std::size_t>(n));
  }
  ::close(out_pipe[0]);
  if (timed_out) ::kill(-pid, SIGKILL);
  int status = 0;
  // After stdout closed the browser exits within moments; stop it if it lingers.
  for (int i = 0; i < 100; ++i) {
    if (::waitpid(pid, &status, WNOHANG) == pid) break;
    if (i == 99) {
      ::kill(-pid, SIGKILL);
      ::waitpid(pid, &status, 0);
    }
    ::usleep(50000);
  }
  std::string err_text;
  {
    std::ifstream e(err_path);
    std::ostringstream ss;
    ss << e.rdbuf();
    err_text = ss.str();
    if (err_text.size() > 800) err_text = "..." + err_text.substr(err_text.size() - 800);
  }
  fs::remove_all(profile, ec);
  if (timed_out)
    throw runtime_failure("chromium (" + chromium + ") did not render " + html_path + " within " +
                          std::to_string(static_cast<int>(timeout_s)) + " s");
  std::vector<std::string> written;
  const std::string mark = "EARSHOT_PNG ";
  bool done = dom.find("EARSHOT_PNG_DONE") != std::string::npos;
  for (std::size_t k = dom.find(mark); k != std::string::npos; k = dom.find(mark, k + mark.size())) {
    const std::size_t name_start = k + mark.size();
    const std::size_t sp = dom.find(' ', name_start);
    if (sp == std::string::npos) break;
    const std::string name = dom.substr(name_start, sp - name_start);
    bool safe = !name.empty();
    for (char c : name)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) safe = false;
    const std::string prefix = "data:image/png;base64,";
    if (!safe || dom.compare(sp + 1, prefix.size(), prefix) != 0) continue;
    const std::size_t b = sp + 1 + prefix.size();
    const std::size_t e = dom.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/=", b);
    const std::vector<std::uint8_t> png =
        base64_decode(std::string_view(dom).substr(b, (e == std::string::npos ? dom.size() : e) - b));
    const std::string file = (fs::path(dir) / (name + ".png")).string();
    std::ofstream f(file, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
    f.close();
    if (!f) throw runtime_failure("cannot write " + file);
    written.push_back(file);
  }
  if (!done || written.empty()) {
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    throw runtime_failure("chromium (" + chromium + ") rendered no figures from " + html_path + " (exit status " +
                          std::to_string(code) + ")" + (err_text.empty() ? "" : "; its stderr ends: " + err_text));
  }
  return written;
}

}  // namespace earshot::plot
