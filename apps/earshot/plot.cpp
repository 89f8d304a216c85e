// SPDX-License-Identifier: MIT
#include "plot.hpp"

#include <filesystem>
#include <fstream>
#include <iostream>

#include "earshot/core/error.hpp"
#include "earshot/io/plot.hpp"
#include "earshot/plot_page.hpp"

namespace earshot::cli {

int command_plot(const plot_args& a) {
  const nlohmann::json data = plot::load_report_data(a.input, a.truth);
  const std::string page = plot::report_html(data, plot_page_template, plot_page_script);
  // Without --output the page goes next to the PNG files.
  const std::string html = !a.output.empty() ? a.output : (std::filesystem::path(a.png_dir) / "report.html").string();
  if (!a.png_dir.empty()) std::filesystem::create_directories(a.png_dir);
  {
    std::ofstream f(html, std::ios::binary | std::ios::trunc);
    if (!f) throw runtime_failure("cannot create " + html);
    f << page;
    f.close();
    if (!f) throw runtime_failure("cannot write " + html);
  }
  const std::size_t points = data["estimate"]["t"].size();
  std::cerr << "earshot plot: " << html << " (" << data["frames"].get<std::int64_t>() << " frames, " << points
            << " with an estimate, " << data["tracks"].size() << " tracks"
            << (data["sector_maps"].is_null() ? "" : ", sector maps") << (data["truth"].is_null() ? "" : ", truth")
            << ")\n";
  if (!a.png_dir.empty())
    for (const std::string& f : plot::write_pngs(html, a.png_dir)) std::cerr << "earshot plot: " << f << "\n";
  return 0;
}

}  // namespace earshot::cli
