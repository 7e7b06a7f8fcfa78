// SPDX-License-Identifier: MIT
/// @file core/registry.hpp
/// @brief Registries of pluggable parts by name: each entry is a factory with typed options and
///        help text, usable from C++ (`make("noisy", {{"flip", 0.1}}, ...)`) and from a program,
///        which declares its command-line options from `options()` (see examples/plare).
///
/// Teachers (`plare/io/teacher_registry.hpp`), label filters, frame selectors, pair samplers,
/// preference losses and optimizers each have one, in the role the task registry plays for
/// environments. Adding a part is one file with its factory and one `add` line.
#pragma once

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "plare/core/error.hpp"

PLARE_BEGIN_NAMESPACE

/// The value of one option: a flag, an integer, a real number or a text.
using option_value = std::variant<bool, long long, double, std::string>;

enum class option_type { flag, integer, real, text };

/// One typed option of a registered part. `name` is the key in C++ and the program's flag
/// without its dashes ("equal-rate" -> `--equal-rate`).
struct option_spec {
  std::string name;
  option_type type = option_type::real;
  std::string help;
  /// The value when not given; none: the option is unset unless given (`option_values::has`).
  std::optional<option_value> fallback;
  double min = -std::numeric_limits<double>::infinity();  ///< integer and real options, inclusive
  double max = std::numeric_limits<double>::infinity();
  std::vector<std::string> choices;  ///< text options: the allowed values (empty: any text)
};

/// Option builders: `real_option("flip", "probability of flipping a label", 0.0, 0, 1)`.
inline option_spec real_option(std::string name, std::string help, std::optional<double> fallback,
                               double min = -std::numeric_limits<double>::infinity(),
                               double max = std::numeric_limits<double>::infinity()) {
  option_spec s{std::move(name), option_type::real, std::move(help), std::nullopt, min, max, {}};
  if (fallback) s.fallback = *fallback;
  return s;
}
inline option_spec integer_option(std::string name, std::string help,
                                  std::optional<long long> fallback,
                                  double min = -std::numeric_limits<double>::infinity(),
                                  double max = std::numeric_limits<double>::infinity()) {
  option_spec s{std::move(name), option_type::integer, std::move(help), std::nullopt, min, max, {}};
  if (fallback) s.fallback = *fallback;
  return s;
}
inline option_spec text_option(std::string name, std::string help,
                               std::optional<std::string> fallback,
                               std::vector<std::string> choices = {}) {
  option_spec s{std::move(name),   option_type::text, std::move(help), std::nullopt, 0, 0,
                std::move(choices)};
  if (fallback) s.fallback = std::move(*fallback);
  return s;
}
inline option_spec flag_option(std::string name, std::string help) {
  return {std::move(name), option_type::flag, std::move(help), option_value(false), 0, 0, {}};
}

/// Option values by name. After `resolve`, every option with a fallback is present and every
/// value has its spec's type, range and choice.
class option_values {
 public:
  option_values() = default;
  option_values(std::initializer_list<std::pair<const std::string, option_value>> init)
      : values_(init) {}

  option_values& set(const std::string& name, option_value v) {
    values_[name] = std::move(v);
    return *this;
  }
  bool has(const std::string& name) const { return values_.count(name) != 0; }
  bool flag(const std::string& name) const { return get<bool>(name); }
  long long integer(const std::string& name) const { return get<long long>(name); }
  double real(const std::string& name) const { return get<double>(name); }
  const std::string& text(const std::string& name) const { return get<std::string>(name); }
  const std::map<std::string, option_value>& all() const noexcept { return values_; }

 private:
  template <class T>
  const T& get(const std::string& name) const {
    const auto it = values_.find(name);
    if (it == values_.end())
      throw internal_error("option '" + name + "' was read but has no value");
    const T* v = std::get_if<T>(&it->second);
    if (!v) throw internal_error("option '" + name + "' was read with another type than its spec");
    return *v;
  }
  std::map<std::string, option_value> values_;
};

namespace detail {
inline const char* type_name(option_type t) noexcept {
  switch (t) {
    case option_type::flag:
      return "a flag";
    case option_type::integer:
      return "an integer";
    case option_type::real:
      return "a number";
    default:
      return "a text";
  }
}
inline std::string show(const option_value& v) {
  if (const auto* b = std::get_if<bool>(&v)) return *b ? "true" : "false";
  if (const auto* i = std::get_if<long long>(&v)) return std::to_string(*i);
  if (const auto* d = std::get_if<double>(&v)) return std::to_string(*d);
  return "'" + std::get<std::string>(v) + "'";
}
}  // namespace detail

/// `given` checked against `specs` and completed with fallbacks. An unknown name, a value of the
/// wrong type, out of range or not among the choices is a `usage_error` naming the option as
/// `<part> '<entry>' option <name>`. An integer given for a real option is converted.
inline option_values resolve_options(const std::vector<option_spec>& specs,
                                     const option_values& given, const std::string& owner) {
  option_values out;
  std::map<std::string, const option_spec*> by_name;
  for (const auto& s : specs) by_name[s.name] = &s;
  for (const auto& [name, value] : given.all()) {
    const auto it = by_name.find(name);
    if (it == by_name.end()) {
      std::string known;
      for (const auto& s : specs) known += (known.empty() ? "" : ", ") + s.name;
      throw usage_error(name, owner + " has no option '" + name + "' (its options: " +
                                  (known.empty() ? std::string("none") : known) + ")");
    }
    const option_spec& s = *it->second;
    option_value v = value;
    if (s.type == option_type::real)
      if (const auto* i = std::get_if<long long>(&v)) v = static_cast<double>(*i);
    const bool type_ok = (s.type == option_type::flag && std::holds_alternative<bool>(v)) ||
                         (s.type == option_type::integer && std::holds_alternative<long long>(v)) ||
                         (s.type == option_type::real && std::holds_alternative<double>(v)) ||
                         (s.type == option_type::text && std::holds_alternative<std::string>(v));
    if (!type_ok)
      throw usage_error(
          name, owner + " expects " + detail::type_name(s.type) + ", got " + detail::show(v));
    if (s.type == option_type::integer || s.type == option_type::real) {
      const double x = s.type == option_type::real ? std::get<double>(v)
                                                   : static_cast<double>(std::get<long long>(v));
      if (!(x >= s.min && x <= s.max))  // NaN fails too
        throw usage_error(name, detail::show(v) + " is outside [" + std::to_string(s.min) + ", " +
                                    std::to_string(s.max) + "] (" + owner + ")");
    }
    if (s.type == option_type::text && !s.choices.empty()) {
      const auto& t = std::get<std::string>(v);
      bool found = false;
      std::string list;
      for (const auto& c : s.choices) {
        found = found || c == t;
        list += (list.empty() ? "" : ", ") + c;
      }
      if (!found) throw usage_error(name, "'" + t + "' is not one of " + list + " (" + owner + ")");
    }
    out.set(name, std::move(v));
  }
  for (const auto& s : specs)
    if (!out.has(s.name) && s.fallback) out.set(s.name, *s.fallback);
  return out;
}

template <class Signature>
class registry;

/// Named factories of `Product`, each with typed options and help text. `Context...` is what a
/// factory needs beside its options (a teacher: the dataset and the seed).
/// @code
/// plare::registry<plare::any_label_filter()> filters("label filter", "filter");
/// filters.add({"ignore-equal", "PLARE: equal pairs get weight 0", {},
///              [](const plare::option_values&) { return
///              plare::any_label_filter(plare::ignore_equal{}); }});
/// auto f = filters.make("ignore-equal", {});
/// @endcode
template <class Product, class... Context>
class registry<Product(Context...)> {
 public:
  using product_type = Product;
  using factory = std::function<Product(const option_values&, Context...)>;
  struct entry {
    std::string name;
    std::string help;  ///< one line, for `--help` and error messages
    std::vector<option_spec> options;
    factory make;
  };

  /// `part` names what is registered ("teacher"), `option` the option that picks one ("teacher":
  /// an unknown name is a usage_error of `option`).
  explicit registry(std::string part, std::string option)
      : part_(std::move(part)), option_(std::move(option)) {}

  /// Adds or replaces (a program may override a built-in) the entry `e.name`.
  registry& add(entry e) {
    if (e.name.empty() || !e.make)
      throw usage_error(option_, "a " + part_ + " needs a name and a factory");
    for (const auto& o : e.options)
      if (o.name.empty())
        throw usage_error(option_, part_ + " '" + e.name + "' has an option without a name");
    auto name = e.name;
    entries_[name] = std::move(e);
    return *this;
  }
  bool contains(const std::string& name) const { return entries_.count(name) != 0; }
  /// @throws usage_error naming `option()` and the known names if `name` is not registered.
  const entry& find(const std::string& name) const {
    const auto it = entries_.find(name);
    if (it == entries_.end())
      throw usage_error(option_, "unknown " + part_ + " '" + name + "' (known: " + names() + ")");
    return it->second;
  }
  /// Resolves `given` against the entry's options and calls its factory.
  Product make(const std::string& name, const option_values& given, Context... ctx) const {
    const entry& e = find(name);
    return e.make(resolve_options(e.options, given, part_ + " '" + name + "'"),
                  std::forward<Context>(ctx)...);
  }
  std::string names() const {
    std::string s;
    for (const auto& [k, v] : entries_) s += (s.empty() ? "" : ", ") + k;
    return s;
  }
  const std::map<std::string, entry>& entries() const noexcept { return entries_; }
  const std::string& part() const noexcept { return part_; }
  const std::string& option() const noexcept { return option_; }

 private:
  std::string part_, option_;
  std::map<std::string, entry> entries_;
};

PLARE_END_NAMESPACE
