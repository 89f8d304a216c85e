// SPDX-License-Identifier: MIT
// `earshot plot` with real parts (issue 5): simulate -> run -> plot on a short scene, the page opened from
// file:// in a real headless Chromium (tests/viewer/plot_probe.mjs, playwright-core) with its own state read
// back; the --png figures decoded from their PNG headers; bad inputs and a missing Chromium.
// Artefacts (scene, run, report.html, screenshot, PNGs) go to <build>/test-artifacts/plot/.
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;

const std::string artifacts = fs::path(EARSHOT_BINARY).parent_path().string() + "/test-artifacts/plot";
const std::string source_dir = EARSHOT_SOURCE_DIR;
const std::string earshot = EARSHOT_BINARY;

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Runs a shell command; returns its exit code (-1 when it did not exit normally).
int sh(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// A 6 s scene hopping among three positions, simulated and run once with sector maps and once without.
struct scene_run {
  std::string truth, jsonl, jsonl_plain;
};

const scene_run& the_run() {
  static scene_run r = [] {
    fs::create_directories(artifacts);
    scene_run s;
    // ctest runs these tests as parallel processes: each makes the files under names of its own and renames
    // them into place (the contents are the same, bit for bit: fixed seed).
    const std::string base = artifacts + "/hop3", tmp = base + "." + std::to_string(::getpid());
    std::ofstream sc(tmp + ".scene");
    sc << "scene{\n  duration: 6\n  seed: 11\n  snr_db: 30\n  source_1{\n    signal: white\n    motion: hop\n"
          "    hop_s: 2\n    position_1{ azimuth: 60 elevation: 10 distance: 1.5 }\n"
          "    position_2{ azimuth: -120 elevation: 0 distance: 1.0 }\n"
          "    position_3{ azimuth: 170 elevation: 20 distance: 2.0 }\n  }\n}\n";
    sc.close();
    s.truth = base + ".truth.json";
    s.jsonl = base + ".jsonl";
    s.jsonl_plain = base + ".plain.jsonl";
    const std::string conf = source_dir + "/configs/roman.conf";
    EXPECT_EQ(sh(earshot + " simulate --config " + conf + " --scene " + tmp + ".scene --output " + tmp +
                 ".wav --truth " + tmp + ".truth.json 2>/dev/null"),
              0);
    EXPECT_EQ(sh(earshot + " run --config " + conf + " --input " + tmp + ".wav --output " + tmp +
                 ".jsonl --sector-maps --no-progress"),
              0);
    EXPECT_EQ(sh(earshot + " run --config " + conf + " --input " + tmp + ".wav --output " + tmp +
                 ".plain.jsonl --no-progress"),
              0);
    fs::rename(tmp + ".scene", base + ".scene");
    fs::rename(tmp + ".wav", base + ".wav");
    fs::rename(tmp + ".truth.json", s.truth);
    fs::rename(tmp + ".jsonl", s.jsonl);
    fs::rename(tmp + ".plain.jsonl", s.jsonl_plain);
    return s;
  }();
  return r;
}

struct run_counts {
  std::size_t frames = 0, with_estimate = 0, track_points = 0, with_maps = 0;
};

run_counts count_run(const std::string& jsonl) {
  run_counts c;
  std::ifstream f(jsonl);
  std::string l;
  while (std::getline(f, l)) {
    const auto j = nlohmann::json::parse(l);
    if (j["type"] != "frame") continue;
    ++c.frames;
    if (!j["estimate"].is_null()) ++c.with_estimate;
    c.track_points += j["tracks"].size();
    if (j.contains("sector_maps")) ++c.with_maps;
  }
  return c;
}

std::size_t truth_positions(const std::string& truth) {
  const auto t = nlohmann::json::parse(read_text(truth));
  std::size_t n = 0;
  for (const auto& s : t["sources"]) n += s["positions"].size();
  return n;
}

TEST(plot, report_opens_in_chromium_with_every_point) {
  ASSERT_TRUE(fs::exists("/usr/bin/chromium")) << "chromium is missing: run scripts/setup.sh full";
  ASSERT_TRUE(fs::exists(source_dir + "/viewer/node_modules/playwright-core"))
      << "viewer/node_modules is missing: run scripts/setup.sh (npm ci in viewer/)";
  const scene_run& r = the_run();
  const run_counts c = count_run(r.jsonl);
  ASSERT_GT(c.with_estimate, 50u);
  ASSERT_LT(c.with_estimate, c.frames) << "the first frames have a null estimate, and are skipped";
  ASSERT_GT(c.track_points, 0u);
  const std::size_t truth_n = truth_positions(r.truth);
  const std::string html = artifacts + "/report.html", shot = artifacts + "/report.png";
  fs::remove(html);
  ASSERT_EQ(sh(earshot + " plot " + r.jsonl + " --truth " + r.truth + " --output " + html + " 2>/dev/null"), 0);
  const std::string page = read_text(html);
  EXPECT_EQ(page.find("NaN"), std::string::npos) << "no NaN in the page";
  EXPECT_EQ(page.find("<script src"), std::string::npos) << "every script inline";
  EXPECT_EQ(page.find("<link rel=\"stylesheet\""), std::string::npos) << "the style inline";
  const std::string out = artifacts + "/plot_probe.json";
  const std::string cmd = "node " + source_dir + "/tests/viewer/plot_probe.mjs " + html + " " + shot + " > " + out +
                          " 2>" + artifacts + "/plot_probe.stderr";
  const int rc = sh(cmd);
  const std::string text = read_text(out);
  ASSERT_EQ(rc, 0) << cmd << "\n" << text << read_text(artifacts + "/plot_probe.stderr");
  const auto j = nlohmann::json::parse(text);
  ASSERT_TRUE(j["ok"].get<bool>()) << text;
  EXPECT_TRUE(j["console_errors"].empty()) << j["console_errors"].dump();
  EXPECT_TRUE(j["page_errors"].empty()) << j["page_errors"].dump();
  EXPECT_TRUE(j["requests"].empty()) << "the page loads nothing from outside: " << j["requests"].dump();
  EXPECT_FALSE(j["html_has_nan"].get<bool>());
  const auto& st = j["state"];
  EXPECT_TRUE(st["errors"].empty()) << st["errors"].dump();
  const auto& n = st["counts"];
  std::printf("plot: %zu frames, %zu with an estimate, %zu truth positions, %zu track points; page: %s\n", c.frames,
              c.with_estimate, truth_n, c.track_points, n.dump().c_str());
  EXPECT_EQ(n["frames"].get<std::size_t>(), c.frames);
  EXPECT_EQ(n["estimate_points"].get<std::size_t>(), c.with_estimate) << "Fig. 7: one point per non-null estimate";
  EXPECT_EQ(st["figures"]["fig8_xyz"]["points"].get<std::size_t>(), c.with_estimate);
  EXPECT_EQ(st["figures"]["fig8_direction"]["points"].get<std::size_t>(), c.with_estimate);
  EXPECT_EQ(n["truth_points"].get<std::size_t>(), truth_n);
  EXPECT_EQ(n["truth_points_drawn"].get<std::size_t>(), truth_n) << "every truth position on Fig. 8";
  EXPECT_EQ(n["track_points"].get<std::size_t>(), c.track_points);
  EXPECT_EQ(n["sector_map_frames"].get<std::size_t>(), c.with_maps);
  EXPECT_EQ(c.with_maps, c.frames);
  for (const char* id : {"fig7_trajectory", "fig8_xyz", "fig8_direction", "tracks", "sector_maps"}) {
    ASSERT_TRUE(st["figures"].contains(id)) << id;
    EXPECT_GT(st["figures"][id]["ink"].get<double>(), 0.01) << id << " is not blank";
  }
  // The drag turned the 3-D view, and it still draws every point.
  EXPECT_NE(j["after"]["figures"]["fig7_trajectory"]["view"], st["figures"]["fig7_trajectory"]["view"]);
  EXPECT_EQ(j["after"]["figures"]["fig7_trajectory"]["points"].get<std::size_t>(), c.with_estimate);
  EXPECT_GT(fs::file_size(shot), 20000u) << "screenshot " << shot;
}

// PNG: the signature and the IHDR chunk's size.
struct png_info {
  bool signature = false;
  std::uint32_t width = 0, height = 0;
  std::size_t bytes = 0;
};

png_info inspect_png(const std::string& path) {
  png_info p;
  const std::string d = read_text(path);
  p.bytes = d.size();
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  p.signature = d.size() > 33 && std::equal(sig, sig + 8, reinterpret_cast<const unsigned char*>(d.data())) &&
                d.compare(12, 4, "IHDR") == 0;
  if (!p.signature) return p;
  auto be32 = [&](std::size_t o) {
    return (std::uint32_t(std::uint8_t(d[o])) << 24) | (std::uint32_t(std::uint8_t(d[o + 1])) << 16) |
           (std::uint32_t(std::uint8_t(d[o + 2])) << 8) | std::uint32_t(std::uint8_t(d[o + 3]));
  };
  p.width = be32(16);
  p.height = be32(20);
  return p;
}

TEST(plot, png_figures_decode_and_are_not_blank) {
  ASSERT_TRUE(fs::exists("/usr/bin/chromium")) << "chromium is missing: run scripts/setup.sh full";
  const scene_run& r = the_run();
  const std::string dir = artifacts + "/png";
  fs::remove_all(dir);
  ASSERT_EQ(sh(earshot + " plot " + r.jsonl + " --truth " + r.truth + " --output " + artifacts +
               "/report_png.html --png " + dir + " 2>" + artifacts + "/png.stderr"),
            0)
      << read_text(artifacts + "/png.stderr");
  std::string files;
  for (const char* name : {"fig7_trajectory", "fig8_xyz", "fig8_direction", "tracks", "sector_maps"}) {
    const std::string f = dir + "/" + name + ".png";
    ASSERT_TRUE(fs::exists(f)) << f;
    const png_info p = inspect_png(f);
    std::printf("%s: %u x %u, %zu bytes\n", name, p.width, p.height, p.bytes);
    EXPECT_TRUE(p.signature) << f;
    EXPECT_EQ(p.width, 960u) << f;
    EXPECT_GT(p.height, 400u) << f;
    // Chromium's PNG encoder compresses lightly: measured here, a white 960 x 500 canvas is 11.4 KB and one with
    // two empty panel frames and tick labels 13.6 KB (every byte value occurs in both, so counting distinct bytes
    // says nothing). The drawn figures are 48-80 KB. The pixels are checked below.
    EXPECT_GT(p.bytes, 20000u) << f;
    files += " " + f;
  }
  // Decoded by the browser: the share of pixels that are not white (the page's own check, "ink", gives 0.025 for
  // Fig. 7, which is mostly white space, and 0.05-0.7 for the others).
  const std::string out = artifacts + "/png_ink.json";
  ASSERT_EQ(sh("node " + source_dir + "/tests/viewer/plot_probe.mjs --png-ink" + files + " > " + out + " 2>/dev/null"), 0)
      << read_text(out);
  const auto ink = nlohmann::json::parse(read_text(out));
  ASSERT_TRUE(ink["ok"].get<bool>()) << ink.dump();
  for (const auto& [f, v] : ink["png"].items()) {
    std::printf("%s: decoded %s, %d x %d, ink %.4f\n", f.c_str(), v["decoded"].dump().c_str(), v.value("width", 0),
                v.value("height", 0), v.value("ink", 0.0));
    ASSERT_TRUE(v["decoded"].get<bool>()) << f << " " << v.dump();
    EXPECT_EQ(v["width"].get<int>(), 960) << f;
    EXPECT_GT(v["ink"].get<double>(), 0.01) << f << " is blank";
  }
  // Without sector maps (a run without --sector-maps) and without truth: no sector map figure.
  const std::string dir2 = artifacts + "/png_plain";
  fs::remove_all(dir2);
  ASSERT_EQ(sh(earshot + " plot " + r.jsonl_plain + " --png " + dir2 + " 2>/dev/null"), 0);
  EXPECT_TRUE(fs::exists(dir2 + "/report.html")) << "the page goes next to the PNGs without --output";
  EXPECT_TRUE(fs::exists(dir2 + "/fig7_trajectory.png"));
  EXPECT_TRUE(fs::exists(dir2 + "/tracks.png"));
  EXPECT_FALSE(fs::exists(dir2 + "/sector_maps.png"));
}

TEST(plot, missing_chromium_is_a_clear_failure) {
  const scene_run& r = the_run();
  const std::string err = artifacts + "/nochromium.stderr";
  // No chromium: neither at $EARSHOT_CHROMIUM nor on PATH.
  EXPECT_EQ(sh("PATH=/nonexistent EARSHOT_CHROMIUM= " + earshot + " plot " + r.jsonl + " --output " + artifacts +
               "/nochromium.html --png " + artifacts + "/nochromium 2>" + err),
            1);
  const std::string text = read_text(err);
  EXPECT_NE(text.find("chromium"), std::string::npos) << text;
  EXPECT_NE(text.find("install"), std::string::npos) << text;
  EXPECT_EQ(sh("EARSHOT_CHROMIUM=/nonexistent/chromium " + earshot + " plot " + r.jsonl + " --output " + artifacts +
               "/nochromium.html --png " + artifacts + "/nochromium 2>" + err),
            1);
}

// Runs `earshot plot` on a file with the given text; returns the exit code and stderr.
std::pair<int, std::string> plot_text(const std::string& name, const std::string& jsonl, const std::string& truth = "") {
  fs::create_directories(artifacts + "/bad");
  const std::string f = artifacts + "/bad/" + name + ".jsonl", err = artifacts + "/bad/" + name + ".stderr";
  std::ofstream(f) << jsonl;
  std::string cmd = earshot + " plot " + f + " --output " + artifacts + "/bad/" + name + ".html";
  if (!truth.empty()) {
    std::ofstream(artifacts + "/bad/" + name + ".truth.json") << truth;
    cmd += " --truth " + artifacts + "/bad/" + name + ".truth.json";
  }
  const int rc = sh(cmd + " 2>" + err);
  return {rc, read_text(err)};
}

TEST(plot, bad_input_names_file_line_field_value_and_expectation) {
  const std::string good =
      R"({"type":"frame","frame":0,"t":0.04,"active":true,"peak":{"x":1,"y":0,"z":0,"energy":0.3},"estimate":null,"tracks":[]})";
  const std::string est =
      R"({"type":"frame","frame":1,"t":0.09,"active":true,"peak":null,"estimate":{"x":1,"y":0.5,"z":0.1},"tracks":[]})";
  {
    const auto [rc, err] = plot_text("ok", good + "\n" + est + "\n");
    EXPECT_EQ(rc, 0) << err;
  }
  {
    const auto [rc, err] = plot_text("syntax", good + "\n" + est + "\n{\"type\": \"frame\", oops}\n");
    EXPECT_EQ(rc, 2);
    EXPECT_NE(err.find("syntax.jsonl:3:"), std::string::npos) << err;
    EXPECT_NE(err.find("not valid JSON"), std::string::npos) << err;
    EXPECT_NE(err.find("expected one JSON object per line"), std::string::npos) << err;
  }
  {
    std::string bad = est;
    bad.replace(bad.find("\"x\":1"), 5, "\"x\":\"abc\"");
    const auto [rc, err] = plot_text("field", good + "\n" + bad + "\n");
    EXPECT_EQ(rc, 2);
    EXPECT_NE(err.find("field.jsonl:2: estimate.x = \"abc\": expected a finite number"), std::string::npos) << err;
  }
  {
    std::string bad = good;
    bad.replace(bad.find("\"t\":0.04"), 8, "\"t\":1e999");  // parses as infinity
    const auto [rc, err] = plot_text("infinite", bad + "\n");
    EXPECT_EQ(rc, 2);
    EXPECT_NE(err.find("infinite.jsonl:1: "), std::string::npos) << err;
    EXPECT_NE(err.find("number overflow parsing '1e999'"), std::string::npos) << err;
    EXPECT_NE(err.find("expected finite numbers"), std::string::npos) << err;
  }
  {
    const auto [rc, err] = plot_text("tracks", est.substr(0, est.size() - 12) + R"("tracks":[{"id":"a","x":1,"y":0,"z":0}]})" + "\n");
    EXPECT_EQ(rc, 2);
    EXPECT_NE(err.find("tracks.jsonl:1: tracks[0].id = \"a\": expected a whole number"), std::string::npos) << err;
  }
  {
    const auto [rc, err] = plot_text("maps", est.substr(0, est.size() - 1) +
                                                 R"(,"sector_maps":[{"height":0,"values":[[0.1,2.0]]}]})" + "\n");
    EXPECT_EQ(rc, 2);
    EXPECT_NE(err.find("maps.jsonl:1: sector_maps[0].values[0][1] = 2.0: expected a number in [0, 1]"),
              std::string::npos)
        << err;
  }
  {
    const auto [rc, err] = plot_text("noframes", R"({"type":"stats","frames":0})" "\n");
    EXPECT_EQ(rc, 2);
    EXPECT_NE(err.find("holds no frame lines"), std::string::npos) << err;
  }
  {
    const auto [rc, err] = plot_text(
        "truth", good + "\n" + est + "\n",
        R"({"sources":[{"id":1,"positions":[{"t":0,"x":1,"y":0,"z":0},{"t":0.01,"x":1,"y":null,"z":0}],"changes":[],"active":[[0,1]]}]})");
    EXPECT_EQ(rc, 2);
    EXPECT_NE(err.find("truth.truth.json: sources[0].positions[1].y = null: expected a finite number"),
              std::string::npos)
        << err;
  }
  {
    const auto [rc, err] = plot_text("truthsyntax", good + "\n", "{\n \"sources\": [\n  {,\n");
    EXPECT_EQ(rc, 2);
    EXPECT_NE(err.find("truthsyntax.truth.json:3:"), std::string::npos) << err;
  }
  {
    const std::string err = artifacts + "/bad/missing.stderr";
    EXPECT_EQ(sh(earshot + " plot " + artifacts + "/bad/no-such-file.jsonl --output " + artifacts +
                 "/bad/x.html 2>" + err),
              2);
    EXPECT_NE(read_text(err).find("no-such-file.jsonl: cannot open"), std::string::npos) << read_text(err);
  }
  EXPECT_EQ(sh(earshot + " plot " + artifacts + "/bad/ok.jsonl 2>/dev/null"), 2) << "--output or --png is needed";
  const std::string help = artifacts + "/bad/help.txt";
  EXPECT_EQ(sh(earshot + " plot --help >" + help), 0);
  for (const char* opt : {"--truth", "--output", "--png"})
    EXPECT_NE(read_text(help).find(opt), std::string::npos) << opt << " in\n" << read_text(help);
}

}  // namespace
