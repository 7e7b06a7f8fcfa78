// SPDX-License-Identifier: MIT
// plare::xtensor: xtensor reads the npy files plare::io writes, and plare's arrays as xt::xarray.
#include <doctest/doctest.h>

#include <plare/io/npy.hpp>
#include <plare/xtensor/xarray.hpp>
#include <xtensor/xnpy.hpp>

#include "io_test_util.hpp"

TEST_CASE("xtensor reads our npy files, and load_xarray gives the file's shape") {
  plare_test::temp_dir d("npyxt");
  std::vector<float> v = {1.5f, -2.0f, 3.25f, 4.0f, 5.0f, 6.5f};
  plare::io::write_npy(d.path / "v.npy", std::span<const float>(v), {2, 3});
  auto xa = xt::load_npy<float>((d.path / "v.npy").string());
  REQUIRE(xa.shape().size() == 2);
  CHECK(xa(1, 2) == 6.5f);
  auto xb = plare::xtensor::load_xarray<float>(d.path / "v.npy");
  REQUIRE(xb.shape().size() == 2);
  CHECK(xb.shape()[0] == 2);
  CHECK(xb.shape()[1] == 3);
  CHECK(xb(0, 1) == -2.0f);
  CHECK(xb(1, 0) == 4.0f);
}
