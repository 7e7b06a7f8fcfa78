// SPDX-License-Identifier: MIT
// The translation unit that builds the tests' precompiled header (tests/pch.hpp).
