// SPDX-License-Identifier: MIT
/// @file io.hpp
/// @brief The plare::io component in one include: npy arrays, manifests and the durable commit
///        protocol, trajectory and preference datasets on disk, labelling runs, checkpoints and
///        compile-time experiments. Link plare::io.
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/io.hpp needs the plare::io CMake target (it defines PLARE_HAS_IO)"
#endif

#include "plare/io/checkpoint.hpp"
#include "plare/io/dataset_io.hpp"
#include "plare/io/durable.hpp"
#include "plare/io/experiment.hpp"
#include "plare/io/label_run.hpp"
#include "plare/io/label_store.hpp"
#include "plare/io/manifest.hpp"
#include "plare/io/npy.hpp"
#include "plare/io/teacher_registry.hpp"
