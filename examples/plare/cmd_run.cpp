// SPDX-License-Identifier: MIT
// `plare run CONFIG.yaml`: generate -> label -> train (methods x seeds, evaluating as CPL does)
// -> report, from one YAML file laid out like CPL's configs (issue 20). Each stage is the
// subcommand of the same name run in this process (its option table is the configuration's key
// table: one source of truth for names, types, ranges and defaults), so it reuses what is on
// disk and resumes what a kill interrupted exactly as the subcommand does.
//
// The run folder (--out, default out/NAME for CONFIG NAME.yaml):
//   config.yaml         the effective configuration: every key, given or its default
//   stages/*.json       one record per stage invocation: its arguments, done or not, its summary
//                       (stages/report.json too: the report runs again on every resume)
//   data/               the dataset (plare generate)
//   labels/L/, L.labels the preference dataset and label store of labeller L (teacher, oracle)
//   train/M/seedS/      the training run of method M and seed S (plare train: checkpoint/,
//                       evaluations.jsonl and .csv, log.csv, train_log.jsonl)
//   report.json, .md    the report over the seeds of each method (plare report)
// so `plare report --runs RUN/train/M/seed*` merges any runs' seeds, sweeps' included.
//
// A configuration that differs from the one a run folder was started with is refused, naming
// the key and its line, when the key feeds a stage that has already started there (its record
// exists): what is on disk would no longer be what the configuration says. A key that feeds only
// stages that have not started yet (a new method or seed, the report's window) is taken.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <plare/io/durable.hpp>
#include <set>
#include <sstream>

#include "cli.hpp"
#include "components.hpp"
#include "csv_log.hpp"
#include "gemini.hpp"
#include "guards.hpp"
#include "tasks.hpp"

// named, not anonymous: the unity build of the program (PLARE_UNITY_PROGRAM) joins every cmd_*.cpp
namespace plare_cli::run_cmd {

namespace fs = std::filesystem;

struct run_options {
  std::string config, out, sweep, shard;
  std::vector<std::string> sets;
  bool list_keys = false;
};

// ------------------------------------------------------------------------------------------
// The key table: which subcommand option each configuration key is.

/// Options of a subcommand that `plare run` sets itself (paths, the seed, the algorithm), so
/// they are no keys of the configuration.
const std::set<std::string>& controlled(const std::string& command) {
  static const std::map<std::string, std::set<std::string>> m = {
      {"generate", {"task", "seed", "out", "force", "help", "json", "quiet"}},
      {"label", {"dataset", "seed", "out", "store", "force", "teacher", "help", "json", "quiet"}},
      {"train",
       {"dataset", "labels", "label-key", "out", "seed", "algo", "force", "stop-at", "help", "json",
        "quiet"}},
      {"report", {"runs", "help", "json", "quiet"}}};
  const auto it = m.find(command);
  if (it == m.end()) throw plare::internal_error("plare run has no stage of command " + command);
  return it->second;
}

/// The sections of the configuration that hold `plare train` options other than alg_kwargs
/// (CPL's layout: the network, the schedule, the trainer's loop); every other train option is
/// an alg_kwargs key.
const std::map<std::string, std::vector<std::string>>& train_sections() {
  static const std::map<std::string, std::vector<std::string>> m = {
      {"network", {"hidden", "dropout"}},
      {"schedule", {"steps", "bc-steps", "warmup", "scale-schedule", "lr", "weight-decay"}},
      {"trainer",
       {"batch", "eval-every", "eval-episodes", "checkpoint-every", "log-every", "val-fraction"}}};
  return m;
}

std::string section_of_train_option(const std::string& name) {
  for (const auto& [section, names] : train_sections())
    if (std::find(names.begin(), names.end(), name) != names.end()) return section;
  return "alg_kwargs";
}

std::string to_flag(const std::string& key) {
  std::string s = key;
  std::replace(s.begin(), s.end(), '_', '-');
  return s;
}
std::string to_key(const std::string& flag) {
  std::string s = flag;
  std::replace(s.begin(), s.end(), '-', '_');
  return s;
}

const plare_cli::command& find_command(const std::string& name) {
  for (const auto& c : plare_cli::registry())
    if (c.name == name) return c;
  throw plare::internal_error("the plare program has no '" + name + "' command");
}

/// The options of `app` and of its option groups (CLI11 keeps a group's options in the group).
std::vector<const CLI::Option*> all_options(CLI::App& app) {
  std::vector<const CLI::Option*> out;
  for (const CLI::Option* o : app.get_options()) out.push_back(o);
  for (CLI::App* g : app.get_subcommands([](CLI::App* a) { return a->get_name().empty(); }))
    for (const CLI::Option* o : g->get_options()) out.push_back(o);
  return out;
}

/// A subcommand's option table, declared on a private CLI11 app (as `plare NAME` declares it).
struct command_app {
  CLI::App app;
  std::function<plare_cli::summary()> runner;
  explicit command_app(const std::string& name) : app("plare " + name) {
    runner = find_command(name).setup(app);
  }
  /// The options `plare run` lets the configuration set, in the table's order.
  std::vector<const CLI::Option*> keys(const std::string& command) {
    std::vector<const CLI::Option*> out;
    for (const CLI::Option* o : all_options(app)) {
      const std::string n = o->get_name(false, true);
      if (n.empty() || n.rfind("--", 0) != 0) continue;
      if (controlled(command).contains(n.substr(2))) continue;
      out.push_back(o);
    }
    return out;
  }
};

bool is_flag(const CLI::Option* o) { return o->get_expected_max() == 0; }

/// The names of the registered teachers' own options ("accuracy", "equal-rate", "score", ...)
/// and of the VLM teachers' (--teacher gemini / openai).
std::set<std::string> teacher_option_names(std::set<std::string>* vlm = nullptr) {
  std::set<std::string> s;
  for (const auto& [name, e] : plare_cli::teachers().entries())
    for (const auto& spec : e.options) s.insert(spec.name);
#ifdef PLARE_CLI_HAS_GEMINI
  CLI::App tmp;
  plare_cli::gemini_cli_options g;
  plare_cli::add_gemini_options(tmp, g);
  for (const CLI::Option* o : all_options(tmp)) {
    const std::string n = o->get_name(false, true);
    if (n.rfind("--", 0) == 0 && n != "--help") {
      s.insert(n.substr(2));
      if (vlm) vlm->insert(n.substr(2));
    }
  }
#endif
  return s;
}

// ------------------------------------------------------------------------------------------
// Reading the configuration.

/// Where a value came from: "FILE" and a line, or "--set".
struct origin {
  std::string file;
  int line = 0;  ///< 1-based; 0 for --set
  std::string describe() const {
    return line > 0 ? file + ":" + std::to_string(line) : std::string("--set");
  }
};

/// A refused configuration: names the file, the key and the line (yaml-cpp's Mark).
[[noreturn]] void refuse(const origin& at, const std::string& key, const std::string& what) {
  if (at.line == 0) throw plare::usage_error("--set", key + ": " + what);
  throw plare::data_error(at.file, key, "line " + std::to_string(at.line) + ": " + what);
}

/// YAML requires the keys of a mapping to be unique, but yaml-cpp keeps both of `alpha: 1` and
/// `alpha: 2`: plare would pass the option twice, or silently take one. Refused here, anywhere
/// in the document, with both lines (an explicit stack: the depth is the document's). Aliases
/// are walked where they are used, so a document of nested aliases ("a billion laughs") would
/// be walked for hours: over 100000 nodes is refused (a configuration has a few hundred).
inline void refuse_repeated_keys(const std::string& file, const YAML::Node& root) {
  std::vector<std::pair<YAML::Node, std::string>> todo{{root, ""}};
  for (std::size_t visited = 0; !todo.empty(); ++visited) {
    if (visited > 100000)
      refuse({file, 1}, "(top level)",
             "expands to over 100000 values (aliases of aliases?); a configuration has a few "
             "hundred");
    const auto [n, path] = todo.back();
    todo.pop_back();
    if (n.IsMap()) {
      std::map<std::string, int> seen;  // key -> its line
      for (const auto& kv : n) {
        if (!kv.first.IsScalar()) continue;  // read_config refuses these, naming the key
        const std::string key = path.empty() ? kv.first.Scalar() : path + "." + kv.first.Scalar();
        const int line = kv.first.Mark().is_null() ? 0 : kv.first.Mark().line + 1;
        if (const auto [it, fresh] = seen.emplace(kv.first.Scalar(), line); !fresh)
          refuse({file, line}, key,
                 "is given twice (first on line " + std::to_string(it->second) + ")");
        todo.emplace_back(kv.second, key);
      }
    } else if (n.IsSequence()) {
      for (std::size_t i = 0; i < n.size(); ++i)
        todo.emplace_back(n[i], path + "[" + std::to_string(i) + "]");
    }
  }
}

class config_file {
 public:
  config_file(std::string file, YAML::Node root) : file_(std::move(file)), root_(std::move(root)) {}

  static config_file load(const std::string& file) {
    if (!fs::exists(file)) throw plare::usage_error("CONFIG", file + " does not exist");
    try {
      YAML::Node n = YAML::LoadFile(file);
      if (n.IsNull()) n = YAML::Node(YAML::NodeType::Map);
      if (!n.IsMap()) refuse({file, n.Mark().line + 1}, "(top level)", "must be a mapping of keys");
      refuse_repeated_keys(file, n);
      return {file, n};
    } catch (const YAML::ParserException& e) {
      throw plare::data_error(file, "", "line " + std::to_string(e.mark.line + 1) + ": " + e.msg);
    } catch (const YAML::BadFile& e) {
      throw plare::data_error(file, "", std::string("cannot be read: ") + e.what());
    }
  }

  /// `--set a.b=value`: the value is YAML (`--set seeds=[1,2]`). `from`: where the assignment
  /// was written (a sweep's grid key), so that a refusal of its value names that file and line;
  /// by default the command line's --set.
  void set(const std::string& assignment, const origin& from = {}) {
    const auto eq = assignment.find('=');
    if (eq == std::string::npos || eq == 0) {
      if (from.line > 0) refuse(from, assignment, "is not KEY=VALUE");
      throw plare::usage_error("--set", "'" + assignment + "' is not KEY=VALUE");
    }
    const std::string key = assignment.substr(0, eq);
    YAML::Node value;
    try {
      value = YAML::Load(assignment.substr(eq + 1));
    } catch (const YAML::ParserException& e) {
      refuse(from, key, "'" + assignment.substr(eq + 1) + "' is not a YAML value: " + e.msg);
    }
    std::vector<std::string> path;
    for (std::size_t pos = 0;;) {
      const auto dot = key.find('.', pos);
      path.push_back(key.substr(pos, dot == std::string::npos ? std::string::npos : dot - pos));
      if (dot == std::string::npos) break;
      pos = dot + 1;
    }
    // yaml-cpp's operator[] on a non-const node is by reference: walk and create maps
    std::vector<YAML::Node> chain{root_};
    for (std::size_t i = 0; i + 1 < path.size(); ++i) {
      YAML::Node next = chain.back()[path[i]];
      if (!next.IsDefined() || next.IsNull()) {
        chain.back()[path[i]] = YAML::Node(YAML::NodeType::Map);
        next = chain.back()[path[i]];
      }
      if (!next.IsMap()) refuse(from, key, path[i] + " is not a section");
      chain.push_back(next);
    }
    chain.back()[path.back()] = value;
    set_keys_[key] = from;
  }

  const YAML::Node& root() const { return root_; }
  const std::string& file() const { return file_; }

  origin at(const YAML::Node& n, const std::string& key) const {
    if (const auto it = set_keys_.find(key); it != set_keys_.end()) return it->second;
    const auto m = n.Mark();
    return {file_, m.is_null() ? 0 : m.line + 1};
  }

 private:
  std::string file_;
  YAML::Node root_;
  std::map<std::string, origin> set_keys_;  ///< the keys set after loading, and from where
};

/// One option of a subcommand as the configuration gives it.
struct setting {
  std::string key;   ///< "dataset.episodes"
  std::string flag;  ///< "--episodes"
  std::string value;
  bool is_flag = false;
  origin at;
};

/// A mapping key's text. YAML allows any node as a key (`? [a, b] : 1`); plare's keys are
/// names, and yaml-cpp's conversion of another node would throw its own exception.
std::string key_text(const config_file& cf, const YAML::Node& k, const std::string& where) {
  if (!k.IsScalar())
    refuse(cf.at(k, where), where, "has a key that is not a name (a list or a mapping as a key)");
  return k.Scalar();
}

/// A scalar's text, a sequence of scalars joined by commas (`hidden: [256, 256]`).
std::string value_text(const config_file& cf, const YAML::Node& n, const std::string& key) {
  if (n.IsScalar()) return n.Scalar();
  if (n.IsSequence()) {
    std::string s;
    for (const auto& item : n) {
      if (!item.IsScalar()) refuse(cf.at(item, key), key, "must be a list of values");
      s += (s.empty() ? "" : ",") + item.Scalar();
    }
    return s;
  }
  refuse(cf.at(n, key), key, "must be a value, not a mapping");
}

/// Checks one key's value against its option: CLI11 converts and validates it exactly as on the
/// command line (a fresh option table each time, so one key's error is that key's).
void check_setting(const std::string& command, const setting& s) {
  command_app c(command);
  std::vector<std::string> args = {"plare-" + command};
  if (s.is_flag) {
    if (s.value != "true" && s.value != "false")
      refuse(s.at, s.key, "'" + s.value + "' is not true or false");
    if (s.value == "false") return;
    args.push_back(s.flag);
  } else {
    // the type first, in words (CLI11's range check would print the type's whole range)
    const std::string type = c.app.get_option(s.flag)->get_type_name();
    const bool integer = type.rfind("INT", 0) == 0 || type.rfind("UINT", 0) == 0;
    if (integer || type.rfind("FLOAT", 0) == 0) {
      std::size_t used = 0;
      bool ok = false;
      try {
        if (integer)
          (void)std::stoll(s.value, &used);
        else
          (void)std::stod(s.value, &used);
        ok = used == s.value.size();
      } catch (const std::exception&) {
      }
      if (!ok)
        refuse(s.at, s.key, "'" + s.value + "' is not " + (integer ? "an integer" : "a number"));
    }
    args.push_back(s.flag);
    args.push_back(s.value);
  }
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  try {
    c.app.parse(static_cast<int>(argv.size()), argv.data());
  } catch (const CLI::RequiredError&) {  // the options run sets: not this key's business
  } catch (const CLI::ParseError& e) {
    std::string msg = e.what();
    refuse(s.at, s.key, "'" + s.value + "' is refused: " + msg);
  }
  try {
    plare_cli::check_numeric_options(c.app);
  } catch (const plare::usage_error& e) {
    refuse(s.at, s.key, "'" + s.value + "' " + e.reason());
  }
}

/// The settings of one section (a YAML mapping) for `command`; `accept(name)` says whether an
/// option of the command is a key of this section (else the reason it is not).
template <class Accept>
std::vector<setting> read_section(const config_file& cf, const YAML::Node& section,
                                  const std::string& prefix, const std::string& command,
                                  Accept accept, const std::set<std::string>& skip = {}) {
  std::vector<setting> out;
  if (!section.IsDefined() || section.IsNull()) return out;
  if (!section.IsMap()) refuse(cf.at(section, prefix), prefix, "must be a mapping of keys");
  command_app c(command);
  std::map<std::string, const CLI::Option*> options;
  for (const CLI::Option* o : c.keys(command)) options[o->get_name(false, true).substr(2)] = o;
  for (const auto& kv : section) {
    const std::string name = key_text(cf, kv.first, prefix);
    if (skip.contains(name)) continue;
    const std::string key = prefix + "." + name;
    const origin at = cf.at(kv.first, key);
    if (name.find('-') != std::string::npos)
      refuse(at, key, "keys are snake_case: " + to_key(name));
    const auto it = options.find(to_flag(name));
    if (it == options.end()) {
      std::string known;
      for (const auto& [n, o] : options)
        if (accept(n).empty()) known += (known.empty() ? "" : ", ") + to_key(n);
      refuse(at, key, "unknown key (the keys of " + prefix + ": " + known + ")");
    }
    if (const std::string why = accept(it->first); !why.empty()) refuse(at, key, why);
    if (kv.second.IsNull()) continue;  // `key: ~`: the option's default
    setting s{key, "--" + it->first, value_text(cf, kv.second, key), is_flag(it->second),
              cf.at(kv.second, key)};
    check_setting(command, s);
    out.push_back(std::move(s));
  }
  return out;
}

/// A method: a name, its algorithm, its labeller and its train settings.
struct method {
  std::string name, alg, labels;
  std::vector<setting>
      train;  ///< alg_kwargs, network, schedule, trainer (the method's over the top level's)
};

/// The whole configuration, read and checked.
struct run_config {
  std::string file, task;
  std::uint64_t seed = 1;
  std::vector<std::uint64_t> seeds;
  std::vector<setting> dataset, labels, teacher, oracle, report;
  std::string teacher_name;
  origin teacher_at;
  std::vector<method> methods;
  std::vector<std::string> labellers;  ///< the labellers the methods use, in first-use order
};

std::uint64_t read_seed(const config_file& cf, const YAML::Node& n, const std::string& key) {
  if (!n.IsScalar()) refuse(cf.at(n, key), key, "must be a non-negative integer");
  const std::string t = n.Scalar();
  std::size_t used = 0;
  try {
    if (!t.empty() && t[0] != '-') {
      const unsigned long long v = std::stoull(t, &used);
      if (used == t.size()) return v;
    }
  } catch (const std::exception&) {
  }
  refuse(cf.at(n, key), key, "'" + t + "' is not a non-negative integer");
}

std::string read_name(const config_file& cf, const YAML::Node& n, const std::string& key) {
  if (!n.IsScalar() || n.Scalar().empty()) refuse(cf.at(n, key), key, "must be a name");
  const std::string t = n.Scalar();
  for (char ch : t)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '-' || ch == '_'))
      refuse(cf.at(n, key), key, "'" + t + "' is not a name (letters, digits, - and _)");
  return t;
}

/// Settings `over` replace those of `base` with the same option.
std::vector<setting> merged(std::vector<setting> base, const std::vector<setting>& over) {
  for (const auto& s : over) {
    std::erase_if(base, [&](const setting& b) { return b.flag == s.flag; });
    base.push_back(s);
  }
  return base;
}

std::vector<setting> read_train_sections(const config_file& cf, const YAML::Node& parent,
                                         const std::string& prefix) {
  std::vector<setting> out;
  for (const std::string section : {"alg_kwargs", "network", "schedule", "trainer"}) {
    const std::string key = prefix.empty() ? section : prefix + "." + section;
    auto part = read_section(cf, parent[section], key, "train", [&](const std::string& n) {
      const std::string home = section_of_train_option(n);
      return home == section ? std::string() : "is a key of " + home + ", not of " + section;
    });
    out.insert(out.end(), part.begin(), part.end());
  }
  return out;
}

run_config read_config(const config_file& cf) {
  static const std::set<std::string> top = {
      "task", "seed",       "seeds",   "dataset",  "labels",  "teacher", "oracle",
      "alg",  "alg_kwargs", "network", "schedule", "trainer", "methods", "report"};
  const YAML::Node& root = cf.root();
  run_config rc;
  rc.file = cf.file();
  for (const auto& kv : root) {
    const std::string name = key_text(cf, kv.first, "(top level)");
    if (!top.contains(name)) {
      std::string known;
      for (const auto& t : top) known += (known.empty() ? "" : ", ") + t;
      refuse(cf.at(kv.first, name), name, "unknown key (the top-level keys: " + known + ")");
    }
  }
  if (!root["task"])
    refuse({cf.file(), 1}, "task", "is required (" + plare_cli::tasks().names() + ")");
  rc.task = read_name(cf, root["task"], "task");
  if (!plare_cli::tasks().contains(rc.task))
    refuse(cf.at(root["task"], "task"), "task",
           "'" + rc.task + "' is not a task of this program (" + plare_cli::tasks().names() + ")");
  if (root["seed"]) rc.seed = read_seed(cf, root["seed"], "seed");
  if (const auto s = root["seeds"]; s) {
    if (s.IsScalar())
      rc.seeds.push_back(read_seed(cf, s, "seeds"));
    else if (s.IsSequence() && s.size() > 0)
      for (const auto& item : s) rc.seeds.push_back(read_seed(cf, item, "seeds"));
    else
      refuse(cf.at(s, "seeds"), "seeds", "must be a non-empty list of training seeds");
    std::set<std::uint64_t> unique(rc.seeds.begin(), rc.seeds.end());
    if (unique.size() != rc.seeds.size()) refuse(cf.at(s, "seeds"), "seeds", "lists a seed twice");
  } else {
    rc.seeds.push_back(rc.seed);
  }
  auto any = [](const std::string&) { return std::string(); };
  rc.dataset = read_section(cf, root["dataset"], "dataset", "generate", any);
  std::set<std::string> vlm_options;
  const auto teacher_opts = teacher_option_names(&vlm_options);
  rc.labels = read_section(cf, root["labels"], "labels", "label", [&](const std::string& n) {
    return teacher_opts.contains(n) ? "is an option of the teacher: a key of teacher (or oracle)"
                                    : std::string();
  });
  // teacher: `name` picks the registered teacher (label's --teacher, its default when absent)
  const YAML::Node teacher = root["teacher"];
  {
    command_app c("label");
    rc.teacher_name = c.app.get_option("--teacher")->get_default_str();
  }
  if (teacher.IsDefined() && !teacher.IsNull()) {
    if (!teacher.IsMap()) refuse(cf.at(teacher, "teacher"), "teacher", "must be a mapping of keys");
    for (const auto& kv : teacher) {
      if (key_text(cf, kv.first, "teacher") == "name") {
        rc.teacher_name = read_name(cf, kv.second, "teacher.name");
        rc.teacher_at = cf.at(kv.second, "teacher.name");
        setting s{"teacher.name", "--teacher", rc.teacher_name, false, rc.teacher_at};
        check_setting("label", s);
      }
    }
  }
  auto teacher_section = [&](const YAML::Node& node, const std::string& prefix,
                             const std::string& tname) {
    const bool vlm = tname == "gemini" || tname == "openai";
    std::set<std::string> own;
    if (!vlm)
      for (const auto& spec : plare_cli::teachers().find(tname).options) own.insert(spec.name);
    return read_section(cf, node, prefix, "label",
                        [&](const std::string& n) {
                          if (vlm ? vlm_options.contains(n) : own.contains(n)) return std::string();
                          std::string known;
                          for (const auto& o : vlm ? vlm_options : own)
                            known += (known.empty() ? "" : ", ") + to_key(o);
                          return "is not an option of the " + tname + " teacher (its keys: name" +
                                 (known.empty() ? std::string() : ", " + known) + ")";
                        },
                        {"name"});
  };
  rc.teacher = teacher_section(teacher, "teacher", rc.teacher_name);
  if (root["oracle"] && root["oracle"].IsMap() && root["oracle"]["name"])
    refuse(cf.at(root["oracle"]["name"], "oracle.name"), "oracle.name",
           "the oracle is the oracle teacher; its keys are its options");
  rc.oracle = teacher_section(root["oracle"], "oracle", "oracle");
  rc.report = read_section(cf, root["report"], "report", "report", any);

  std::string alg = "cpl";
  auto check_alg = [&](const YAML::Node& n, const std::string& key) {
    const std::string a = read_name(cf, n, key);
    check_setting("train", {key, "--algo", a, false, cf.at(n, key)});
    return a;
  };
  if (root["alg"]) alg = check_alg(root["alg"], "alg");
  const auto top_train = read_train_sections(cf, root, "");
  const YAML::Node methods = root["methods"];
  if (!methods.IsDefined() || methods.IsNull()) {
    rc.methods.push_back({alg, alg, "teacher", top_train});
  } else {
    if (!methods.IsSequence() || methods.size() == 0)
      refuse(cf.at(methods, "methods"), "methods", "must be a non-empty list of methods");
    std::set<std::string> names;
    for (std::size_t i = 0; i < methods.size(); ++i) {
      const YAML::Node m = methods[i];
      const std::string mk = "methods[" + std::to_string(i) + "]";
      if (!m.IsMap()) refuse(cf.at(m, mk), mk, "must be a mapping (name, alg, labels, ...)");
      for (const auto& kv : m) {
        static const std::set<std::string> keys = {"name",    "alg",      "labels", "alg_kwargs",
                                                   "network", "schedule", "trainer"};
        const std::string k = key_text(cf, kv.first, mk);
        if (!keys.contains(k))
          refuse(cf.at(kv.first, mk + "." + k), mk + "." + k,
                 "unknown key (a method's keys: name, alg, labels, alg_kwargs, network, schedule, "
                 "trainer)");
      }
      method me;
      if (!m["name"]) refuse(cf.at(m, mk), mk + ".name", "is required");
      me.name = read_name(cf, m["name"], mk + ".name");
      if (!names.insert(me.name).second)
        refuse(cf.at(m["name"], mk + ".name"), mk + ".name", "'" + me.name + "' is used twice");
      me.alg = m["alg"] ? check_alg(m["alg"], mk + ".alg") : alg;
      me.labels = m["labels"] ? read_name(cf, m["labels"], mk + ".labels") : "teacher";
      if (me.labels != "teacher" && me.labels != "oracle")
        refuse(cf.at(m["labels"], mk + ".labels"), mk + ".labels",
               "'" + me.labels + "' is neither teacher (the teacher section's) nor oracle");
      me.train = merged(top_train, read_train_sections(cf, m, mk));
      rc.methods.push_back(std::move(me));
    }
  }
  for (const auto& m : rc.methods)
    if (std::find(rc.labellers.begin(), rc.labellers.end(), m.labels) == rc.labellers.end())
      rc.labellers.push_back(m.labels);
  return rc;
}

// ------------------------------------------------------------------------------------------
// The stages.

/// One invocation of a subcommand: its arguments and the settings they came from.
struct stage {
  std::string id;                  ///< "generate", "label-teacher", "train-plare-seed1"
  std::string command;             ///< "generate", "label", "train"
  std::vector<std::string> fixed;  ///< the arguments run sets (paths, seed, algorithm)
  std::vector<setting> settings;
  std::string depends_on;  ///< the stage whose output this one reads
  std::string file;        ///< the configuration's file (for a missing required key)
};

std::vector<std::string> arguments(const stage& s) {
  std::vector<std::string> a = s.fixed;
  for (const auto& st : s.settings) {
    if (st.is_flag) {
      if (st.value == "true") a.push_back(st.flag);
    } else {
      a.push_back(st.flag);
      a.push_back(st.value);
    }
  }
  return a;
}

struct run_layout {
  fs::path root;
  fs::path data() const { return root / "data"; }
  fs::path labels(const std::string& l) const { return root / "labels" / l; }
  fs::path train(const std::string& m, std::uint64_t seed) const {
    return root / "train" / m / ("seed" + std::to_string(seed));
  }
  fs::path record(const std::string& id) const { return root / "stages" / (id + ".json"); }
};

std::vector<stage> plan(const run_config& rc, const run_layout& L) {
  std::vector<stage> out;
  const std::string seed = std::to_string(rc.seed);
  out.push_back({"generate",
                 "generate",
                 {"--task", rc.task, "--seed", seed, "--out", L.data().string()},
                 rc.dataset,
                 "",
                 rc.file});
  for (const auto& l : rc.labellers) {
    stage s{"label-" + l,
            "label",
            {"--dataset", L.data().string(), "--seed", seed, "--out", L.labels(l).string(),
             "--teacher", l == "oracle" ? std::string("oracle") : rc.teacher_name},
            rc.labels,
            "generate",
            rc.file};
    const auto& t = l == "oracle" ? rc.oracle : rc.teacher;
    s.settings.insert(s.settings.end(), t.begin(), t.end());
    if (l == "teacher" && rc.teacher_at.line > 0)
      s.settings.push_back({"teacher.name", "", rc.teacher_name, false, rc.teacher_at});
    out.push_back(std::move(s));
  }
  for (const auto& m : rc.methods)
    for (const auto sd : rc.seeds)
      out.push_back(
          {"train-" + m.name + "-seed" + std::to_string(sd),
           "train",
           {"--dataset", L.data().string(), "--labels", L.labels(m.labels).string(), "--algo",
            m.alg, "--seed", std::to_string(sd), "--out", L.train(m.name, sd).string()},
           m.train,
           "label-" + m.labels,
           rc.file});
  return out;
}

/// The key -> value map a stage record keeps (what a later configuration is compared with).
nlohmann::json keyed(const stage& s) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& st : s.settings) j[st.key] = st.value;
  return j;
}

/// The stage's arguments without the settings that name no option (teacher.name is in fixed).
std::vector<std::string> stage_args(const stage& s) {
  stage t = s;
  std::erase_if(t.settings, [](const setting& st) { return st.flag.empty(); });
  return arguments(t);
}

plare_cli::summary invoke(const stage& s, bool preflight, const std::string& task) {
  command_app c(s.command);
  const auto args = stage_args(s);
  std::vector<std::string> full = {"plare-" + s.command};
  full.insert(full.end(), args.begin(), args.end());
  std::vector<const char*> argv;
  for (const auto& a : full) argv.push_back(a.c_str());
  try {
    c.app.parse(static_cast<int>(argv.size()), argv.data());
    plare_cli::check_numeric_options(c.app);
  } catch (const CLI::RequiredError& e) {
    // "--episodes is required": the key of the section that holds the command's options
    std::string what = e.what();
    const std::string section = s.command == "generate" ? "dataset"
                                : s.command == "label"  ? "labels"
                                                        : s.command;
    const auto dash = what.find("--");
    std::string key = section;
    if (dash != std::string::npos) {
      const auto end = what.find_first_of(" ,", dash);
      key = section + "." +
            to_key(what.substr(dash + 2, end == std::string::npos ? end : end - dash - 2));
    }
    throw plare::data_error(s.file, key, "is required (stage " + s.id + ")");
  } catch (const CLI::ParseError& e) {
    throw plare::internal_error("plare run built bad arguments for " + s.command + ": " + e.what());
  }
  auto& g = plare_cli::options();
  g.preflight = preflight;
  g.preflight_task = task;
  struct reset {
    ~reset() { plare_cli::options().preflight = false; }
  } r;
  try {
    return c.runner();
  } catch (const plare::usage_error& e) {
    // a combination of keys the command refuses: name the key of the option it names
    for (const auto& st : s.settings)
      if (!st.flag.empty() && st.flag == e.option()) refuse(st.at, st.key, e.reason());
    throw;
  }
}

nlohmann::json read_record(const fs::path& f) {
  std::ifstream in(f);
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw plare::data_error(f.string(), "", std::string("is not a stage record: ") + e.what());
  }
}

void write_record(const fs::path& f, const stage& s, bool done, const plare_cli::summary& sum) {
  fs::create_directories(f.parent_path());
  nlohmann::json j = {
      {"format", "plare.run-stage"}, {"format_version", 1}, {"stage", s.id}, {"command", s.command},
      {"arguments", stage_args(s)},  {"config", keyed(s)},  {"done", done}};
  if (done) j["summary"] = sum;
  plare::io::write_file_atomic(f, j.dump(2) + "\n");
}

/// Refuses a configuration that changes a stage that has started in this folder.
void require_unchanged(const run_config& rc, const stage& s, const fs::path& rec_file) {
  if (!fs::exists(rec_file)) return;
  const auto rec = read_record(rec_file);
  if (rec.value("arguments", nlohmann::json()) == nlohmann::json(stage_args(s))) return;
  const auto old = rec.value("config", nlohmann::json::object());
  const auto now = keyed(s);
  auto said = [](const nlohmann::json& v) {
    return v.is_null() ? std::string("not given (its default)") : "'" + v.get<std::string>() + "'";
  };
  const std::string why = " in the run folder's " + rec_file.string() + " (the " + s.id +
                          " stage has started there); what is on disk would " +
                          "no longer be what the configuration says: use another --out";
  for (const auto& st : s.settings) {
    const auto was = old.contains(st.key) ? old[st.key] : nlohmann::json();
    if (was != nlohmann::json(st.value))
      refuse(st.at, st.key, "is '" + st.value + "' here but " + said(was) + why);
  }
  for (const auto& [key, was] : old.items())
    if (!now.contains(key))
      throw plare::data_error(
          rc.file, key,
          "is not given here (its default) but '" + was.get<std::string>() + "'" + why);
  throw plare::data_error(rc.file, "",
                          "the " + s.id + " stage's arguments differ from those" + why);
}

// ------------------------------------------------------------------------------------------
// The effective configuration and the key list.

/// Every key of the configuration with its default (the option table's), for `--list-keys`
/// (examples/configs/README.md) and config.yaml.
struct key_row {
  std::string section, key, type, def, help;
};

std::vector<key_row> all_keys() {
  std::vector<key_row> rows;
  auto add = [&](const std::string& command, auto section_of) {
    command_app c(command);
    for (const CLI::Option* o : c.keys(command)) {
      const std::string n = o->get_name(false, true).substr(2);
      const std::string section = section_of(n);
      if (section.empty()) continue;
      rows.push_back({section, to_key(n), is_flag(o) ? "flag (true/false)" : o->get_type_name(),
                      is_flag(o)          ? "false"
                      : o->get_required() ? "(required)"
                                          : o->get_default_str(),
                      o->get_description()});
    }
  };
  add("generate", [](const std::string&) { return std::string("dataset"); });
  std::set<std::string> vlm;
  const auto topts = teacher_option_names(&vlm);
  add("label", [&](const std::string& n) {
    if (!topts.contains(n)) return std::string("labels");
    return std::string(vlm.contains(n) ? "teacher (gemini, openai)" : "teacher / oracle");
  });
  add("train", [](const std::string& n) { return section_of_train_option(n); });
  add("report", [](const std::string&) { return std::string("report"); });
  return rows;
}

void write_effective_config(const run_config& rc, const std::vector<stage>& stages,
                            const run_layout& L) {
  YAML::Emitter e;
  e << YAML::Comment(
           "the effective configuration of this run folder (plare run): every key given, and "
           "the defaults (null: the command's own, e.g. the task's) of the rest")
    << YAML::Newline;
  e << YAML::BeginMap;
  e << YAML::Key << "task" << YAML::Value << rc.task;
  e << YAML::Key << "seed" << YAML::Value << rc.seed;
  e << YAML::Key << "seeds" << YAML::Value << YAML::Flow << rc.seeds;
  auto section = [&](const std::string& name, const std::string& command,
                     const std::vector<setting>& given, auto belongs,
                     const std::string& teacher = {}) {
    command_app c(command);
    e << YAML::Key << name << YAML::Value << YAML::BeginMap;
    if (!teacher.empty()) e << YAML::Key << "name" << YAML::Value << teacher;
    for (const CLI::Option* o : c.keys(command)) {
      const std::string n = o->get_name(false, true).substr(2);
      if (!belongs(n)) continue;
      std::optional<std::string> v;
      for (const auto& s : given)
        if (s.flag == "--" + n) v = s.value;
      if (!v && is_flag(o)) v = "false";
      if (!v && !o->get_default_str().empty()) v = o->get_default_str();
      e << YAML::Key << to_key(n) << YAML::Value;
      if (v)
        e << *v;
      else
        e << YAML::Null;
    }
    e << YAML::EndMap;
  };
  section("dataset", "generate", rc.dataset, [](const std::string&) { return true; });
  const auto topts = teacher_option_names();
  section("labels", "label", rc.labels, [&](const std::string& n) { return !topts.contains(n); });
  std::set<std::string> own;
  if (rc.teacher_name != "gemini" && rc.teacher_name != "openai")
    for (const auto& spec : plare_cli::teachers().find(rc.teacher_name).options)
      own.insert(spec.name);
  section(
      "teacher", "label", rc.teacher,
      [&](const std::string& n) {
        return own.contains(n) || std::any_of(rc.teacher.begin(), rc.teacher.end(),
                                              [&](const setting& s) { return s.flag == "--" + n; });
      },
      rc.teacher_name);
  std::set<std::string> oracle_own;
  for (const auto& spec : plare_cli::teachers().find("oracle").options)
    oracle_own.insert(spec.name);
  section("oracle", "label", rc.oracle,
          [&](const std::string& n) { return oracle_own.contains(n); });
  e << YAML::Key << "methods" << YAML::Value << YAML::BeginSeq;
  for (const auto& m : rc.methods) {
    e << YAML::BeginMap << YAML::Key << "name" << YAML::Value << m.name << YAML::Key << "alg"
      << YAML::Value << m.alg << YAML::Key << "labels" << YAML::Value << m.labels;
    for (const std::string sec : {"alg_kwargs", "network", "schedule", "trainer"})
      section(sec, "train", m.train,
              [&](const std::string& n) { return section_of_train_option(n) == sec; });
    e << YAML::EndMap;
  }
  e << YAML::EndSeq;
  section("report", "report", rc.report, [](const std::string&) { return true; });
  e << YAML::EndMap;
  (void)stages;
  plare::io::write_file_atomic(L.root / "config.yaml", std::string(e.c_str()) + "\n");
}

// ------------------------------------------------------------------------------------------
// The report.

/// The report over each method's seeds (`plare report`, in this process), as JSON and as a
/// Markdown table; returns the table.
std::string report(const run_config& rc, const run_layout& L) {
  nlohmann::json all = nlohmann::json::object();
  std::string md =
      "| task | method | seeds | max over a window (mean +- std) | last point (mean) | last loss "
      "(mean) |\n|---|---|---|---|---|---|\n";
  for (const auto& m : rc.methods) {
    stage s{"report-" + m.name, "report", {"--runs"}, rc.report, "", rc.file};
    for (const auto sd : rc.seeds) s.fixed.push_back(L.train(m.name, sd).string());
    const auto sum = invoke(s, false, rc.task);
    // the last evaluation point and the last logged loss of each seed, from the CSV logs
    // (verified as they are read: a torn or corrupt line is an error naming it)
    double last_success = 0, last_loss = 0;
    int losses = 0;
    for (const auto sd : rc.seeds) {
      const auto ev = plare_cli::read_csv_log(L.train(m.name, sd) / "evaluations.csv",
                                              plare_cli::evaluation_csv_columns());
      if (!ev.rows.empty()) last_success += ev.rows.back()[2];
      const auto lg =
          plare_cli::read_csv_log(L.train(m.name, sd) / "log.csv", plare_cli::train_csv_columns());
      if (!lg.rows.empty()) {
        last_loss += lg.rows.back()[1];
        ++losses;
      }
    }
    const double n = static_cast<double>(rc.seeds.size());
    nlohmann::json j = sum;
    // runs named relative to the run folder: a run folder resumed, moved or copied elsewhere
    // gives the same report.json (plare report itself names them as given on its command line)
    if (j.contains("groups") && j["groups"].is_array())
      for (auto& g : j["groups"])
        if (g.contains("runs") && g["runs"].is_array())
          for (auto& r : g["runs"])
            if (r.is_string())
              r = fs::path(r.get<std::string>()).lexically_relative(L.root).generic_string();
    j["last_success_mean"] = last_success / n;
    if (losses > 0) j["last_loss_mean"] = last_loss / losses;
    all[m.name] = j;
    char row[320];
    std::snprintf(row, sizeof row, "| %s | %s | %zu | %.1f +- %.1f %% | %.1f %% | %s |\n",
                  rc.task.c_str(), m.name.c_str(), rc.seeds.size(), 100.0 * sum.value("max", 0.0),
                  100.0 * sum.value("std", 0.0), 100.0 * last_success / n,
                  losses > 0 ? std::to_string(last_loss / losses).substr(0, 6).c_str() : "-");
    md += row;
  }
  plare::io::write_file_atomic(L.root / "report.json", all.dump(2) + "\n");
  plare::io::write_file_atomic(L.root / "report.md", md);
  return md;
}

// ------------------------------------------------------------------------------------------

/// Before anything runs: every stage's options as its command checks them without its inputs
/// (the combinations a single key cannot show: a warm-up past the end of the schedule, ...),
/// and the report's (its runs do not exist yet: the options are parsed, not run).
void preflight(const run_config& rc, const std::vector<stage>& stages) {
  for (const auto& s : stages) invoke(s, true, rc.task);
  stage r{"report", "report", {"--runs", "x"}, rc.report, "", rc.file};
  command_app c("report");
  auto args = stage_args(r);
  args.insert(args.begin(), "plare-report");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  try {
    c.app.parse(static_cast<int>(argv.size()), argv.data());
  } catch (const CLI::ParseError& e) {  // read_section checked each key: not the user's error
    throw plare::internal_error("plare run built bad arguments for report: " +
                                std::string(e.what()));
  }
}

plare_cli::summary run_one(const config_file& cf, const fs::path& out) {
  const run_config rc = read_config(cf);
  const run_layout L{out};
  const auto stages = plan(rc, L);
  preflight(rc, stages);
  auto lock = plare::io::artifact_lock::acquire(out, "--out");
  for (const auto& s : stages) require_unchanged(rc, s, L.record(s.id));
  fs::create_directories(out);
  write_effective_config(rc, stages, L);

  nlohmann::json stage_summary = nlohmann::json::array();
  for (const auto& s : stages) {
    const fs::path rec = L.record(s.id);
    if (fs::exists(rec)) {
      const auto r = read_record(rec);
      if (r.value("done", false)) {
        stage_summary.push_back({{"stage", s.id}, {"ran", false}});
        plare_cli::say("plare run: " + s.id + " is done in " + out.string() + " (kept)");
        continue;
      }
    }
    write_record(rec, s, false, {});
    plare_cli::say("plare run: " + s.id + " (plare " + s.command + ")");
    stage t = s;
    // a dataset a kill left half-written is never there (generate commits it whole at the
    // end); one a kill left whole but unrecorded is made again, identically
    if (s.command == "generate" && fs::exists(L.data())) t.fixed.push_back("--force");
    auto sum = invoke(t, false, rc.task);
    write_record(rec, s, true, sum);
    stage_summary.push_back({{"stage", s.id}, {"ran", true}});
  }
  // the report is a stage with a record as well (started, then done), so a kill inside it is
  // seen like any other stage's; it always runs again, since it reads every method's runs and a
  // method or seed may have been added. A kill leaves report.json and .md whole or absent
  // (written atomically).
  const stage rep{"report", "report", {}, rc.report, "", rc.file};
  write_record(L.record(rep.id), rep, false, {});
  const std::string md = report(rc, L);
  write_record(L.record(rep.id), rep, true, {});
  plare_cli::say("");
  plare_cli::say(md);
  plare_cli::say("report: " + (L.root / "report.md").string() + " (and report.json)");
  return {{"command", "run"},
          {"out", out.string()},
          {"config", cf.file()},
          {"stages", stage_summary},
          {"report", nlohmann::json::parse(std::ifstream(L.root / "report.json"))}};
}

// ------------------------------------------------------------------------------------------
// Sweeps.

/// One unit of a sweep: its folder name and its overrides.
struct unit {
  std::string name;
  std::vector<std::string> sets;
  std::vector<origin> at;  ///< where each of `sets` is in the sweep file
};

/// A sweep file: `config` (the base configuration, relative to the sweep file), `out` (the
/// folder of the units, default: the sweep's name under out/), and `grid`, an ordered mapping
/// from a configuration key (dotted, as for --set) to its list of values. `methods` in the grid
/// lists method names of the base configuration; `seeds` lists training seeds. The units are the
/// product, in the grid's order (the last key fastest): one independent run folder each,
/// OUT/k1=v1,k2=v2,.../ (methods and seeds as method=NAME, seed=S).
struct sweep_file {
  std::string file, config, out;
  std::vector<unit> units;
};

/// More runs than a sweep of this program could ever finish (each run trains a policy).
inline constexpr std::size_t max_sweep_units = 10000;

sweep_file read_sweep(const std::string& file, const std::string& out_override) {
  config_file cf = config_file::load(file);
  const YAML::Node& root = cf.root();
  sweep_file sw;
  sw.file = file;
  for (const auto& kv : root) {
    const std::string k = key_text(cf, kv.first, "(top level)");
    if (k != "config" && k != "out" && k != "grid")
      refuse(cf.at(kv.first, k), k, "unknown key (a sweep's keys: config, out, grid)");
  }
  if (!root["config"] || !root["config"].IsScalar())
    refuse({file, 1}, "config", "is required: the base configuration's file");
  sw.config = (fs::path(file).parent_path() / root["config"].Scalar()).string();
  sw.out = root["out"] && root["out"].IsScalar()
               ? root["out"].Scalar()
               : (fs::path("out") / fs::path(file).stem()).string();
  if (!out_override.empty()) sw.out = out_override;
  const YAML::Node grid = root["grid"];
  if (!grid || !grid.IsMap() || grid.size() == 0)
    refuse(cf.at(root, "grid"), "grid", "is required: a mapping from keys to lists of values");
  sw.units.push_back({"", {}, {}});
  for (const auto& kv : grid) {
    const std::string key = key_text(cf, kv.first, "grid");
    if (!kv.second.IsSequence() || kv.second.size() == 0)
      refuse(cf.at(kv.second, "grid." + key), "grid." + key, "must be a non-empty list of values");
    // the grid is a product (20 keys of 3 values are 3.5 billion runs): refused before the
    // units are made
    if (const std::size_t n = sw.units.size() * kv.second.size(); n > max_sweep_units)
      refuse(cf.at(kv.first, "grid." + key), "grid." + key,
             "makes the grid " + std::to_string(n) + " runs, over the " +
                 std::to_string(max_sweep_units) + " a sweep may have");
    std::vector<unit> next;
    for (const auto& u : sw.units)
      for (const auto& v : kv.second) {
        if (!v.IsScalar())
          refuse(cf.at(v, "grid." + key), "grid." + key, "the values must be scalars");
        const std::string val = v.Scalar();
        unit w = u;
        const std::string tag = key == "methods" ? "method" : key == "seeds" ? "seed" : key;
        w.name += (w.name.empty() ? "" : ",") + tag + "=" + val;
        w.sets.push_back(key + "=" + val);
        w.at.push_back(cf.at(v, "grid." + key));
        next.push_back(std::move(w));
      }
    sw.units = std::move(next);
  }
  return sw;
}

/// `--shard i/n`: the units whose index is i - 1 modulo n (a stable assignment: the grid's
/// order, not the disk's).
std::pair<long long, long long> parse_shard(const std::string& s) {
  const auto slash = s.find('/');
  try {
    if (slash != std::string::npos) {
      std::size_t a = 0, b = 0;
      const long long i = std::stoll(s.substr(0, slash), &a);
      const long long n = std::stoll(s.substr(slash + 1), &b);
      if (a == slash && b == s.size() - slash - 1 && n >= 1 && i >= 1 && i <= n) return {i, n};
    }
  } catch (const std::exception&) {
  }
  throw plare::usage_error("--shard", "'" + s + "' is not I/N with 1 <= I <= N");
}

/// A method list of one name: the base configuration's method of that name alone.
void select_method(config_file& cf, const std::string& name, const std::string& sweep) {
  YAML::Node root = cf.root();
  const YAML::Node methods = root["methods"];
  if (!methods || !methods.IsSequence())
    throw plare::data_error(sweep, "grid.methods",
                            "the base configuration " + cf.file() + " lists no methods");
  YAML::Node keep(YAML::NodeType::Sequence);
  for (const auto& m : methods)
    if (m.IsMap() && m["name"] && m["name"].IsScalar() && m["name"].Scalar() == name)
      keep.push_back(m);
  if (keep.size() == 0)
    throw plare::data_error(sweep, "grid.methods",
                            "'" + name + "' is not a method of " + cf.file());
  root["methods"] = keep;
}

/// A sweep unit's configuration: the base file with the unit's keys (and --set's) set.
config_file unit_config(const sweep_file& sw, const unit& u, const std::string& sweep,
                        const std::vector<std::string>& sets) {
  config_file cf = config_file::load(sw.config);
  for (std::size_t i = 0; i < u.sets.size(); ++i) {
    const std::string& s = u.sets[i];
    if (s.rfind("methods=", 0) == 0)
      select_method(cf, s.substr(8), sweep);
    else
      cf.set(s, u.at[i]);
  }
  for (const auto& s : sets) cf.set(s);
  return cf;
}

plare_cli::summary run_sweep(const run_options& o) {
  const sweep_file sw = read_sweep(o.sweep, o.out);
  long long shard = 1, shards = 1;
  if (!o.shard.empty()) std::tie(shard, shards) = parse_shard(o.shard);
  // every unit's configuration is read and checked before any unit runs
  std::vector<std::pair<unit, config_file>> mine;
  for (std::size_t k = 0; k < sw.units.size(); ++k) {
    config_file cf = unit_config(sw, sw.units[k], o.sweep, o.sets);
    read_config(cf);
    if (static_cast<long long>(k) % shards == shard - 1) mine.emplace_back(sw.units[k], cf);
  }
  plare_cli::say("sweep " + o.sweep + ": " + std::to_string(sw.units.size()) + " runs, shard " +
                 std::to_string(shard) + "/" + std::to_string(shards) + " runs " +
                 std::to_string(mine.size()) + " of them in " + sw.out);
  nlohmann::json runs = nlohmann::json::array();
  for (const auto& [u, cf] : mine) {
    plare_cli::say("plare run: sweep unit " + u.name);
    runs.push_back(run_one(cf, fs::path(sw.out) / u.name));
  }
  return {{"command", "run"}, {"sweep", o.sweep}, {"out", sw.out}, {"units", sw.units.size()},
          {"shard", shard},   {"shards", shards}, {"runs", runs}};
}

plare_cli::summary run(const run_options& o) {
  if (o.list_keys) {
    std::string md = "| section | key | type | default | meaning |\n|---|---|---|---|---|\n";
    for (const auto& r : all_keys()) {
      std::string help = r.help;
      std::replace(help.begin(), help.end(), '|', '/');
      std::replace(help.begin(), help.end(), '\n', ' ');
      md += "| " + r.section + " | `" + r.key + "` | " + r.type + " | " +
            (r.def.empty()           ? "(the command's, see the meaning)"
             : r.def == "(required)" ? r.def
                                     : "`" + r.def + "`") +
            " | " + help + " |\n";
    }
    std::cout << md;
    return {{"command", "run"}, {"keys", all_keys().size()}};
  }
  if (!o.sweep.empty()) {
    if (!o.config.empty())
      throw plare::usage_error("--sweep", "takes the place of CONFIG; give one of them");
    return run_sweep(o);
  }
  if (o.config.empty()) throw plare::usage_error("CONFIG", "is required (or --sweep FILE)");
  if (!o.shard.empty()) throw plare::usage_error("--shard", "goes with --sweep");
  config_file cf = config_file::load(o.config);
  for (const auto& s : o.sets) cf.set(s);
  const fs::path out =
      o.out.empty() ? fs::path("out") / fs::path(o.config).stem() : fs::path(o.out);
  return run_one(cf, out);
}

}  // namespace plare_cli::run_cmd

namespace plare_cli {
void check_run_config(const std::string& file) {
  using namespace run_cmd;
  const run_config rc = read_config(config_file::load(file));
  preflight(rc, plan(rc, run_layout{fs::path(file).parent_path() / "out"}));
}

void check_run_sweep(const std::string& file) {
  using namespace run_cmd;
  const sweep_file sw = read_sweep(file, "");
  for (const auto& u : sw.units) read_config(unit_config(sw, u, file, {}));
}
}  // namespace plare_cli

namespace plare_cli::run_cmd {
plare_cli::registrar reg{
    {"run",
     "run a YAML configuration end to end: generate, label, train (methods x seeds), evaluate, "
     "report; resumable",
     [](CLI::App& app) {
       auto o = std::make_shared<run_options>();
       app.add_option(
           "CONFIG", o->config,
           "the configuration (examples/configs/*.yaml; keys: examples/configs/README.md)");
       app.add_option("--set", o->sets,
                      "override a key: --set schedule.steps=2000 (dotted; the value is YAML)")
           ->expected(1)
           ->take_all();
       app.add_option("--out", o->out,
                      "the run folder (default out/NAME for CONFIG NAME.yaml); rerun to resume")
           ->type_name("DIR");
       app.add_option("--sweep", o->sweep,
                      "a sweep file: a grid of keys over a base configuration, one run folder per "
                      "point (task x method x seed x option)");
       app.add_option("--shard", o->shard,
                      "with --sweep: run the I-th of N shards (I/N; units I, I+N, ...: Slurm "
                      "arrays, GNU parallel)");
       app.add_flag("--list-keys", o->list_keys,
                    "print every configuration key with its type and default (Markdown)");
       return [o] { return run(*o); };
     }}};

}  // namespace plare_cli::run_cmd
