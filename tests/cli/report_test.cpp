// SPDX-License-Identifier: MIT
// plare report over a committed set of evaluation logs (tests/cli/data/report: two tasks, two
// methods, two seeds): the Markdown table's numbers, the plots (decoded), the note without
// gnuplot.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <plare/image/png.hpp>
#include <plare/io/durable.hpp>
#include <sstream>
#include <vector>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

namespace {

const fs::path data_dir = fs::path(PLARE_TEST_SOURCE_DIR) / "cli" / "data" / "report";

std::vector<double> curve(const std::string& run) {
  std::vector<double> v;
  std::ifstream in(data_dir / run / "evaluations.jsonl");
  for (std::string line; std::getline(in, line);)
    v.push_back(nlohmann::json::parse(line)["success_rate"].get<double>());
  return v;
}

/// CPL's protocol written out again here, independently of plare::cpl_report: moving average
/// of `w` points per seed, mean over seeds, the first max, population std there.
struct expected_row {
  double cpl, cpl_std, last, last_std;
  long long window_end_step;
};
expected_row expected(const std::vector<std::string>& seeds, std::size_t w) {
  std::vector<std::vector<double>> c;
  for (const auto& s : seeds) c.push_back(curve(s));
  const std::size_t m = c[0].size() - w + 1;
  expected_row r{-1, 0, 0, 0, 0};
  for (std::size_t i = 0; i < m; ++i) {
    std::vector<double> ma;
    for (const auto& x : c) {
      double s = 0;
      for (std::size_t j = 0; j < w; ++j) s += x[i + j];
      ma.push_back(s / static_cast<double>(w));
    }
    double mean = 0;
    for (double v : ma) mean += v / static_cast<double>(ma.size());
    if (mean > r.cpl + 1e-12) {
      double var = 0;
      for (double v : ma) var += (v - mean) * (v - mean) / static_cast<double>(ma.size());
      r = {mean, std::sqrt(var), 0, 0, static_cast<long long>(100 * (i + w - 1))};
    }
  }
  for (const auto& x : c) r.last += x.back() / static_cast<double>(c.size());
  for (const auto& x : c)
    r.last_std += std::pow(x.back() - r.last, 2) / static_cast<double>(c.size());
  r.last_std = std::sqrt(r.last_std);
  return r;
}

/// The cells of the long table's row for `task` and `method`.
std::vector<std::string> row(const std::string& table, const std::string& task,
                             const std::string& method) {
  std::istringstream in(table);
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream ls(line);
    while (std::getline(ls, cell, '|')) {
      const auto a = cell.find_first_not_of(' '), b = cell.find_last_not_of(' ');
      cells.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
    }
    // "| a | b |" splits into "", "a", "b"
    if (cells.size() == 8 && cells[1] == task && cells[2] == method)
      return {cells.begin() + 1, cells.end()};
  }
  return {};
}

std::pair<double, double> mean_std(const std::string& cell) {
  const auto pm = cell.find("±");
  REQUIRE_MESSAGE(pm != std::string::npos, "not 'mean ± std': ", cell);
  return {std::stod(cell.substr(0, pm)), std::stod(cell.substr(pm + std::string("±").size()))};
}

std::size_t count_colour(const plare::rgb_image& img, std::uint32_t rgb) {
  std::size_t n = 0;
  for (std::size_t i = 0; i + 2 < img.pixels.size(); i += 3)
    n += ((std::uint32_t{img.pixels[i]} << 16) | (std::uint32_t{img.pixels[i + 1]} << 8) |
          img.pixels[i + 2]) == rgb;
  return n;
}

std::string all_runs() {
  std::string s;
  for (const char* r : {"drawer-open-plare-seed1", "drawer-open-plare-seed2",
                        "drawer-open-bc-seed1", "drawer-open-bc-seed2", "sweep-into-plare-seed1"}) {
    s += ' ';
    s += (data_dir / r).string();
  }
  return s;
}

}  // namespace

TEST_CASE("report: the Markdown table per task and method matches the committed logs") {
  temp_dir d;
  const auto out = d.path / "rep";
  auto r = run("report --runs" + all_runs() + " --window 3 --json --out " + out.string());
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const auto j = last_json_line(r.out);
  const std::string table = j["table"].get<std::string>();
  CHECK(table == slurp_binary(out / "report.md")
                     .substr(std::string("# plare report\n\n").size(), table.size()));
  CHECK(j["groups"].size() == 3);
  CHECK(!j.contains("max"));  // several groups: no single number at the top

  struct want {
    std::string task, method;
    std::vector<std::string> seeds;
  };
  for (const auto& w : std::vector<want>{
           {"drawer-open", "plare", {"drawer-open-plare-seed1", "drawer-open-plare-seed2"}},
           {"drawer-open", "bc", {"drawer-open-bc-seed1", "drawer-open-bc-seed2"}},
           {"sweep-into", "plare", {"sweep-into-plare-seed1"}}}) {
    CAPTURE(w.task);
    CAPTURE(w.method);
    const auto cells = row(table, w.task, w.method);
    REQUIRE(cells.size() == 7);
    const auto e = expected(w.seeds, 3);
    CHECK(std::stoul(cells[2]) == w.seeds.size());
    const auto [cpl, cpl_std] = mean_std(cells[3]);
    CHECK(cpl == doctest::Approx(e.cpl).epsilon(6e-4));
    CHECK(cpl_std == doctest::Approx(e.cpl_std).epsilon(6e-4));
    CHECK(std::stoll(cells[4]) == e.window_end_step);
    const auto [last, last_std] = mean_std(cells[5]);
    CHECK(last == doctest::Approx(e.last).epsilon(6e-4));
    CHECK(last_std == doctest::Approx(e.last_std).epsilon(6e-4));
    CHECK(cells[6] == "900");
  }
  // one row worked out by hand (window 3): seed 1's moving averages peak with seed 2's at point
  // 5 (steps 500-700): (2.6/3 + 2.4/3) / 2 = 0.8333, std 0.0333; last points 0.8 and 0.6
  CHECK(row(table, "drawer-open", "plare") == std::vector<std::string>{"drawer-open", "plare", "2",
                                                                       "0.833 ± 0.033", "700",
                                                                       "0.700 ± 0.100", "900"});
  // the paper's layout: tasks by methods, CPL's number; sweep-into has no bc run
  CHECK(table.find("| task (CPL) | plare | bc |") != std::string::npos);
  CHECK(table.find("| sweep-into | 0.733 ± 0.000 | - |") != std::string::npos);
}

TEST_CASE("report: one PNG per task, its size, each method's line colour, its script reruns") {
  temp_dir d;
  const auto out = d.path / "rep";
  auto r = run("report --runs" + all_runs() + " --window 3 --plot-width 480 --plot-height 300 " +
               "--json --out " + out.string());
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const auto j = last_json_line(r.out);
  REQUIRE_MESSAGE(j["plotted"].get<bool>(),
                  "gnuplot is not installed (apt-get install gnuplot-nox, .ci/install-deps.sh)");
  CHECK(j["plots"].size() == 2);
  std::map<std::string, std::uint32_t> colour;
  for (const auto& g : j["groups"])
    colour[g["method"].get<std::string>()] = static_cast<std::uint32_t>(
        std::stoul(g["colour"].get<std::string>().substr(1), nullptr, 16));
  REQUIRE(colour.size() == 2);
  CHECK(colour["plare"] != colour["bc"]);

  const auto drawer = plare::image::read_png((out / "drawer-open.png").string());
  CHECK(drawer.width == 480);
  CHECK(drawer.height == 300);
  // lines 2 pixels wide over ~400 pixels of plot, and the key's sample: hundreds of pixels each
  CHECK(count_colour(drawer, colour["plare"]) > 100);
  CHECK(count_colour(drawer, colour["bc"]) > 100);
  CHECK(count_colour(drawer, 0x009e73) == 0);  // the third colour: no third method
  const auto sweep = plare::image::read_png((out / "sweep-into.png").string());
  CHECK(count_colour(sweep, colour["plare"]) > 100);
  CHECK(count_colour(sweep, colour["bc"]) == 0);  // sweep-into has no bc run

  // the script beside the plot draws it again by itself (a user restyles it)
  const auto script = out / "drawer-open.gp";
  REQUIRE(fs::exists(script));
  fs::remove(out / "drawer-open.png");
  REQUIRE(run_program("cd " + out.string() + " && gnuplot", "drawer-open.gp").code == 0);
  CHECK(plare::image::read_png((out / "drawer-open.png").string()).pixels == drawer.pixels);
  CHECK(plare::io::stale_temporaries(out).empty());
}

TEST_CASE("report: without gnuplot the tables are printed and the note says why no plot") {
  temp_dir d;
  const auto out = d.path / "rep";
  auto r = run_program("PLARE_GNUPLOT=/nonexistent/gnuplot " + std::string(PLARE_CLI_PATH),
                       "report --runs" + all_runs() + " --window 3 --out " + out.string());
  REQUIRE(r.code == 0);
  CHECK(r.out.find("| drawer-open | plare | 2 | 0.833 ± 0.033 |") != std::string::npos);
  CHECK(r.err.find("gnuplot not found") != std::string::npos);
  CHECK(r.err.find("gnuplot-nox") != std::string::npos);
  CHECK(fs::exists(out / "report.md"));
  CHECK(fs::exists(out / "drawer-open.gp"));
  CHECK(!fs::exists(out / "drawer-open.png"));
  // runs of one group must share their evaluation steps; METHOD=DIR overrides run.json
  auto renamed = run("report --runs other=" + (data_dir / "drawer-open-bc-seed1").string() +
                     " --window 3 --json");
  REQUIRE(renamed.code == 0);
  CHECK(last_json_line(renamed.out)["groups"][0]["method"] == "other");
  CHECK(last_json_line(renamed.out)["last"].get<double>() == doctest::Approx(0.4));
}

TEST_CASE("report --against: the differences, the pooled std and the verdict per task") {
  // drawer-open at window 3: plare 0.833 +- 0.033 (hand-computed above) against bc, both from
  // the independent expected(); the rule: a verdict when |difference| > sqrt((s1^2 + s2^2) / 2)
  const auto r = run("report --runs" + all_runs() + " --window 3 --against bc --json");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  const auto j = last_json_line(r.out);
  REQUIRE(j["against"].size() == 1);  // sweep-into has no bc run: no row
  const auto& a = j["against"][0];
  const auto p = expected({"drawer-open-plare-seed1", "drawer-open-plare-seed2"}, 3),
             b = expected({"drawer-open-bc-seed1", "drawer-open-bc-seed2"}, 3);
  CHECK(a["task"] == "drawer-open");
  CHECK(a["method"] == "plare");
  CHECK(a["difference"].get<double>() == doctest::Approx(p.cpl - b.cpl));
  const double pooled = std::sqrt((p.cpl_std * p.cpl_std + b.cpl_std * b.cpl_std) / 2);
  CHECK(a["pooled_std"].get<double>() == doctest::Approx(pooled));
  const std::string want = p.cpl - b.cpl > pooled   ? "plare > bc"
                           : b.cpl - p.cpl > pooled ? "plare < bc"
                                                    : "not resolved";
  CHECK(a["verdict"] == want);
  CHECK(a["last_difference"].get<double>() == doctest::Approx(p.last - b.last));
  CHECK(j["table"].get<std::string>().find("| drawer-open | plare | ") != std::string::npos);
  // a method no run has is refused, naming the option
  const auto bad = run("report --runs" + all_runs() + " --against sft");
  CHECK(bad.code == 2);
  CHECK(bad.err.find("--against") != std::string::npos);
}

TEST_CASE(
    "examples/experiments/RESULTS.md: every table under a `plare report` marker is what plare "
    "report prints from the committed logs") {
  // A marker is a line `<!-- plare report ARGS -->`; the Markdown table right under it must be,
  // line for line, a table of `plare report ARGS` run in examples/experiments. So no table there
  // is typed by hand, and an edited number, a lost log or a changed protocol fails here.
  const fs::path dir = fs::path(PLARE_TEST_SOURCE_DIR).parent_path() / "examples" / "experiments";
  std::ifstream in(dir / "RESULTS.md");
  REQUIRE(in.good());
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  const std::string open = "<!-- plare report ", close = " -->";
  int markers = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string& l = lines[i];
    if (l.rfind(open, 0) != 0) continue;
    REQUIRE(l.size() > open.size() + close.size());
    REQUIRE(l.compare(l.size() - close.size(), close.size(), close) == 0);
    const std::string args = l.substr(open.size(), l.size() - open.size() - close.size());
    CAPTURE(i + 1);
    CAPTURE(args);
    std::vector<std::string> table;
    for (std::size_t k = i + 1; k < lines.size() && lines[k].rfind("|", 0) == 0; ++k)
      table.push_back(lines[k]);
    REQUIRE(table.size() >= 3);  // header, rule, a row at least
    const auto r = run_in(dir, "report --quiet " + args);
    REQUIRE(r.code == 0);
    std::vector<std::string> out;
    std::istringstream os(r.out);
    for (std::string o; std::getline(os, o);) out.push_back(o);
    const auto at = std::find(out.begin(), out.end(), table[0]);
    REQUIRE(at != out.end());
    REQUIRE(static_cast<std::size_t>(out.end() - at) >= table.size());
    for (std::size_t k = 0; k < table.size(); ++k)
      CHECK(at[static_cast<std::ptrdiff_t>(k)] == table[k]);
    ++markers;
  }
  MESSAGE(markers << " tables regenerated from examples/experiments/logs");
  CHECK(markers >= 2);
}
