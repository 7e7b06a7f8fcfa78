// SPDX-License-Identifier: MIT
// Including an io header while linking only plare::core stops at a one-line #error.
#include <plare/io/npy.hpp>

int main() { return 0; }
