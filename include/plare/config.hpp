// SPDX-License-Identifier: MIT
/// @file config.hpp
/// @brief Version macros and the versioned inline namespace of plare.
#pragma once

#define PLARE_VERSION_MAJOR 0
#define PLARE_VERSION_MINOR 1
#define PLARE_VERSION_PATCH 0
#define PLARE_VERSION_STRING "0.1.0"

/// The inline namespace carries the version, so objects built against two plare versions fail to
/// link instead of silently mixing layouts (nlohmann-json's lesson).
#define PLARE_BEGIN_NAMESPACE \
  namespace plare {           \
  inline namespace v0_1 {
#define PLARE_END_NAMESPACE \
  }                         \
  }
