// Binds command-line options to the fields of the library's options structs
// (BuildOptions, PrepareOptions, ...): the default --help shows is the
// field's value when bound, i.e. the library default, and a given value is
// written into the field. The CLI holds no second copy of any default, so a
// changed library default changes the CLI (tests/tools/cli_defaults_test.cc).
#pragma once

#include <initializer_list>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

namespace evortho::tools {

// The text CLI11 shows for a default value (as capture_default_str does).
template <typename T>
std::string DefaultText(const T& value) {
  std::ostringstream ss;
  ss << value;
  return ss.str();
}

// (name, value) pairs of an enum from its library Name function, in the
// order given (the order --help lists them).
template <typename E, typename NameFn>
std::vector<std::pair<std::string, E>> NamedValues(std::initializer_list<E> values, NameFn name) {
  std::vector<std::pair<std::string, E>> out;
  for (E v : values) out.emplace_back(name(v), v);
  return out;
}

class OptionBinder {
 public:
  explicit OptionBinder(CLI::App* app) : app_(app) {}
  CLI::App* app() const { return app_; }

  // A number or text option read into `field`; shows its default.
  template <typename T>
  CLI::Option* Value(const std::string& name, T* field, const std::string& help) {
    return app_->add_option(name, *field, help)->capture_default_str();
  }
  // Same without showing a default (paths: empty = none; optional values).
  template <typename T>
  CLI::Option* Optional(const std::string& name, T* field, const std::string& help) {
    return app_->add_option(name, *field, help);
  }

  // An optional value: set only when given; no default shown.
  template <typename T>
  CLI::Option* Optional(const std::string& name, std::optional<T>* field, const std::string& help) {
    return app_->add_option_function<T>(
        name, [field](const T& v) { *field = v; }, help);
  }

  // An enum spelled by name: the choices are `names`, the default shown is
  // the name of the field's value.
  template <typename E>
  CLI::Option* Enum(const std::string& name, E* field,
                    const std::vector<std::pair<std::string, E>>& names, const std::string& help) {
    std::vector<std::string> choices;
    std::string current;
    for (const auto& [text, value] : names) {
      choices.push_back(text);
      if (value == *field) current = text;
    }
    auto* opt = app_->add_option_function<std::string>(
        name,
        [field, names](const std::string& text) {
          for (const auto& [t, value] : names)
            if (t == text) *field = value;
        },
        help);
    opt->check(CLI::IsMember(choices));
    opt->default_str(current);
    return opt;
  }

  // A value given in other units than the field's: field = value * scale
  // (ms -> s: scale 1e-3); shows field / scale.
  CLI::Option* Scaled(const std::string& name, double* field, double scale,
                      const std::string& help) {
    auto* opt = app_->add_option_function<double>(
        name, [field, scale](double v) { *field = v * scale; }, help);
    opt->default_str(DefaultText(*field / scale));
    return opt;
  }

  // A list given as one comma-separated word; `none` (or an empty word)
  // = the empty list. Shows the field's list.
  CLI::Option* CommaList(const std::string& name, std::vector<std::string>* field,
                         const std::string& none, const std::string& help) {
    std::string current;
    for (const std::string& s : *field) current += (current.empty() ? "" : ",") + s;
    auto* opt = app_->add_option_function<std::string>(
        name,
        [field, none](const std::string& text) {
          field->clear();
          if (text == none || text.empty()) return;
          std::stringstream ss(text);
          std::string m;
          while (std::getline(ss, m, ','))
            if (!m.empty()) field->push_back(m);
        },
        help);
    opt->default_str(current.empty() ? none : current);
    return opt;
  }

  // A flag that sets `field` to `value_when_given` (--no-x: false).
  CLI::Option* Flag(const std::string& name, bool* field, bool value_when_given,
                    const std::string& help) {
    return app_->add_flag_callback(
        name, [field, value_when_given]() { *field = value_when_given; }, help);
  }

 private:
  CLI::App* app_;
};

}  // namespace evortho::tools
