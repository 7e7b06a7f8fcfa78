// SPDX-License-Identifier: MIT
/// @file http/curl_global.hpp
/// @brief libcurl's process-wide initialisation, done once, and what this libcurl can do.
///
/// curl_global_init is documented as not thread-safe before 7.84 and thread-safe after only when
/// curl_version_info() reports CURL_VERSION_THREADSAFE (curl/curl#9016), so plare calls it once
/// through a function-local static before any handle is made.
#pragma once

#if !defined(PLARE_HAS_HTTP)
#error "plare/http/*.hpp needs the plare::http CMake target (it defines PLARE_HAS_HTTP)"
#endif

#include <curl/curl.h>

#include <string>

#include "plare/core/error.hpp"

PLARE_BEGIN_NAMESPACE
namespace http {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// What the linked libcurl supports.
struct curl_features {
  std::string version;
  bool ssl = false;
  bool http2 = false;
  bool thread_safe_init = false;
  bool async_dns = false;
};

/// Initialises libcurl once per process (thread-safe through the static's initialisation).
/// @throws plare::error if libcurl cannot initialise.
inline void ensure_curl_initialised() {
  static const CURLcode rc = curl_global_init(CURL_GLOBAL_DEFAULT);
  if (rc != CURLE_OK)
    throw error(std::string("plare: curl_global_init failed: ") + curl_easy_strerror(rc));
}

inline curl_features linked_curl() {
  ensure_curl_initialised();
  const curl_version_info_data* v = curl_version_info(CURLVERSION_NOW);
  curl_features f;
  f.version = v->version;
  f.ssl = (v->features & CURL_VERSION_SSL) != 0;
  f.http2 = (v->features & CURL_VERSION_HTTP2) != 0;
#ifdef CURL_VERSION_THREADSAFE
  f.thread_safe_init = (v->features & CURL_VERSION_THREADSAFE) != 0;
#endif
  f.async_dns = (v->features & CURL_VERSION_ASYNCHDNS) != 0;
  return f;
}

}  // namespace http
PLARE_END_NAMESPACE
