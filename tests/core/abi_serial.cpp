// SPDX-License-Identifier: MIT
// Compiled without OpenMP into the OpenMP-built test_core (tests/core/CMakeLists.txt): the
// address of this translation unit's plare::detail::thread_count, for abi_test.cpp.
#include <plare/core/parallel.hpp>

using plare_test_count_fn = int (*)() noexcept;
plare_test_count_fn plare_test_serial_thread_count() { return &plare::detail::thread_count; }
