// SPDX-License-Identifier: MIT
// libFuzzer target: what a VLM server answers. The bytes are read as a Gemini generateContent
// body, an OpenAI-compatible chat.completion body, both error shapes (Google's envelope and
// OpenAI's), a response_format rejection, and as answer text for the lenient label parser
// (also the text the two response parsers extracted). All of these are documented never to
// throw, so here any exception at all is a finding.
#include <cstdint>
#include <string>

#include "fuzz_util.hpp"
#include "plare/http/gemini.hpp"
#include "plare/http/openai.hpp"

namespace {
template <class F>
void never_throws(const char* what, F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    plare_fuzz::finding(what, e.what());
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string body(reinterpret_cast<const char*>(data), size);
  never_throws("parse_label", [&] { (void)plare::http::parse_label(body); });
  never_throws("parse_generate_response", [&] {
    const auto g = plare::http::parse_generate_response(body);
    (void)plare::http::parse_label(g.text);
  });
  never_throws("openai_protocol::parse", [&] {
    static const plare::http::openai_options o = [] {
      plare::http::openai_options x;
      x.model = "fuzz-model";
      return x;
    }();
    static const plare::http::openai_protocol p(o);
    const auto a = p.parse(body);
    (void)plare::http::parse_label(a.text);
    (void)p.error_text(body);
  });
  never_throws("parse_api_error", [&] {
    const auto e = plare::http::parse_api_error(body);
    (void)plare::http::is_daily_quota(e);
  });
  never_throws("parse_openai_error", [&] { (void)plare::http::parse_openai_error(body); });
  never_throws("rejects_response_format", [&] {
    plare::http::response r;
    r.status = 400;
    r.body = body;
    (void)plare::http::rejects_response_format(r);
  });
  return 0;
}
