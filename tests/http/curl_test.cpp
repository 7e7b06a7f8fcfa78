// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <plare/http/curl_global.hpp>

TEST_CASE("libcurl initialises once and reports what it can do") {
  const auto f = plare::http::linked_curl();
  CHECK(!f.version.empty());
  CHECK(f.ssl);        // the VLM APIs are HTTPS only
  CHECK(f.async_dns);  // the threaded resolver: timeouts apply to name lookups too
  const auto g = plare::http::linked_curl();  // second call: no second global init
  CHECK(g.version == f.version);
}
