// SPDX-License-Identifier: MIT
/// @file concepts.hpp
/// @brief All of plare's concepts.
#pragma once

#include "plare/concepts/algorithm.hpp"
#include "plare/concepts/environment.hpp"
#include "plare/concepts/frame_selector.hpp"
#include "plare/concepts/label_filter.hpp"
#include "plare/concepts/loss.hpp"
#include "plare/concepts/optimizer.hpp"
#include "plare/concepts/pair_sampler.hpp"
#include "plare/concepts/policy.hpp"
#include "plare/concepts/schedule.hpp"
#include "plare/concepts/segment.hpp"
#include "plare/concepts/teacher.hpp"
