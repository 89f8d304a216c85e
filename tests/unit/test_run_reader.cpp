// SPDX-License-Identifier: MIT
// Unit tests of io/run_reader: good run lines and truths into structs; each kind of bad field reported with its
// file, line, key and expectation; the cap of the problem list; JSON syntax errors as FILE:LINE:COL; very deep
// nesting rejected before the parser.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "earshot/io/run_reader.hpp"

namespace {

namespace io = earshot::io;
using earshot::diagnostic;

struct read_result {
  io::run_output run;
  std::vector<diagnostic> problems;
  std::size_t count = 0;
};

read_result read(const std::string& text) {
  std::istringstream in(text);
  io::problem_list p("run.jsonl");
  read_result r;
  r.run = io::read_run(in, p);
  r.count = p.count();
  r.problems = p.take();
  return r;
}

std::string all_text(const std::vector<diagnostic>& ps) {
  std::string s;
  for (const auto& d : ps) s += d.to_string() + "\n";
  return s;
}

const std::string frame0 =
    R"({"type":"frame","frame":0,"t":0.04,"active":true,"activity":0.9,)"
    R"("peak":{"x":1,"y":0,"z":0,"azimuth":0,"elevation":0,"distance":1,"energy":0.5,"snr":3},)"
    R"("refined":{"x":0,"y":2,"z":0,"energy":0.25},"estimate":null,)"
    R"("tracks":[{"id":3,"x":0,"y":0,"z":1.5,"vx":0,"vy":0,"vz":0,"activity":1}],)"
    R"("sector_maps":[{"height":0,"values":[[0.1,0.2],[0.3,0.4],[0.5,0.6]]},{"height":0.5,"values":[[0,0],[1,1],[0,1]]}]})";
const std::string frame1 = R"({"type":"frame","frame":1,"t":0.09,"active":false,"peak":null,)"
                           R"("estimate":{"azimuth":90,"elevation":0},"tracks":[]})";

TEST(run_reader, good_lines_become_structs) {
  const std::string text = frame0 + "\n\n" + frame1 + "\r\n" +
                           R"({"type":"stats","frames":2,"xruns":0})"
                           "\n" +
                           R"({"type":"error","message":"capture stopped"})"
                           "\n" +
                           R"({"type":"something_new","x":[1]})"
                           "\n" +
                           R"({"type":"end","frames":2,"hop_s":0.05,"frame_s":0.085,"average_n":0})"
                           "\n";
  const read_result r = read(text);
  ASSERT_TRUE(r.problems.empty()) << all_text(r.problems);
  ASSERT_EQ(r.run.frames.size(), 2u);
  const io::frame_line& f = r.run.frames[0];
  EXPECT_EQ(f.line, 1);
  EXPECT_EQ(f.frame, 0);
  EXPECT_DOUBLE_EQ(f.t_s, 0.04);
  EXPECT_TRUE(f.active);
  ASSERT_TRUE(f.peak);
  EXPECT_DOUBLE_EQ(f.peak->p.x, 1.0);
  EXPECT_EQ(f.peak->energy, 0.5);
  ASSERT_TRUE(f.refined);
  EXPECT_NEAR(f.refined->azimuth_deg, 90.0, 1e-9) << "computed when not written";
  EXPECT_NEAR(f.refined->distance_m, 2.0, 1e-12);
  EXPECT_FALSE(f.estimate);
  ASSERT_EQ(f.tracks.size(), 1u);
  EXPECT_EQ(f.tracks[0].id, 3);
  EXPECT_NEAR(f.tracks[0].at.elevation_deg, 90.0, 1e-9);
  EXPECT_FALSE(f.tracks[0].at.energy);
  ASSERT_EQ(f.sector_maps.size(), 2u);
  EXPECT_DOUBLE_EQ(f.sector_maps[1].height_m, 0.5);
  ASSERT_EQ(f.sector_maps[0].values.size(), 3u);
  EXPECT_DOUBLE_EQ(f.sector_maps[0].values[2][1], 0.6);

  const io::frame_line& g = r.run.frames[1];
  EXPECT_EQ(g.line, 3) << "blank lines are counted";
  EXPECT_FALSE(g.peak);
  ASSERT_TRUE(g.estimate) << "azimuth and elevation alone are a position, 1 m away";
  EXPECT_NEAR(g.estimate->p.y, 1.0, 1e-12);
  EXPECT_NEAR(g.estimate->p.x, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(g.estimate->distance_m, 1.0);
  EXPECT_TRUE(g.sector_maps.empty());

  ASSERT_EQ(r.run.stats.size(), 1u);
  EXPECT_EQ(r.run.stats[0].line, 4);
  EXPECT_EQ(r.run.stats[0].fields["frames"], 2);
  ASSERT_EQ(r.run.errors.size(), 1u);
  EXPECT_EQ(r.run.errors[0].message, "capture stopped");
  EXPECT_EQ(r.run.end.hop_s, 0.05);
  EXPECT_EQ(r.run.end.frame_s, 0.085);
  EXPECT_EQ(r.run.end.average_n, 0.0);
}

// The single problem of a one-line run, as text.
std::string problem_of(const std::string& line) {
  const read_result r = read(line + "\n");
  EXPECT_EQ(r.problems.size(), 1u) << line << "\n" << all_text(r.problems);
  EXPECT_TRUE(r.run.frames.empty()) << "a frame with a problem is left out";
  return r.problems.empty() ? "" : r.problems[0].to_string();
}

TEST(run_reader, each_kind_of_bad_field_names_line_key_value_and_expectation) {
  const std::string head = R"({"type":"frame","t":1,"active":true,)";
  EXPECT_EQ(problem_of(R"({"type":"frame","t":"a","active":true})"),
            "run.jsonl:1: t = \"a\": expected a finite number (the frame centre, s)");
  EXPECT_EQ(problem_of(R"({"type":"frame","t":1})"), "run.jsonl:1: active: missing; expected true or false");
  EXPECT_EQ(problem_of(head + R"("frame":1.5})"), "run.jsonl:1: frame = 1.5: expected a whole number (the hop index)");
  EXPECT_EQ(problem_of(head + R"("peak":[1,2,3]})"),
            "run.jsonl:1: peak = [1,2,3]: expected null or an object with numbers x, y, z (m) or azimuth, elevation "
            "(degrees)");
  EXPECT_EQ(problem_of(head + R"("peak":{"x":1}})"),
            "run.jsonl:1: peak = {\"x\":1}: lacks a position; expected null or an object with numbers x, y, z (m) or "
            "azimuth, elevation (degrees)");
  EXPECT_EQ(problem_of(head + R"("estimate":{"x":"abc","y":0,"z":0}})"),
            "run.jsonl:1: estimate.x = \"abc\": expected a finite number");
  EXPECT_EQ(problem_of(head + R"("peak":{"x":1,"y":0,"z":0,"energy":null}})"),
            "run.jsonl:1: peak.energy = null: expected a finite number");
  EXPECT_EQ(problem_of(head + R"("tracks":{}})"), "run.jsonl:1: tracks = {}: expected an array of tracks");
  EXPECT_EQ(problem_of(head + R"("tracks":[{"id":"a","x":1,"y":0,"z":0}]})"),
            "run.jsonl:1: tracks[0].id = \"a\": expected a whole number");
  EXPECT_EQ(problem_of(head + R"("sector_maps":[{"height":0,"values":[[0.1,2.0]]}]})"),
            "run.jsonl:1: sector_maps[0].values[0][1] = 2.0: expected a number in [0, 1]");
  EXPECT_EQ(problem_of(head + R"("sector_maps":[]})"),
            "run.jsonl:1: sector_maps = []: expected a non-empty array of height layers");
  EXPECT_EQ(problem_of(head + R"("sector_maps":[{"height":0,"values":[[0.1],[0.1,0.2]]}]})"),
            "run.jsonl:1: sector_maps[0].values[1]: has 2 distance fields; expected 1");
  EXPECT_EQ(problem_of(R"({"type":"end","hop_s":-1})"), "run.jsonl:1: hop_s = -1: expected a positive number");
  EXPECT_EQ(problem_of(R"({"type":"end","average_n":"x"})"), "run.jsonl:1: average_n = \"x\": expected a number >= 0");
  EXPECT_EQ(problem_of(R"({"frame":1})"), "run.jsonl:1: type: missing; expected a string (frame, stats, end or error)");
  EXPECT_EQ(problem_of("[1,2]"), "run.jsonl:1: '[1,2]': expected a JSON object with a string \"type\"");
  const std::string overflow = problem_of(R"({"type":"frame","t":1e999,"active":true})");
  EXPECT_NE(overflow.find("run.jsonl:1: "), std::string::npos) << overflow;
  EXPECT_NE(overflow.find("number overflow parsing '1e999'"), std::string::npos) << overflow;
  EXPECT_NE(overflow.find("expected finite numbers"), std::string::npos) << overflow;
}

TEST(run_reader, sector_maps_keep_the_shape_of_their_first_line) {
  const std::string a = R"({"type":"frame","t":1,"active":true,"sector_maps":[{"height":0,"values":[[0.1],[0.2]]}]})";
  const std::string b = R"({"type":"frame","t":2,"active":true,"sector_maps":[{"height":0,"values":[[0.1]]}]})";
  const std::string c =
      R"({"type":"frame","t":3,"active":true,"sector_maps":[{"height":0,"values":[[0.1],[0.2]]},{"height":1,"values":[[0.1],[0.2]]}]})";
  const read_result r = read(a + "\n" + b + "\n" + c + "\n" + a + "\n");
  ASSERT_EQ(r.problems.size(), 2u) << all_text(r.problems);
  EXPECT_EQ(r.problems[0].to_string(), "run.jsonl:2: sector_maps[0].values: has 1 sectors; expected 2 as on line 1");
  EXPECT_EQ(r.problems[1].to_string(), "run.jsonl:3: sector_maps: has 2 layers; expected 1 as on line 1");
  EXPECT_EQ(r.run.frames.size(), 2u);
}

TEST(run_reader, json_syntax_error_is_reported_as_file_line_column) {
  const read_result r = read(frame1 + "\n" + frame1 + "\n" + R"({"type": "frame", oops})" + "\n");
  ASSERT_EQ(r.problems.size(), 1u) << all_text(r.problems);
  const diagnostic& d = r.problems[0];
  EXPECT_EQ(d.line, 3);
  EXPECT_EQ(d.column, 19) << "the column of the 'o' of oops";
  EXPECT_EQ(d.to_string().rfind("run.jsonl:3:19: '{\"type\": \"frame\", oops}': not valid JSON (", 0), 0u)
      << d.to_string();
  EXPECT_NE(d.message.find("expected one JSON object per line"), std::string::npos) << d.message;
  EXPECT_EQ(r.run.frames.size(), 2u);
}

TEST(run_reader, the_problem_list_keeps_20_and_counts_the_rest) {
  std::string text;
  for (int i = 0; i < 30; ++i)
    text += R"({"type":"frame","t":1})"
            "\n";
  const read_result r = read(text);
  EXPECT_EQ(r.count, 30u);
  ASSERT_EQ(r.problems.size(), io::problem_list::max_kept + 1);
  EXPECT_EQ(r.problems[19].line, 20);
  EXPECT_EQ(r.problems[20].to_string(), "run.jsonl: ... and 10 more problems");
  io::problem_list p("f");
  p.add(1, 2, "k", std::string(100, 'v'), "m");
  EXPECT_EQ(p.take()[0].value, std::string(earshot::diagnostics::max_value_chars - 3, 'v') + "...")
      << "values are shortened";
  EXPECT_TRUE(p.empty());
  EXPECT_NO_THROW(p.throw_if_any());
  p.add(0, "", nullptr, "m");
  EXPECT_THROW(p.throw_if_any(), earshot::input_error);
}

TEST(run_reader, very_deep_nesting_is_rejected_before_the_parser) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  const std::string head = R"({"type":"frame","t":1,"active":true,"peak":)";
  const read_result r = read(frame1 + "\n" + head + deep + "}\n");
  ASSERT_EQ(r.problems.size(), 1u) << all_text(r.problems);
  EXPECT_EQ(r.problems[0].line, 2);
  EXPECT_EQ(r.problems[0].column, static_cast<int>(head.size()) + io::max_nesting) << "the first bracket too many";
  EXPECT_NE(r.problems[0].message.find("nested deeper than 64"), std::string::npos) << r.problems[0].message;
  EXPECT_EQ(r.problems[0].value.size(), earshot::diagnostics::max_value_chars);
  // max_nesting levels are fine (the line's object is one); brackets inside strings do not count.
  const std::string ok = R"({"type":"frame","t":1,"active":true,"x":)" + std::string(io::max_nesting - 1, '[') +
                         std::string(io::max_nesting - 1, ']') + R"(,"s":")" + std::string(1000, '[') + "\\\"[\"}";
  const read_result fine = read(ok + "\n");
  EXPECT_TRUE(fine.problems.empty()) << all_text(fine.problems);
  EXPECT_EQ(fine.run.frames.size(), 1u);
  const read_result over =
      read(R"({"x":)" + std::string(io::max_nesting, '[') + std::string(io::max_nesting, ']') + "}\n");
  EXPECT_EQ(over.problems.size(), 1u);
}

const std::string good_truth =
    R"({"duration":2.0,"mics":[{"x":0.1,"y":0,"z":0}],"sources":[)"
    R"({"id":7,"positions":[{"t":0,"x":1,"y":0,"z":0},{"t":1,"x":0,"y":1,"z":0}],"changes":[1.5,0.5],"active":[[0,1]]},)"
    R"({"positions":[{"t":0,"x":0,"y":0,"z":2}],"changes":[],"active":[]}]})";

std::vector<diagnostic> truth_problems(const nlohmann::json& j) {
  io::problem_list p("truth.json");
  io::read_truth(j, p);
  return p.take();
}

TEST(run_reader, good_truth_becomes_structs) {
  io::problem_list p("truth.json");
  const io::truth t = io::read_truth(nlohmann::json::parse(good_truth), p);
  ASSERT_TRUE(p.empty()) << all_text(p.take());
  EXPECT_EQ(t.duration_s, 2.0);
  ASSERT_EQ(t.mics_m.size(), 1u);
  EXPECT_DOUBLE_EQ(t.mics_m[0].x, 0.1);
  ASSERT_EQ(t.sources.size(), 2u);
  EXPECT_EQ(t.sources[0].id, 7);
  EXPECT_EQ(t.sources[1].id, 2) << "without an id: the place in the list";
  ASSERT_EQ(t.sources[0].t_s.size(), 2u);
  EXPECT_DOUBLE_EQ(t.sources[0].positions_m[1].y, 1.0);
  EXPECT_EQ(t.sources[0].changes_s, (std::vector<double>{1.5, 0.5})) << "as written";
  ASSERT_EQ(t.sources[0].active_s.size(), 1u);
  EXPECT_DOUBLE_EQ(t.sources[0].active_s[0].second, 1.0);
}

TEST(run_reader, bad_truth_fields_are_named_by_key) {
  using nlohmann::json;
  json j = json::parse(good_truth);
  j["sources"][0]["positions"][1]["t"] = -1;
  j["sources"][0]["positions"][0]["y"] = nullptr;
  j["sources"][0]["changes"] = json::array({"soon"});
  j["sources"][0]["active"] = json::array({json::array({2, 1})});
  j["sources"][1].erase("positions");
  j["sources"][1]["id"] = "b";
  j["mics"][0].erase("z");
  j["duration"] = "long";
  const std::string text = all_text(truth_problems(j));
  EXPECT_EQ(text,
            "truth.json: duration = \"long\": expected a finite number (s)\n"
            "truth.json: sources[0].positions[0].y = null: expected a finite number\n"
            "truth.json: sources[0].changes[0] = \"soon\": expected a finite number (s)\n"
            "truth.json: sources[0].active[0] = [2,1]: expected [start, end] with start <= end (s)\n"
            "truth.json: sources[1].id = \"b\": expected a whole number\n"
            "truth.json: sources[1].positions: missing; expected a non-empty array of {t, x, y, z}\n"
            "truth.json: mics[0].z: missing; expected a finite number\n");
  j = json::parse(good_truth);
  j["sources"][0]["positions"][1]["t"] = -1;
  EXPECT_EQ(all_text(truth_problems(j)),
            "truth.json: sources[0].positions[1].t = -1: expected times in increasing order\n");
  EXPECT_EQ(all_text(truth_problems(json::array())),
            "truth.json: expected a JSON object with \"sources\" (the truth written by earshot simulate --truth)\n");
  EXPECT_EQ(all_text(truth_problems(json{{"duration", 1}})),
            "truth.json: sources: missing; expected an array of sources\n");
}

TEST(run_reader, truth_file_errors_have_line_and_column) {
  namespace fs = std::filesystem;
  const std::string dir = (fs::temp_directory_path() / ("earshot-run-reader-" + std::to_string(::getpid()))).string();
  fs::create_directories(dir);
  const std::string path = dir + "/t.json";
  auto problems_of = [&](const std::string& text) {
    std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
    io::problem_list p(path);
    io::read_truth_file(path, p);
    return p.take();
  };
  const auto syntax = problems_of("{\n \"sources\": [\n  {,\n");
  ASSERT_EQ(syntax.size(), 1u);
  EXPECT_EQ(syntax[0].line, 3);
  EXPECT_EQ(syntax[0].column, 4);
  EXPECT_EQ(syntax[0].to_string().rfind(path + ":3:4: not valid JSON (", 0), 0u) << syntax[0].to_string();
  EXPECT_NE(syntax[0].message.find("expected the truth JSON written by earshot simulate"), std::string::npos);
  const auto deep = problems_of("{\"sources\":\n" + std::string(100000, '['));
  ASSERT_EQ(deep.size(), 1u);
  EXPECT_EQ(deep[0].line, 2);
  EXPECT_EQ(deep[0].column, io::max_nesting);
  EXPECT_NE(deep[0].message.find("nested deeper"), std::string::npos);
  EXPECT_TRUE(problems_of(good_truth).empty());
  io::problem_list missing(dir + "/none.json");
  io::read_truth_file(dir + "/none.json", missing);
  EXPECT_EQ(missing.take().at(0).to_string(), dir + "/none.json: cannot open the truth file (missing or unreadable)");
  io::problem_list run_missing(dir);
  io::read_run_file(dir, run_missing);
  EXPECT_EQ(run_missing.take().at(0).message, "cannot open the run output (missing or unreadable)") << "a folder";
  fs::remove_all(dir);
}

}  // namespace
