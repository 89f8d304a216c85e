// SPDX-License-Identifier: MIT
// The scene suite (eval/suite.hpp): render, run and score every scene for every array, and one table.
#include "earshot/eval/suite.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>

#include "earshot/core/error.hpp"
#include "earshot/io/json_lines.hpp"
#include "earshot/io/run_reader.hpp"
#include "earshot/run/runner.hpp"
#include "earshot/sim/scene.hpp"
#include "text.hpp"

namespace earshot::eval {

namespace {

using nlohmann::json;
namespace fs = std::filesystem;

using text::fmt;
using text::pad_left;
using text::pad_right;

/// A temporary folder removed at scope exit, or a given one that is kept.
class work_folder {
 public:
  explicit work_folder(const std::string& given) {
    if (!given.empty()) {
      path_ = given;
      std::error_code ec;
      fs::create_directories(path_, ec);
      if (ec) throw runtime_failure("cannot create the folder " + path_ + ": " + ec.message());
      return;
    }
    std::string pattern = (fs::temp_directory_path() / "earshot-suite-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw runtime_failure("cannot create a temporary folder in " + fs::temp_directory_path().string());
    path_ = pattern;
    owned_ = true;
  }
  ~work_folder() {
    if (!owned_) return;
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  work_folder(const work_folder&) = delete;
  work_folder& operator=(const work_folder&) = delete;
  std::string file(const std::string& name) const { return (fs::path(path_) / name).string(); }

 private:
  std::string path_;
  bool owned_ = false;
};

/// "RT60 0.5 s, SNR 20 dB, 1 talker (tts), fan 6.0 dB below" from a truth.
std::string describe(const json& truth) {
  std::string s;
  const json& room = truth.value("room", json());
  s += room.is_object() ? "RT60 " + fmt("%.1f", room.value("rt60", 0.0)) + " s" : std::string("free field");
  const json& snr = truth.value("snr_db", json());
  s += snr.is_number() ? ", SNR " + fmt("%g", snr.get<double>()) + " dB" : std::string(", no sensor noise");
  const json& sources = truth.value("sources", json::array());
  std::set<std::string> kinds;
  double talker_db = 0.0;
  for (const auto& src : sources) {
    kinds.insert(src.value("signal", "?"));
    talker_db += std::pow(10.0, src.value("mic_level_db", -300.0) / 10.0);
  }
  talker_db = sources.empty() ? -300.0 : 10.0 * std::log10(talker_db / static_cast<double>(sources.size()));
  std::string kind_list;
  for (const auto& k : kinds) kind_list += (kind_list.empty() ? "" : "+") + k;
  if (sources.empty())
    s += ", no talker";
  else
    s += ", " + std::to_string(sources.size()) + (sources.size() == 1 ? " talker (" : " talkers (") + kind_list + ")";
  for (const auto& n : truth.value("noise_sources", json::array())) {
    const double level = n.value("mic_level_db", -300.0);
    s += ", " + n.value("signal", std::string("noise"));
    if (!sources.empty()) s += " " + fmt("%.1f", talker_db - level) + " dB below";
  }
  const json& diffuse = truth.value("diffuse_snr_db", json());
  if (diffuse.is_number()) s += ", diffuse noise " + fmt("%g", diffuse.get<double>()) + " dB";
  return s;
}

std::string stem(const std::string& path) { return fs::path(path).stem().string(); }

std::string cell(const json& v, const char* format, double scale = 1.0) {
  return v.is_number() ? fmt(format, scale * v.get<double>()) : std::string("-");
}

}  // namespace

bool planar_horizontal(const settings& s) {
  const auto mics = s.mics_array_frame();
  if (mics.size() < 2) return false;
  const auto [lo, hi] = std::minmax_element(mics.begin(), mics.end(), [](vec3 a, vec3 b) { return a.z < b.z; });
  return hi->z - lo->z < 1e-3;
}

std::vector<suite_row> run_suite(const std::string& dir, const std::vector<std::string>& config_paths,
                                 const suite_options& opt) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw input_error(diagnostic{dir, 0, 0, "--suite", dir, "not a folder; expected a folder of .scene files"});
  if (config_paths.empty())
    throw input_error(
        diagnostic{dir, 0, 0, "--config", "", "missing; the suite needs at least one --config (an array)"});
  std::vector<std::string> scene_files;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.is_regular_file() && entry.path().extension() == ".scene") scene_files.push_back(entry.path().string());
  std::sort(scene_files.begin(), scene_files.end());
  if (!opt.scenes.empty()) {
    std::vector<std::string> chosen;
    std::vector<diagnostic> problems;
    for (const auto& name : opt.scenes) {
      const auto it = std::find_if(scene_files.begin(), scene_files.end(), [&](const std::string& f) {
        return stem(f) == name || fs::path(f).filename() == name;
      });
      if (it == scene_files.end()) {
        std::string known;
        for (const auto& f : scene_files) known += (known.empty() ? "" : ", ") + stem(f);
        problems.push_back({dir, 0, 0, "--scene", name, "no such scene in the suite; expected one of: " + known});
      } else {
        chosen.push_back(*it);
      }
    }
    if (!problems.empty()) throw input_error(std::move(problems));
    scene_files = chosen;
  }
  if (scene_files.empty())
    throw input_error(
        diagnostic{dir, 0, 0, "--suite", dir, "holds no .scene files; expected scene files (docs/scene.md)"});

  // Every file is read before anything runs, so that every problem is reported at once.
  std::vector<sim::scene> scenes;
  std::vector<diagnostic> problems;
  for (const auto& f : scene_files) {
    try {
      scenes.push_back(sim::load_scene(f));
    } catch (const input_error& e) {
      problems.insert(problems.end(), e.problems().begin(), e.problems().end());
    }
  }
  std::vector<settings> arrays;
  for (const auto& c : config_paths) {
    try {
      arrays.push_back(load_settings(c));
    } catch (const input_error& e) {
      problems.insert(problems.end(), e.problems().begin(), e.problems().end());
    }
  }
  if (!problems.empty()) throw input_error(std::move(problems));

  work_folder work(opt.work_dir);
  std::vector<suite_row> rows;
  const int total = static_cast<int>(scenes.size() * arrays.size());
  int index = 0;
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    for (std::size_t a = 0; a < arrays.size(); ++a) {
      suite_row row;
      row.scene = stem(scene_files[i]);
      row.array = stem(config_paths[a]);
      if (opt.on_start) opt.on_start(row.scene, row.array, ++index, total);
      const std::string base = row.scene + "." + row.array;
      const std::string wav = work.file(base + ".wav"), truth_path = work.file(base + ".truth.json"),
                        out_path = work.file(base + ".jsonl");
      const auto t0 = std::chrono::steady_clock::now();
      const sim::rendering r = sim::render(scenes[i], arrays[a]);
      sim::write_audio(wav, r.interleaved, r.num_channels, r.sample_rate_hz);
      {
        std::ofstream t(truth_path);
        t << r.truth.dump(1) << "\n";
        if (!t) throw runtime_failure("cannot write " + truth_path);
      }
      const auto t1 = std::chrono::steady_clock::now();
      run_file(arrays[a], wav, out_path);
      const auto t2 = std::chrono::steady_clock::now();
      row.render_s = std::chrono::duration<double>(t1 - t0).count();
      row.run_s = std::chrono::duration<double>(t2 - t1).count();
      io::problem_list problems(out_path);
      const io::run_output run = io::read_run_file(out_path, problems);
      problems.throw_if_any();
      row.frames = run.frames.size();
      row.active_frames = static_cast<std::size_t>(
          std::count_if(run.frames.begin(), run.frames.end(), [](const io::frame_line& f) { return f.active; }));
      options eo;
      eo.radii_m = arrays[a].radii_m;
      eo.azimuth_only = planar_horizontal(arrays[a]);
      eo.truth_name = truth_path;
      row.result = evaluate(r.truth, run, eo);
      row.conditions = describe(r.truth);
      rows.push_back(std::move(row));
      if (opt.work_dir.empty()) {
        fs::remove(wav, ec);  // the audio is the bulk; keep nothing of a temporary run
        fs::remove(out_path, ec);
        fs::remove(truth_path, ec);
      }
    }
  }
  return rows;
}

std::string suite_table(const std::vector<suite_row>& rows) {
  std::size_t scene_w = 5, array_w = 5;
  for (const auto& r : rows) {
    scene_w = std::max(scene_w, r.scene.size());
    array_w = std::max(array_w, r.array.size());
  }
  std::string s = pad_right("scene", scene_w + 2) + pad_right("array", array_w + 2) + pad_right("mode", 8) +
                  pad_left("est med", 8) + pad_left("p90", 8) + pad_left("<=10 %", 8) + pad_left("detect %", 10) +
                  pad_left("active %", 10) + pad_left("tracked %", 11) + pad_left("tracks", 8) +
                  pad_left("unassigned", 12) + "  conditions\n";
  for (const auto& r : rows) {
    const json j = r.result.to_json();
    const json& e = j["estimate"];
    double tracked = 0.0;
    int n = 0;
    for (const auto& src : j["tracks"]["sources"])
      if (src["detection_rate"].is_number()) {
        tracked += src["detection_rate"].get<double>();
        ++n;
      }
    s += pad_right(r.scene, scene_w + 2) + pad_right(r.array, array_w + 2) + pad_right(r.result.mode, 8);
    s += pad_left(cell(e["median_deg"], "%.2f"), 8) + pad_left(cell(e["p90_deg"], "%.2f"), 8) +
         pad_left(cell(e["within_10_deg"], "%.1f", 100.0), 8) + pad_left(cell(j["detection_rate"], "%.1f", 100.0), 10);
    s += pad_left(
        r.frames > 0 ? fmt("%.1f", 100.0 * static_cast<double>(r.active_frames) / static_cast<double>(r.frames)) : "-",
        10);
    s += pad_left(n > 0 ? fmt("%.1f", 100.0 * tracked / n) : "-", 11);
    s += pad_left(std::to_string(r.result.tracks.distinct_tracks), 8) +
         pad_left(std::to_string(r.result.tracks.unassigned_tracks), 12);
    s += "  " + r.conditions + "\n";
  }
  return s;
}

nlohmann::json suite_json(const std::vector<suite_row>& rows) {
  json list = json::array();
  for (const auto& r : rows)
    list.push_back(
        {{"scene", r.scene},
         {"array", r.array},
         {"conditions", r.conditions},
         {"mode", r.result.mode},
         {"frames", r.frames},
         {"active_frames", r.active_frames},
         {"active_fraction",
          r.frames > 0 ? json(static_cast<double>(r.active_frames) / static_cast<double>(r.frames)) : json(nullptr)},
         {"render_s", r.render_s},
         {"run_s", r.run_s},
         {"report", r.result.to_json()}});
  return json{{"rows", std::move(list)}};
}

}  // namespace earshot::eval
