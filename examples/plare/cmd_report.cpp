// SPDX-License-Identifier: MIT
// `plare report`: CPL's reporting protocol over training runs, grouped by task and method (the
// runs of one group are its seeds), the last evaluation beside CPL's number, Markdown tables,
// and one plot per task (success against step, a band over seeds) drawn by gnuplot.
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <plare/eval/evaluate.hpp>
#include <plare/io/durable.hpp>

#include "cli.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::report_cmd {
namespace fs = std::filesystem;

struct report_options {
  std::vector<std::string> runs;
  long long window = 8;
  std::string metric = "success_rate";
  std::string out;      ///< empty: tables on stdout only
  std::string against;  ///< a method each other method is compared with, per task (empty: none)
  int plot_width = 640;
  int plot_height = 400;
};

/// Method line colours (Okabe and Ito's colour-blind-safe set), by a method's first appearance
/// in --runs, so one method has one colour in every task's plot.
constexpr const char* method_colours[] = {"#0072b2", "#d55e00", "#009e73", "#cc79a7",
                                          "#e69f00", "#56b4e9", "#000000", "#f0e442"};

/// (steps, values) of one run's evaluations.jsonl.
std::pair<std::vector<plare::index>, std::vector<double>> read_curve(const std::string& run,
                                                                     const std::string& metric) {
  const fs::path file = fs::path(run) / "evaluations.jsonl";
  if (!fs::exists(file))
    throw plare::data_error(file.string(), "",
                            "file is missing (train with --eval-every K to make it)");
  std::ifstream in(file);
  std::vector<plare::index> steps;
  std::vector<double> values;
  std::size_t line_no = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    if (line.empty()) continue;
    try {
      const auto j = nlohmann::json::parse(line);
      steps.push_back(j.at("step").get<plare::index>());
      values.push_back(j.at(metric).get<double>());
    } catch (const nlohmann::json::exception& e) {
      throw plare::data_error(file.string(), metric,
                              "line " + std::to_string(line_no) + ": " + e.what());
    }
  }
  if (steps.empty()) throw plare::data_error(file.string(), "", "has no evaluation points");
  return {steps, values};
}

nlohmann::json read_json_file(const fs::path& p) {
  std::ifstream in(p);
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw plare::data_error(p.string(), "", std::string("is not JSON: ") + e.what());
  }
}

/// One --runs entry: `DIR` or `METHOD=DIR`.
struct run_ref {
  std::string dir, task, method;
};

/// The task and method of a run: METHOD= from the command line, else run.json's "method" (or
/// its "algo"); the task from run.json's "task", else the checkpoint's "extra.task".
run_ref describe_run(const std::string& arg) {
  run_ref r;
  const auto eq = arg.find('=');
  if (eq != std::string::npos && !fs::exists(arg)) {
    r.method = arg.substr(0, eq);
    r.dir = arg.substr(eq + 1);
    if (r.method.empty() || r.dir.empty())
      throw plare::usage_error("--runs", "'" + arg + "' is neither DIR nor METHOD=DIR");
  } else {
    r.dir = arg;
  }
  const fs::path run_json = fs::path(r.dir) / "run.json",
                 ckpt = fs::path(r.dir) / "checkpoint" / "manifest.json";
  nlohmann::json run = nlohmann::json::object();
  if (fs::exists(run_json)) run = read_json_file(run_json);
  if (r.method.empty()) {
    if (run.contains("method") && run["method"].is_string())
      r.method = run["method"].get<std::string>();
    else if (run.contains("algo") && run["algo"].is_string())
      r.method = run["algo"].get<std::string>();
    else
      r.method = "run";
  }
  if (run.contains("task") && run["task"].is_string()) r.task = run["task"].get<std::string>();
  if (r.task.empty() && fs::exists(ckpt)) {
    const auto m = read_json_file(ckpt);
    if (m.contains("extra") && m["extra"].contains("task") && m["extra"]["task"].is_string())
      r.task = m["extra"]["task"].get<std::string>();
  }
  if (r.task.empty()) r.task = "unknown";
  return r;
}

/// The runs of one task and method: CPL's number and the last point, over its seeds.
struct group {
  std::string task, method, colour;
  std::vector<std::string> dirs;
  std::vector<plare::index> steps;          ///< the evaluation points the seeds share
  std::vector<std::vector<double>> curves;  ///< [seed][point]
  plare::report_summary cpl;
  plare::index window_end_step = 0;
  double last_mean = 0, last_std = 0;
};

double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}
/// Population standard deviation (numpy's default, as cpl_report's).
double std_of(const std::vector<double>& v) {
  const double m = mean_of(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size()));
}

std::string fmt(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof b, f, a);
  return b;
}
std::string pm(double m, double s) { return fmt("%.3f", m) + " ± " + fmt("%.3f", s); }

void fill_group(group& g, const report_options& o) {
  for (const auto& r : g.dirs) {
    auto [s, v] = read_curve(r, o.metric);
    if (g.curves.empty()) g.steps = s;
    // runs stopped at different points are compared over their common evaluation points
    const auto n = std::min(g.steps.size(), s.size());
    if (!std::equal(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(n), g.steps.begin()))
      throw plare::usage_error("--runs",
                               r + " was evaluated at other steps than " + g.dirs.front());
    g.steps.resize(n);
    for (auto& c : g.curves) c.resize(n);
    v.resize(n);
    g.curves.push_back(std::move(v));
  }
  g.cpl = plare::cpl_report(g.curves, o.window);
  g.window_end_step = g.steps[static_cast<std::size_t>(g.cpl.argmax + o.window - 1)];
  std::vector<double> last;
  for (const auto& c : g.curves) last.push_back(c.back());
  g.last_mean = mean_of(last);
  g.last_std = std_of(last);
}

/// The group of `task` and `method`, or null.
const group* find_group(const std::vector<group>& groups, const std::string& task,
                        const std::string& method) {
  const auto it = std::find_if(groups.begin(), groups.end(), [&](const group& g) {
    return g.task == task && g.method == method;
  });
  return it == groups.end() ? nullptr : &*it;
}

/// The long table (a row per task and method) and the paper's layout (tasks by methods).
std::string markdown(const std::vector<group>& groups, const std::vector<std::string>& tasks,
                     const std::vector<std::string>& methods, const report_options& o) {
  std::string t = "### " + o.metric + ": mean ± std over seeds\n\n";
  t += "CPL: the max over time of the " + std::to_string(o.window) +
       "-point moving average (mean over seeds), the std over seeds there; last: the last "
       "evaluation point. Std: population (numpy's).\n\n";
  t += "| task | method | seeds | CPL | window ends at step | last | last step |\n";
  t += "|---|---|---:|---:|---:|---:|---:|\n";
  for (const auto& g : groups)
    t += "| " + g.task + " | " + g.method + " | " + std::to_string(g.curves.size()) + " | " +
         pm(g.cpl.max_mean, g.cpl.std_at_max) + " | " + std::to_string(g.window_end_step) + " | " +
         pm(g.last_mean, g.last_std) + " | " + std::to_string(g.steps.back()) + " |\n";
  t += "\n| task (CPL) |";
  for (const auto& m : methods) t += " " + m + " |";
  t += "\n|---|";
  for (std::size_t i = 0; i < methods.size(); ++i) t += "---:|";
  t += "\n";
  for (const auto& task : tasks) {
    t += "| " + task + " |";
    for (const auto& m : methods) {
      const group* it = find_group(groups, task, m);
      if (!it) {
        t += " - |";
      } else {
        t += ' ';
        t += pm(it->cpl.max_mean, it->cpl.std_at_max);
        t += " |";
      }
    }
    t += "\n";
  }
  return t;
}

std::string safe_name(const std::string& s) {
  std::string out;
  for (char c : s)
    out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return out.empty() ? "task" : out;
}

std::string gnuplot_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

/// A gnuplot script that draws one task's plot with its data inline, so it can be restyled and
/// rerun alone (`gnuplot TASK.gp` writes TASK.png; `-e "outfile='-'"` writes to stdout).
std::string gnuplot_script(const std::string& task, const std::vector<const group*>& gs,
                           const report_options& o) {
  const std::string png = safe_name(task) + ".png";
  std::string s;
  s += "# plare report: " + o.metric + " against training step on " + task +
       ", one line per method:\n# the mean over seeds, and a band from the lowest to the highest "
       "seed (min-max over seeds).\n# Restyle freely; `gnuplot " +
       safe_name(task) + ".gp` writes " + png + ".\n";
  s += "if (!exists(\"outfile\")) outfile = " + gnuplot_string(png) + "\n";
  s += "set terminal png truecolor size " + std::to_string(o.plot_width) + "," +
       std::to_string(o.plot_height) + " noenhanced\n";
  s += "if (outfile eq \"-\") { set output } else { set output outfile }\n";
  for (std::size_t i = 0; i < gs.size(); ++i) {
    s += "$m" + std::to_string(i) + " << EOD\n# step mean min max (" + gs[i]->method + ")\n";
    for (std::size_t p = 0; p < gs[i]->steps.size(); ++p) {
      std::vector<double> v;
      for (const auto& c : gs[i]->curves) v.push_back(c[p]);
      s += std::to_string(gs[i]->steps[p]) + " " + fmt("%.6g", mean_of(v)) + " " +
           fmt("%.6g", *std::min_element(v.begin(), v.end())) + " " +
           fmt("%.6g", *std::max_element(v.begin(), v.end())) + "\n";
    }
    s += "EOD\n";
  }
  s += "set title " + gnuplot_string(task + ": " + o.metric) + "\n";
  s += "set xlabel \"training step\"\nset ylabel " + gnuplot_string(o.metric) + "\n";
  if (o.metric == "success_rate" || o.metric == "val_accuracy") s += "set yrange [-0.02:1.02]\n";
  s += "set key below title \"line: mean over seeds, band: min-max over seeds\"\nset grid\nset "
       "style fill transparent solid 0.2 noborder\nplot ";
  for (std::size_t i = 0; i < gs.size(); ++i) {
    const std::string d = "$m" + std::to_string(i), c = gnuplot_string(gs[i]->colour);
    s += (i ? ", \\\n     " : "") + d + " using 1:3:4 with filledcurves lc rgb " + c +
         " notitle, \\\n     " + d + " using 1:2 with lines lw 2 lc rgb " + c + " title " +
         gnuplot_string(gs[i]->method + " (" + std::to_string(gs[i]->curves.size()) + " seeds)");
  }
  return s + "\n";
}

/// The gnuplot program: $PLARE_GNUPLOT, else `gnuplot` on PATH; empty if there is none.
std::string find_gnuplot() {
  const char* env = std::getenv("PLARE_GNUPLOT");
  const std::string name = env && *env ? env : "gnuplot";
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? name : "";
  const char* path = std::getenv("PATH");
  std::string p = path ? path : "";
  for (std::size_t start = 0; start <= p.size();) {
    const auto end = std::min(p.find(':', start), p.size());
    const fs::path cand = fs::path(p.substr(start, end - start)) / name;
    if (end > start && ::access(cand.c_str(), X_OK) == 0) return cand.string();
    start = end + 1;
  }
  return "";
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

/// Runs gnuplot on `script`, the PNG on its stdout; the bytes, checked to be a PNG.
std::string run_gnuplot(const std::string& program, const fs::path& script) {
  const std::string cmd =
      shell_quote(program) + " -e \"outfile='-'\" " + shell_quote(script.string());
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) throw plare::error("plare: cannot run " + program + ": " + std::strerror(errno));
  std::string bytes;
  char buf[65536];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) bytes.append(buf, n);
  const int status = ::pclose(p);
  if (status != 0 || bytes.size() < 8 || bytes.compare(1, 3, "PNG") != 0)
    throw plare::error("plare: gnuplot (" + program + ") failed on " + script.string() +
                       " (exit status " + std::to_string(status) +
                       "; its messages are above); the tables are written, rerun the script "
                       "by hand to see why");
  return bytes;
}

/// One cell's number and std for a comparison: CPL's (the windowed maximum) or the last point.
struct cell {
  double mean, std;
};
/// A difference of two cells and its verdict: the rule, "A > B" when the difference of
/// the means is larger than the pooled std sqrt((s_A^2 + s_B^2) / 2), else not resolved.
struct verdict {
  double difference, pooled;
  std::string text;
};
verdict compare(const std::string& a, cell x, const std::string& b, cell y) {
  verdict v{x.mean - y.mean, std::sqrt((x.std * x.std + y.std * y.std) / 2), "not resolved"};
  if (v.difference > v.pooled) v.text = a + " > " + b;
  if (-v.difference > v.pooled) v.text = a + " < " + b;
  return v;
}

/// Each method against `base` in every task with both, CPL's number and the last point, and
/// over the tasks both cover when there are several: the difference of the task-averaged means,
/// each average's std the root mean square of its tasks' stds (no reduction for averaging).
std::string versus(const std::vector<group>& groups, const std::vector<std::string>& tasks,
                   const std::vector<std::string>& methods, const std::string& base,
                   nlohmann::json& out) {
  auto pct = [](double x) {  // no "-0.0" for a difference that rounds to nothing
    return fmt("%+.1f", std::abs(x) < 5e-4 ? 0.0 : 100 * x);
  };
  auto pts = [](double x) { return fmt("%.1f", 100 * x); };
  std::string t = "### against " + base + ": difference of the means in points (method - " + base +
                  "), pooled std sqrt((s1^2 + s2^2) / 2); a difference beyond it is a verdict\n\n";
  t += "| task | method | CPL difference | pooled std | CPL verdict | last difference | pooled "
       "std | last verdict |\n";
  t += "|---|---|---:|---:|---|---:|---:|---|\n";
  auto row = [&](const std::string& task, const std::string& m, cell c, cell cb, cell l, cell lb) {
    const verdict vc = compare(m, c, base, cb), vl = compare(m, l, base, lb);
    t += "| " + task + " | " + m + " | " + pct(vc.difference) + " | " + pts(vc.pooled) + " | " +
         vc.text + " | " + pct(vl.difference) + " | " + pts(vl.pooled) + " | " + vl.text + " |\n";
    out.push_back({{"task", task},
                   {"method", m},
                   {"against", base},
                   {"difference", vc.difference},
                   {"pooled_std", vc.pooled},
                   {"verdict", vc.text},
                   {"last_difference", vl.difference},
                   {"last_pooled_std", vl.pooled},
                   {"last_verdict", vl.text}});
  };
  for (const auto& task : tasks) {
    const group* b = find_group(groups, task, base);
    if (!b) continue;
    for (const auto& m : methods) {
      const group* g = find_group(groups, task, m);
      if (!g || m == base) continue;
      row(task, m, {g->cpl.max_mean, g->cpl.std_at_max}, {b->cpl.max_mean, b->cpl.std_at_max},
          {g->last_mean, g->last_std}, {b->last_mean, b->last_std});
    }
  }
  if (tasks.size() > 1)
    for (const auto& m : methods) {
      if (m == base) continue;
      // the tasks both methods cover; an average over some tasks only would not compare
      cell c{0, 0}, cb{0, 0}, l{0, 0}, lb{0, 0};
      double n = 0;
      bool all = true;
      for (const auto& task : tasks) {
        const group *g = find_group(groups, task, m), *b = find_group(groups, task, base);
        if (!g || !b) {
          all = false;
          continue;
        }
        c.mean += g->cpl.max_mean, c.std += g->cpl.std_at_max * g->cpl.std_at_max;
        cb.mean += b->cpl.max_mean, cb.std += b->cpl.std_at_max * b->cpl.std_at_max;
        l.mean += g->last_mean, l.std += g->last_std * g->last_std;
        lb.mean += b->last_mean, lb.std += b->last_std * b->last_std;
        ++n;
      }
      if (!all || n < 2) continue;
      for (cell* x : {&c, &cb, &l, &lb}) x->mean /= n, x->std = std::sqrt(x->std / n);
      row("average (" + fmt("%.0f", n) + " tasks)", m, c, cb, l, lb);
    }
  return t;
}

plare_cli::summary run(const report_options& o) {
  std::vector<group> groups;
  std::vector<std::string> tasks, methods;
  for (const auto& arg : o.runs) {
    const auto r = describe_run(arg);
    auto it = std::find_if(groups.begin(), groups.end(), [&](const group& g) {
      return g.task == r.task && g.method == r.method;
    });
    if (it == groups.end()) {
      groups.push_back({});
      it = groups.end() - 1;
      it->task = r.task;
      it->method = r.method;
    }
    it->dirs.push_back(r.dir);
    if (std::find(tasks.begin(), tasks.end(), r.task) == tasks.end()) tasks.push_back(r.task);
    if (std::find(methods.begin(), methods.end(), r.method) == methods.end())
      methods.push_back(r.method);
  }
  nlohmann::json jgroups = nlohmann::json::array();
  for (auto& g : groups) {
    fill_group(g, o);
    const auto mi = static_cast<std::size_t>(std::find(methods.begin(), methods.end(), g.method) -
                                             methods.begin());
    g.colour = method_colours[mi % std::size(method_colours)];
    char text[512];
    std::snprintf(text, sizeof text,
                  "%s / %s: %s over %zu runs, window %lld: max %.4f +- %.4f (window ending at "
                  "step %lld); last %.4f +- %.4f (step %lld)",
                  g.task.c_str(), g.method.c_str(), o.metric.c_str(), g.curves.size(), o.window,
                  g.cpl.max_mean, g.cpl.std_at_max, static_cast<long long>(g.window_end_step),
                  g.last_mean, g.last_std, static_cast<long long>(g.steps.back()));
    plare_cli::say(text);
    jgroups.push_back({{"task", g.task},
                       {"method", g.method},
                       {"runs", g.dirs},
                       {"max", g.cpl.max_mean},
                       {"std", g.cpl.std_at_max},
                       {"window_end_step", g.window_end_step},
                       {"last", g.last_mean},
                       {"last_std", g.last_std},
                       {"last_step", g.steps.back()},
                       {"colour", g.colour}});
  }
  std::string table = markdown(groups, tasks, methods, o);
  nlohmann::json jagainst = nlohmann::json::array();
  if (!o.against.empty()) {
    if (std::find(methods.begin(), methods.end(), o.against) == methods.end())
      throw plare::usage_error("--against", "'" + o.against + "' is none of the runs' methods");
    table += "\n" + versus(groups, tasks, methods, o.against, jagainst);
  }
  plare_cli::say("");
  plare_cli::say(table);

  nlohmann::json plots = nlohmann::json::array(), scripts = nlohmann::json::array();
  bool drew = false;
  std::string note;
  if (!o.out.empty()) {
    const fs::path dir = o.out;
    fs::create_directories(dir);
    std::string md = "# plare report\n\n" + table + "\n";
    for (const auto& task : tasks) md += "![" + task + "](" + safe_name(task) + ".png)\n";
    plare::io::write_file_atomic(dir / "report.md", md);
    const std::string gp = find_gnuplot();
    for (const auto& task : tasks) {
      std::vector<const group*> gs;
      for (const auto& g : groups)
        if (g.task == task) gs.push_back(&g);
      const fs::path script = dir / (safe_name(task) + ".gp"),
                     png = dir / (safe_name(task) + ".png");
      plare::io::write_file_atomic(script, gnuplot_script(task, gs, o));
      scripts.push_back(script.string());
      if (gp.empty()) continue;
      // gnuplot writes to a pipe; the PNG lands like every other file (temp, fsync, rename)
      plare::io::write_file_atomic(png, run_gnuplot(gp, script));
      plots.push_back(png.string());
      plare_cli::say("plot: " + png.string());
    }
    drew = !gp.empty();
    plare_cli::say("table: " + (dir / "report.md").string());
    if (!drew) {
      note = "gnuplot not found (" +
             std::string(std::getenv("PLARE_GNUPLOT") ? "PLARE_GNUPLOT" : "PATH") +
             "): no plots drawn; apt-get install gnuplot-nox, then run the scripts in " +
             dir.string() + " (gnuplot TASK.gp)";
      plare_cli::warn(note);
    }
  }

  nlohmann::json s = {{"command", "report"}, {"metric", o.metric}, {"runs", o.runs.size()},
                      {"window", o.window},  {"groups", jgroups},  {"table", table},
                      {"plots", plots},      {"scripts", scripts}, {"plotted", drew}};
  if (!note.empty()) s["note"] = note;
  if (!o.against.empty()) s["against"] = jagainst;
  if (groups.size() == 1) {  // one task and method: the numbers at the top, as before
    const auto& g = groups.front();
    s["max"] = g.cpl.max_mean;
    s["std"] = g.cpl.std_at_max;
    s["window_end_step"] = g.window_end_step;
    s["mean_curve"] = g.cpl.mean_curve;
    s["last"] = g.last_mean;
    s["last_std"] = g.last_std;
  }
  return s;
}

plare_cli::registrar reg{
    {"report",
     "CPL's reporting protocol per task and method (runs are seeds): Markdown tables, the last "
     "value, one plot per task (gnuplot)",
     [](CLI::App& app) {
       auto o = std::make_shared<report_options>();
       app.add_option("--runs", o->runs,
                      "training output directories (DIR or METHOD=DIR), one per seed; grouped "
                      "by task and method (run.json's method or algo)")
           ->required()
           ->expected(1, -1);
       app.add_option("--window", o->window,
                      "moving-average window in evaluation points (paper: 8)")
           ->check(CLI::PositiveNumber)
           ->capture_default_str();
       app.add_option("--metric", o->metric, "success_rate, mean_return, val_accuracy or val_loss")
           ->check(CLI::IsMember({"success_rate", "mean_return", "val_accuracy", "val_loss"}))
           ->capture_default_str();
       app.add_option("--against", o->against,
                      "a method to compare every other method with, per task and over the tasks: "
                      "the differences, the pooled std and the verdict (A > B when the difference "
                      "exceeds the pooled std, else not resolved)");
       app.add_option("--out", o->out,
                      "folder for report.md and per task TASK.png and its gnuplot script TASK.gp");
       app.add_option("--plot-width", o->plot_width, "plot width in pixels")
           ->check(CLI::Range(200, 4000))
           ->capture_default_str();
       app.add_option("--plot-height", o->plot_height, "plot height in pixels")
           ->check(CLI::Range(150, 4000))
           ->capture_default_str();
       return [o] { return run(*o); };
     }}};
}  // namespace plare_cli::report_cmd
