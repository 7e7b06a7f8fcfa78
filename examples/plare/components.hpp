// SPDX-License-Identifier: MIT
// The program's registries of pluggable parts (the library's built-ins plus whatever a linked
// file registers) and the bridge from their typed options to command-line options.
//
// A new teacher for `plare label`: one file with its factory and one line,
//   static plare_cli::teacher_registrar reg{{"name", "help", {options...}, factory}};
// linked into the program; its options become `plare label --OPTION`s.
#pragma once

#include <CLI/CLI.hpp>
#include <map>
#include <plare/filter/registry.hpp>
#include <plare/label/samplers.hpp>
#include <plare/select/registry.hpp>
#include <plare/io/teacher_registry.hpp>
#include <string>
#include <vector>

namespace plare_cli {

plare::io::teacher_registry& teachers();
plare::label_filter_registry& label_filters();
plare::frame_selector_registry& frame_selectors();
plare::pair_sampler_registry<double>& pair_samplers();

/// Static registration, one line in the file that defines the part.
struct teacher_registrar {
  explicit teacher_registrar(plare::io::teacher_registry::entry e) { teachers().add(std::move(e)); }
};
struct label_filter_registrar {
  explicit label_filter_registrar(plare::label_filter_registry::entry e) {
    label_filters().add(std::move(e));
  }
};
struct frame_selector_registrar {
  explicit frame_selector_registrar(plare::frame_selector_registry::entry e) {
    frame_selectors().add(std::move(e));
  }
};

/// "oracle (ground truth ...), noisy (...)": the entries of a registry for an option's help.
template <class Registry>
std::string describe_entries(const Registry& r) {
  std::string s;
  for (const auto& [name, e] : r.entries()) s += (s.empty() ? "" : "; ") + name + ": " + e.help;
  return s;
}
template <class Registry>
std::vector<std::string> entry_names(const Registry& r) {
  std::vector<std::string> v;
  for (const auto& [name, e] : r.entries()) v.push_back(name);
  return v;
}

/// The command-line options of every entry of one registry, declared on a subcommand (an option
/// several entries share, like the teachers' --score, once), and the values the user gave.
class registry_options {
 public:
  /// Declares `--NAME` for each typed option of each entry of `r`; `selector` is the option that
  /// picks the entry ("--teacher"), named in the help.
  template <class Registry>
  void declare(CLI::App& app, const Registry& r, const std::string& selector) {
    selector_ = selector;
    for (const auto& [entry_name, e] : r.entries())
      for (const auto& spec : e.options) {
        auto it = slots_.find(spec.name);
        if (it != slots_.end()) {
          if (it->second.type != spec.type)
            throw plare::internal_error(r.part() + " option --" + spec.name +
                                        " is declared with two types");
          it->second.owners.push_back(entry_name);
          continue;
        }
        if (app.get_option_no_throw("--" + spec.name))
          throw plare::internal_error(r.part() + " '" + entry_name + "' option --" + spec.name +
                                      " clashes with an option of 'plare " + app.get_name() + "'");
        slot& s = slots_[spec.name];
        s.type = spec.type;
        s.owners.push_back(entry_name);
        s.spec = spec;
      }
    for (auto& [name, s] : slots_) {
      std::string owners;
      for (const auto& o : s.owners) owners += (owners.empty() ? "" : ", ") + o;
      const std::string help = s.spec.help + " [" + selector + " " + owners + "]";
      const std::string flag = "--" + name;
      switch (s.type) {
        case plare::option_type::flag:
          s.opt = app.add_flag(flag, s.flag, help);
          break;
        case plare::option_type::integer:
          s.opt = app.add_option(flag, s.integer, help);
          break;
        case plare::option_type::real:
          s.opt = app.add_option(flag, s.real, help);
          break;
        case plare::option_type::text:
          s.opt = app.add_option(flag, s.text, help);
          break;
      }
      if (s.type == plare::option_type::integer || s.type == plare::option_type::real) {
        const double lo = s.spec.min, hi = s.spec.max;
        if (std::isfinite(lo) && std::isfinite(hi))
          s.opt->check(CLI::Range(lo, hi));
        else if (std::isfinite(lo) || std::isfinite(hi))
          s.opt->check(CLI::Validator(
              [lo, hi](std::string& in) -> std::string {
                try {
                  std::size_t used = 0;
                  const double v = std::stod(in, &used);
                  if (used == in.size() && v >= lo && v <= hi) return {};
                } catch (const std::exception&) {
                }
                return "Value " + in + " not " +
                       (std::isfinite(lo) ? ">= " + plain(lo) : "<= " + plain(hi));
              },
              std::isfinite(lo) ? ">= " + plain(lo) : "<= " + plain(hi)));
      }
      if (!s.spec.choices.empty()) s.opt->check(CLI::IsMember(s.spec.choices));
      if (s.spec.fallback && s.type != plare::option_type::flag)
        s.opt->default_str(plain(*s.spec.fallback));
    }
  }

  /// The options given for entry `name`; one given that `name` does not have is a usage_error.
  template <class Registry>
  plare::option_values given(const Registry& r, const std::string& name) const {
    const auto& e = r.find(name);
    plare::option_values out;
    for (const auto& [opt_name, s] : slots_) {
      if (!s.opt || s.opt->count() == 0) continue;
      bool mine = false;
      for (const auto& spec : e.options) mine = mine || spec.name == opt_name;
      if (!mine) {
        std::string owners;
        for (const auto& o : s.owners) owners += (owners.empty() ? "" : ", ") + o;
        throw plare::usage_error(
            "--" + opt_name, "is an option of " + selector_ + " " + owners + ", not of " + name);
      }
      switch (s.type) {
        case plare::option_type::flag:
          out.set(opt_name, s.flag);
          break;
        case plare::option_type::integer:
          out.set(opt_name, s.integer);
          break;
        case plare::option_type::real:
          out.set(opt_name, s.real);
          break;
        case plare::option_type::text:
          out.set(opt_name, s.text);
          break;
      }
    }
    return out;
  }

 private:
  static std::string plain(const plare::option_value& v) {
    if (const auto* d = std::get_if<double>(&v)) {
      std::ostringstream o;
      o << *d;
      return o.str();
    }
    if (const auto* i = std::get_if<long long>(&v)) return std::to_string(*i);
    if (const auto* t = std::get_if<std::string>(&v)) return *t;
    return std::get<bool>(v) ? "true" : "false";
  }
  struct slot {
    plare::option_type type = plare::option_type::real;
    plare::option_spec spec;
    std::vector<std::string> owners;
    double real = 0;
    long long integer = 0;
    std::string text;
    bool flag = false;
    CLI::Option* opt = nullptr;
  };
  std::string selector_;
  std::map<std::string, slot> slots_;
};

/// `r.make(name, given, ctx...)`, with a usage_error about one of the entry's options renamed to
/// its command-line flag ("accuracy" -> "--accuracy"), so the message names what the user typed.
template <class Registry, class... Context>
auto make_from(const Registry& r, const std::string& name, const plare::option_values& given,
               Context&&... ctx) {
  try {
    return r.make(name, given, std::forward<Context>(ctx)...);
  } catch (const plare::usage_error& e) {
    for (const auto& spec : r.find(name).options)
      if (spec.name == e.option()) throw plare::usage_error("--" + spec.name, e.reason());
    throw;
  }
}

}  // namespace plare_cli
