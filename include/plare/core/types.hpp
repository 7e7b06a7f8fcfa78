// SPDX-License-Identifier: MIT
/// @file core/types.hpp
/// @brief Scalar, index and matrix types shared by every plare header.
///
/// Data layout is part of the contract: one observation (or action) per column, column-major.
/// A batch of B segment pairs of L steps is a D x (2*B*L) matrix whose column
/// (k*L + t) is step t of segment k, where segments 0..B-1 are the first members of the pairs and
/// B..2B-1 the second members (see core/batch.hpp).
#pragma once

#include <Eigen/Core>
#include <concepts>
#include <cstdint>

#include "plare/config.hpp"
#include "plare/fwd.hpp"

PLARE_BEGIN_NAMESPACE

/// Index type: Eigen's, signed, so differences of indices never wrap.
using index = Eigen::Index;

// `Real`, the scalar types plare supports (float and double), is defined in plare/fwd.hpp.

template <Real S>
using matrix = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>;
template <Real S>
using vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;
template <Real S>
using row_vector = Eigen::Matrix<S, 1, Eigen::Dynamic>;

template <Real S>
using matrix_ref = Eigen::Ref<matrix<S>>;
template <Real S>
using const_matrix_ref = Eigen::Ref<const matrix<S>>;
template <Real S>
using vector_ref = Eigen::Ref<vector<S>>;
template <Real S>
using const_vector_ref = Eigen::Ref<const vector<S>>;

PLARE_END_NAMESPACE
