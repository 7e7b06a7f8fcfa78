// SPDX-License-Identifier: MIT
// The datasets the program reads: a plare dataset directory, or (with plare::npz) a CPL / PLARE
// segment file (.npz) with the labels it carries. One loader for info, label and train.
#pragma once

#include <functional>
#include <plare/core/dataset.hpp>
#include <plare/core/preference.hpp>
#include <plare/io/dataset_io.hpp>
#include <string>

#include "cli.hpp"

namespace plare_cli {

/// Whether `path` names a dataset file of another tool's format (`.npz`) rather than a plare
/// dataset directory.
bool is_dataset_file(const std::string& path);

/// A loaded dataset and what it carries.
template <plare::Real S>
struct dataset_input {
  plare::trajectory_dataset<S> ds;
  plare::io::artifact_info info;  ///< the manifest (or a description of the file) and its digest
  /// The labels the file carries under a key ("": its default, `vlm_label` then `label`), with
  /// `labels_info` receiving their record; empty for a plare directory.
  std::function<plare::preference_dataset(const std::string& key,
                                          plare::io::artifact_info* labels_info)>
      carried_labels;
  /// The name of the labels `carried_labels(key)` gives, for messages ("FILE.npz:vlm_label").
  std::function<std::string(const std::string& key)> carried_labels_name;
};

/// Loads `path` (see the file comment). @throws data_error naming the file (and member).
template <plare::Real S>
dataset_input<S> load_dataset_input(const std::string& path);

/// A VLM teacher needs to render the dataset's simulator states with plare's task models: a
/// dataset imported from another format (CPL's MetaWorld states, Minari, D4RL) says it cannot,
/// and why. @throws usage_error on --teacher naming the dataset and the reason.
template <plare::Real S>
void refuse_unrenderable(const plare::trajectory_dataset<S>& ds, const std::string& path,
                         const std::string& teacher);

/// `plare info` on a dataset file.
summary describe_dataset_file(const std::string& path);

}  // namespace plare_cli
