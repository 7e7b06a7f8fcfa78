// SPDX-License-Identifier: MIT
#include "components.hpp"

namespace plare_cli {
// function-local statics: a registrar in another file may run before or after this file's own
// static initialisation, and gets a constructed registry either way
plare::io::teacher_registry& teachers() {
  static plare::io::teacher_registry r = plare::io::builtin_teachers();
  return r;
}
plare::label_filter_registry& label_filters() {
  static plare::label_filter_registry r = plare::builtin_label_filters();
  return r;
}
plare::frame_selector_registry& frame_selectors() {
  static plare::frame_selector_registry r = plare::builtin_frame_selectors();
  return r;
}
plare::pair_sampler_registry<double>& pair_samplers() {
  static plare::pair_sampler_registry<double> r = plare::builtin_pair_samplers<double>();
  return r;
}
}  // namespace plare_cli
