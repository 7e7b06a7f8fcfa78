// SPDX-License-Identifier: MIT
/// @file nn/init.hpp
/// @brief Orthogonal initialisation (PyTorch's `orthogonal_`, which CPL's `ortho_init` uses).
#pragma once

#include <cmath>
#include <vector>

#include "plare/core/rng.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {
/// Orthonormalises the columns of the tall (rows >= cols) column-major `a` in place by modified
/// Gram-Schmidt, run twice ("twice is enough", Giraud et al.) so the result is orthonormal to
/// double precision even for 512 columns. The diagonal of the implied R is positive, which is
/// exactly PyTorch's sign correction `q *= sign(diag(r))`: the same distribution (Haar).
inline void orthonormalise_columns(double* a, index rows, index cols) {
  for (index j = 0; j < cols; ++j) {
    double* cj = a + j * rows;
    for (int pass = 0; pass < 2; ++pass) {
      for (index i = 0; i < j; ++i) {
        const double* ci = a + i * rows;
        double dot = 0;
        for (index r = 0; r < rows; ++r) dot += ci[r] * cj[r];
        for (index r = 0; r < rows; ++r) cj[r] -= dot * ci[r];
      }
    }
    double norm = 0;
    for (index r = 0; r < rows; ++r) norm += cj[r] * cj[r];
    norm = std::sqrt(norm);
    // a Gaussian matrix is full rank with probability 1; guard the measure-zero case anyway
    if (norm == 0) norm = 1;
    for (index r = 0; r < rows; ++r) cj[r] /= norm;
  }
}
}  // namespace detail

/// Fills the rows x cols column-major `w` with a random (semi-)orthogonal matrix times `gain`:
/// orthonormal columns if rows >= cols, orthonormal rows otherwise. Draws rows * cols standard
/// normals from `g` in column-major order of the (possibly transposed) tall matrix, so the
/// result depends only on the seed, the shape and the gain.
template <Real Scalar>
void orthogonal_init(Scalar* w, index rows, index cols, double gain, rng& g) {
  const bool tall = rows >= cols;
  const index r = tall ? rows : cols;  // the tall shape r x c
  const index c = tall ? cols : rows;
  std::vector<double> a(static_cast<std::size_t>(r * c));
  for (auto& x : a) x = normal(g);
  detail::orthonormalise_columns(a.data(), r, c);
  for (index j = 0; j < cols; ++j)
    for (index i = 0; i < rows; ++i) {
      const double v =
          tall ? a[static_cast<std::size_t>(j * r + i)] : a[static_cast<std::size_t>(i * r + j)];
      w[j * rows + i] = static_cast<Scalar>(gain * v);
    }
}

PLARE_END_NAMESPACE
