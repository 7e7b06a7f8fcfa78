// SPDX-License-Identifier: MIT
// The inline namespace's OpenMP tag (config.hpp): a translation unit built without OpenMP and
// one built with it, linked into one executable, keep their own inline bodies. Through function
// pointers, so inlining cannot hide it: without the tag both would name the same symbol and the
// linker would keep one body for both.
#include <doctest/doctest.h>

#include <plare/core/parallel.hpp>

using plare_test_count_fn = int (*)() noexcept;
plare_test_count_fn plare_test_serial_thread_count();  // abi_serial.cpp, without OpenMP

TEST_CASE("a serial and an OpenMP translation unit in one executable keep their own plare code") {
  const plare_test_count_fn serial = plare_test_serial_thread_count();
  const plare_test_count_fn here = &plare::detail::thread_count;
  const bool same_function = serial == here;  // (doctest cannot print function pointers)
  CHECK(serial() == 1);
#ifdef _OPENMP
  CHECK_FALSE(same_function);
  Eigen::setNbThreads(2);
  CHECK(here() == 2);
  CHECK(serial() == 1);
#else
  CHECK(same_function);  // both serial: one body, as before
#endif
}

TEST_CASE("training_threads: the public count is the training step's, following Eigen's setting") {
  const int before = Eigen::nbThreads();
#ifdef _OPENMP
  for (int n : {1, 2, 3}) {
    Eigen::setNbThreads(n);
    CHECK(plare::training_threads() == n);
    CHECK(plare::training_threads() == plare::detail::thread_count());
  }
#else
  CHECK(plare::training_threads() == 1);
#endif
  Eigen::setNbThreads(before);
}
