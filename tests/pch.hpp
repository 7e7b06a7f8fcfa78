// SPDX-License-Identifier: MIT
// The tests' precompiled header (PLARE_PCH_TESTS): the third-party and standard headers every
// test executable parses, parsed once per build instead of once per executable (about 6 s of
// CPU each: measured 7.5 s for these includes against 1.6 s through the .gch). Nothing of
// plare's own: the header self-containment checks must still see a plare header's missing
// include, so their generated sources are compiled without it.
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include <Eigen/Dense>
#include <doctest/doctest.h>
#if __has_include(<nlohmann/json.hpp>)
#include <nlohmann/json.hpp>
#endif
