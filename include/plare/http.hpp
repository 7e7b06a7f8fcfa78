// SPDX-License-Identifier: MIT
/// @file http.hpp
/// @brief The plare::http component in one include: the libcurl client; with plare::image also
///        the VLM teachers (Gemini, OpenAI-compatible servers), and with plare::io as well
///        Gemini's Batch API. Link plare::http (and plare::image, plare::io for those).
#pragma once

#if !defined(PLARE_HAS_HTTP)
#error "plare/http.hpp needs the plare::http CMake target (it defines PLARE_HAS_HTTP)"
#endif

#include "plare/http/base64.hpp"
#include "plare/http/client.hpp"
#include "plare/http/curl_global.hpp"
#if defined(PLARE_HAS_IMAGE)
#include "plare/http/gemini.hpp"
#include "plare/http/openai.hpp"
#include "plare/http/vlm_teacher.hpp"
#if defined(PLARE_HAS_IO)
#include "plare/http/batch.hpp"
#endif
#endif
