// SPDX-License-Identifier: MIT
/// @file core/preference.hpp
/// @brief The preference dataset: labelled pairs of segments, with the teacher that labelled
///        each pair and its raw answer text.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "plare/core/label.hpp"
#include "plare/core/segment.hpp"

PLARE_BEGIN_NAMESPACE

/// One labelled pair.
struct preference_record {
  pair_ref pair;
  label value;
  std::string teacher;  ///< the teacher's name (with its settings, e.g. "noisy(oracle:return)")
  std::string raw;      ///< the raw answer text (empty for scripted teachers)
};

/// Counts of labels by kind.
struct label_counts {
  index first = 0, second = 0, equal = 0;
  index total() const noexcept { return first + second + equal; }
  double equal_rate() const noexcept {
    return total() ? static_cast<double>(equal) / static_cast<double>(total()) : 0.0;
  }
};

/// Labelled pairs plus what they were made from.
struct preference_dataset {
  std::vector<preference_record> records;
  /// The trajectory dataset the pairs index into (a path, as given when labelling).
  std::string source_dataset;
  /// Settings of the labelling run (a JSON object as text).
  std::string settings_json = "{}";

  index size() const noexcept { return static_cast<index>(records.size()); }

  label_counts counts() const noexcept {
    label_counts c;
    for (const auto& r : records) {
      switch (r.value.value) {
        case preference::first:
          ++c.first;
          break;
        case preference::second:
          ++c.second;
          break;
        case preference::equal:
          ++c.equal;
          break;
      }
    }
    return c;
  }

  /// Checks every pair against `ds`: episode in range, segment inside its episode.
  /// @throws data_error naming `file` (the preference dataset's path) and `pairs[k]`.
  template <Real Scalar>
  void validate_against(const trajectory_dataset<Scalar>& ds,
                        const std::string& file = "preference dataset") const {
    for (std::size_t i = 0; i < records.size(); ++i)
      for (const auto* s : {&records[i].pair.first, &records[i].pair.second})
        if (auto p = detail::check_segment_ref(ds, *s)) [[unlikely]]
          throw data_error(file, "pairs[" + std::to_string(i) + "]", p.what);
  }
};

PLARE_END_NAMESPACE
