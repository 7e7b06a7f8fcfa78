// SPDX-License-Identifier: MIT
// `plare run CONFIG.yaml` (issue 20): a tiny configuration end to end on MuJoCo's drawer-open
// (real files, real processes), rerun from what is on disk, a changed key refused with its line,
// a later-stage key taken, the CSV logs verified, sweeps sharded and merged, and configuration
// errors naming the file, the key and the line before anything runs.
#include <doctest/doctest.h>

#include <fstream>
#include <regex>
#include <tuple>

#include "cli_test_util.hpp"

using namespace plare_cli_test;

namespace {

/// A few seconds in all: 3 episodes, 12 pairs of 16 steps, 24 updates of a 16-16 network,
/// evaluation every 8 updates on one episode; two methods, one seed.
const char* tiny_config = R"(task: drawer-open
seed: 3
seeds: [1]
dataset:
  episodes: 3
labels:
  pairs: 12
  segment_length: 16
teacher:
  name: noisy
  accuracy: 0.7
  equal_rate: 0.1
network:
  hidden: [16, 16]
  dropout: 0.1
schedule:
  steps: 24
  lr: 1.0e-3
trainer:
  batch: 4
  eval_every: 8
  eval_episodes: 1
  log_every: 4
methods:
  - name: plare
    schedule: {bc_steps: 8, warmup: 4}
  - name: oracle-cpl
    labels: oracle
    schedule: {bc_steps: 8, warmup: 4}
report:
  window: 2
)";

fs::path write(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p;
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  REQUIRE(at != std::string::npos);
  return s.replace(at, from.size(), to);
}

std::string slurp(const fs::path& p) { return slurp_binary(p); }

std::size_t lines(const fs::path& p) {
  std::ifstream in(p);
  std::size_t n = 0;
  for (std::string l; std::getline(in, l);) ++n;
  return n;
}

}  // namespace

TEST_CASE("plare run: a tiny configuration end to end, rerun from disk, a changed key refused") {
  temp_dir d;
  const auto cfg = write(d.path / "tiny.yaml", tiny_config);
  const fs::path out = d.path / "run";
  const auto first = run("run " + cfg.string() + " --out " + out.string() + " --quiet --json");
  REQUIRE_MESSAGE(first.code == 0, first.err);
  const auto j = last_json_line(first.out);
  CHECK(j["stages"].size() == 5);  // generate, 2 labellers, 2 methods x 1 seed
  for (const auto& s : j["stages"]) CHECK(s["ran"] == true);
  for (const char* f : {"config.yaml", "report.json", "report.md", "data/manifest.json",
                        "labels/teacher/manifest.json", "labels/oracle/manifest.json",
                        "stages/generate.json", "stages/train-plare-seed1.json"})
    CHECK_MESSAGE(fs::exists(out / f), f);
  // the effective configuration holds the given keys and the defaults of the rest
  const std::string eff = slurp(out / "config.yaml");
  CHECK(eff.find("episodes: 3") != std::string::npos);
  CHECK(eff.find("bias: 0.5") != std::string::npos);  // a default, from plare train's table
  // the logs: log.csv with CPL's columns per logging window, evaluations.csv beside the JSONL
  const fs::path tr = out / "train" / "plare" / "seed1";
  const std::string log = slurp(tr / "log.csv");
  CHECK(log.rfind("step,loss,accuracy,bc_loss,cpl_loss,lr,wall_time,", 0) == 0);
  CHECK(lines(tr / "log.csv") == 1 + 24 / 4);
  CHECK(lines(tr / "evaluations.csv") == 1 + lines(tr / "evaluations.jsonl"));
  CHECK(lines(tr / "evaluations.jsonl") == 4);  // steps 0, 8, 16, 24
  // the report: a table row per method
  const std::string md = slurp(out / "report.md");
  CHECK(md.find("| drawer-open | plare | 1 |") != std::string::npos);
  CHECK(md.find("| drawer-open | oracle-cpl | 1 |") != std::string::npos);
  const std::string report = slurp(out / "report.json");

  // one run folder for every step below (a rerun costs no training), in this order:
  // rerun: every stage kept, the same report
  {
    const auto again = run("run " + cfg.string() + " --out " + out.string() + " --quiet --json");
    REQUIRE_MESSAGE(again.code == 0, again.err);
    for (const auto& s : last_json_line(again.out)["stages"]) CHECK(s["ran"] == false);
    CHECK(slurp(out / "report.json") == report);
  }
  // a key of a stage that has run is refused, naming the key and its line (or --set)
  {
    const auto changed =
        write(d.path / "changed.yaml", replace(tiny_config, "episodes: 3", "episodes: 4"));
    const auto r = run("run " + changed.string() + " --out " + out.string() + " --quiet");
    CHECK(r.code == 1);
    CHECK_MESSAGE(
        r.err.find("changed.yaml: field 'dataset.episodes': line 5:") != std::string::npos, r.err);
    CHECK(r.err.find("'4' here but '3'") != std::string::npos);
    const auto s =
        run("run " + cfg.string() + " --out " + out.string() + " --set trainer.batch=6 --quiet");
    CHECK(s.code == 2);
    CHECK_MESSAGE(
        s.err.find("invalid --set: trainer.batch: is '6' here but '4'") != std::string::npos,
        s.err);
    CHECK(slurp(out / "report.json") == report);  // nothing ran
  }
  // a key only the report reads is taken: the report is made again
  {
    const auto r = run("run " + cfg.string() + " --out " + out.string() +
                       " --set report.window=1 --quiet --json");
    REQUIRE_MESSAGE(r.code == 0, r.err);
    CHECK(last_json_line(r.out)["report"]["plare"]["window"] == 1);
    CHECK(slurp(out / "report.json") != report);
  }
  // a log is verified when read: a corrupt line of log.csv is named
  {
    std::string text = slurp(tr / "log.csv");
    const auto at = text.find('\n') + 3;  // in the first data line
    text[at] = text[at] == '1' ? '2' : '1';
    std::ofstream(tr / "log.csv", std::ios::binary) << text;
    const auto r = run("run " + cfg.string() + " --out " + out.string() + " --quiet");
    CHECK(r.code == 1);
    CHECK_MESSAGE(
        r.err.find("log.csv: field 'crc32c': line 2: checksum mismatch") != std::string::npos,
        r.err);
  }
}

TEST_CASE("plare run: configuration errors name the file, the key and the line; nothing runs") {
  temp_dir d;
  struct bad {
    std::string from, to, expect;
    int code;
  };
  const bad cases[] = {
      {"  episodes: 3", "  episodes: 3\n  epsiodes: 4",
       "field 'dataset.epsiodes': line 6: unknown key", 1},
      {"  episodes: 3", "  episodes: three",
       "field 'dataset.episodes': line 5: 'three' is not an integer", 1},
      {"  episodes: 3", "  episodes: -2", "field 'dataset.episodes': line 5:", 1},
      {"  accuracy: 0.7", "  accuracy: 1.5", "field 'teacher.accuracy': line 11:", 1},
      {"  accuracy: 0.7", "  acuracy: 0.7",
       "field 'teacher.acuracy': line 11: unknown key (the keys of teacher: accuracy,", 1},
      {"  accuracy: 0.7", "  accuracy: 0.7\n  model: gemini-2.0-flash",
       "field 'teacher.model': line 12: is not an option of the noisy teacher", 1},
      {"  lr: 1.0e-3", "  lr: 1.0e-3\n  batch: 4",
       "field 'schedule.batch': line 19: is a key of trainer", 1},
      {"seed: 3", "seed: -3", "field 'seed': line 2:", 1},
      {"report:", "reprot:", "field 'reprot': line 30: unknown key", 1},
      {"    schedule: {bc_steps: 8, warmup: 4}\n  - name: oracle",
       "    schedule: {bc_steps: 8, warmup: 40}\n  - name: oracle",
       "field 'methods[0].schedule.warmup': line 26:", 1},
      {"task: drawer-open", "task: drawer-close", "field 'task': line 1:", 1},
      {"  pairs: 12\n", "", "labels.pairs", 1},
  };
  for (const auto& c : cases) {
    CAPTURE(c.to);
    const auto cfg = write(d.path / "bad.yaml", replace(tiny_config, c.from, c.to));
    const fs::path out = d.path / "never";
    const auto r = run("run " + cfg.string() + " --out " + out.string() + " --quiet");
    CHECK(r.code == c.code);
    CHECK_MESSAGE(r.err.find(c.expect) != std::string::npos, r.err);
    CHECK(r.err.find("bad.yaml") != std::string::npos);
    CHECK(!fs::exists(out));  // checked before anything runs
  }
  // --set values are checked the same way
  {
    const auto cfg = write(d.path / "ok.yaml", tiny_config);
    const auto r = run("run " + cfg.string() + " --set network.dropout=1.5 --out " +
                       (d.path / "never").string() + " --quiet");
    CHECK(r.code == 2);
    CHECK(r.err.find("--set") != std::string::npos);
    CHECK(r.err.find("network.dropout") != std::string::npos);
  }
  // a YAML syntax error is named with its line
  {
    const auto cfg = write(d.path / "syntax.yaml", "task: drawer-open\nseeds: [1, 2\n");
    const auto r = run("run " + cfg.string() + " --quiet");
    CHECK(r.code == 1);
    CHECK(r.err.find("syntax.yaml") != std::string::npos);
    CHECK(std::regex_search(r.err, std::regex("line [23]")));
  }
}

TEST_CASE(
    "fuzz regressions: YAML keys that are not names or repeated, aliases of aliases, a sweep "
    "grid too large, a grid value refused names the sweep file and line") {
  temp_dir d;
  // a list as a mapping key (YAML's `? [a, b] : 1`): yaml-cpp's own exception escaped before
  // (tests/fuzz/README.md, finding 15); at the top level, in a section, in a method
  for (const auto& [from, to, key] :
       {std::tuple<std::string, std::string, std::string>{"seed: 3", "seed: 3\n? [a, b]\n: 1",
                                                          "field '(top level)': line 3"},
        {"  episodes: 3", "  episodes: 3\n  ? {x: 1}\n  : 2", "field 'dataset': line 6"},
        {"    schedule: {bc_steps: 8, warmup: 4}\n  - name: oracle",
         "    schedule: {bc_steps: 8, warmup: 4}\n    ? [1]\n    : 2\n  - name: oracle",
         "field 'methods[0]': line 27"}}) {
    CAPTURE(to);
    const auto cfg = write(d.path / "keys.yaml", replace(tiny_config, from, to));
    const auto r =
        run("run " + cfg.string() + " --out " + (d.path / "never").string() + " --quiet");
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find(key) != std::string::npos, r.err);
    CHECK(r.err.find("keys.yaml") != std::string::npos);
    CHECK(r.err.find("not a name") != std::string::npos);
    CHECK(!fs::exists(d.path / "never"));
  }
  // a key given twice in one mapping (YAML forbids it; yaml-cpp keeps both): the option was
  // passed twice, an internal error (finding 17, the config soak); and aliases of aliases
  // ("a billion laughs") are not walked for hours
  {
    const auto cfg = write(d.path / "twice.yaml", replace(tiny_config, "  dropout: 0.1",
                                                          "  dropout: 0.1\n  dropout: 0.2"));
    const auto r =
        run("run " + cfg.string() + " --out " + (d.path / "never").string() + " --quiet");
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find("twice.yaml: field 'network.dropout': line 16: is given twice (first "
                             "on line 15)") != std::string::npos,
                  r.err);
    std::string laughs = "task: drawer-open\nl0: &l0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n";
    for (char i = '1'; i < '9'; ++i) {  // l1: &l1 [*l0, *l0, ...]: 10^9 values in all
      laughs.append("l").push_back(i);
      laughs.append(": &l").push_back(i);
      laughs.append(" [");
      for (int j = 0; j < 10; ++j) laughs.append(j ? ", *l" : "*l").push_back(char(i - 1));
      laughs.append("]\n");
    }
    const auto lr = run("run " + write(d.path / "laughs.yaml", laughs).string() + " --quiet");
    CHECK(lr.code == 1);
    CHECK_MESSAGE(lr.err.find("laughs.yaml: field '(top level)': line 1: expands to over 100000 "
                              "values") != std::string::npos,
                  lr.err);
  }
  write(d.path / "base.yaml", tiny_config);
  // a grid is a product: 6 keys of 10 values are a million runs (finding 16: the units were
  // made, then each read the base configuration, for hours)
  {
    std::string grid = "config: base.yaml\ngrid:\n";
    for (const char* k : {"a", "b", "c", "d", "e", "f"})
      grid += std::string("  ") + k + ": [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n";
    write(d.path / "big.yaml", grid);
    const auto r = run("run --sweep " + (d.path / "big.yaml").string() + " --quiet");
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find("big.yaml") != std::string::npos, r.err);
    CHECK(r.err.find("field 'grid.e': line 7") != std::string::npos);
    CHECK(r.err.find("100000 runs") != std::string::npos);
  }
  // a grid value its key refuses: the sweep's file and line, not "--set" (before: "invalid
  // --set: network.dropout: ...", though no --set was given)
  {
    write(d.path / "drop.yaml",
          "config: base.yaml\ngrid:\n  seeds: [1]\n  network.dropout: [0.1, 1.5]\n");
    const auto r = run("run --sweep " + (d.path / "drop.yaml").string() + " --quiet");
    CHECK(r.code == 1);
    CHECK_MESSAGE(r.err.find("drop.yaml") != std::string::npos, r.err);
    CHECK(r.err.find("field 'network.dropout': line 4") != std::string::npos);
    CHECK(r.err.find("--set") == std::string::npos);
  }
}

TEST_CASE("plare run --sweep: shards run disjoint units, plare report merges their seeds") {
  temp_dir d;
  // one method, the sweep over two seeds: two units, one per shard
  std::string base = tiny_config;
  base = replace(
      base, "  - name: oracle-cpl\n    labels: oracle\n    schedule: {bc_steps: 8, warmup: 4}\n",
      "");
  // shorter still: 12 updates, evaluated at 0 and 12
  base =
      replace(replace(replace(base, "steps: 24", "steps: 12"), "eval_every: 8", "eval_every: 12"),
              "{bc_steps: 8, warmup: 4}", "{bc_steps: 4, warmup: 2}");
  write(d.path / "base.yaml", base);
  write(d.path / "sweep.yaml", "config: base.yaml\nout: " + (d.path / "sw").string() +
                                   "\ngrid:\n  methods: [plare]\n  seeds: [1, 2]\n");
  const auto a =
      run("run --sweep " + (d.path / "sweep.yaml").string() + " --shard 1/2 --quiet --json");
  REQUIRE_MESSAGE(a.code == 0, a.err);
  CHECK(last_json_line(a.out)["runs"].size() == 1);
  CHECK(fs::exists(d.path / "sw" / "method=plare,seed=1" / "train" / "plare" / "seed1"));
  CHECK(!fs::exists(d.path / "sw" / "method=plare,seed=2"));
  const auto b =
      run("run --sweep " + (d.path / "sweep.yaml").string() + " --shard 2/2 --quiet --json");
  REQUIRE_MESSAGE(b.code == 0, b.err);
  CHECK(fs::exists(d.path / "sw" / "method=plare,seed=2" / "train" / "plare" / "seed2"));
  const auto r =
      run("report --runs " + (d.path / "sw/method=plare,seed=1/train/plare/seed1").string() + " " +
          (d.path / "sw/method=plare,seed=2/train/plare/seed2").string() + " --window 2 --json");
  REQUIRE_MESSAGE(r.code == 0, r.err);
  CHECK(last_json_line(r.out)["runs"] == 2);
  const auto bad = run("run --sweep " + (d.path / "sweep.yaml").string() + " --shard 3/2 --quiet");
  CHECK(bad.code == 2);
  CHECK(bad.err.find("--shard") != std::string::npos);
}
