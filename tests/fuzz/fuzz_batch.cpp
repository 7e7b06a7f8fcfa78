// SPDX-License-Identifier: MIT
// libFuzzer target: Gemini Batch API JSON. The first input byte chooses what the rest is:
// 0 mod 2, a batch operation body (create / get / a list page's entry: parse_batch_operation,
// then every inline response as a generateContent body and its label); 1 mod 2, the run entries
// of a label store (batch_submit, batch_job, batch_end, batch_analysis), one JSON object per
// "\n@@REC\n"-separated part, framed into a store and read back as a batch run reads them.
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.hpp"
#include "plare/http/batch.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  if ((data[0] & 1) == 0) {
    try {
      const auto s = plare::http::parse_batch_operation(std::string(rest));
      (void)plare::http::batch_state_final(s.state);
      (void)plare::http::valid_batch_name(s.name);
      for (const auto& it : s.items)
        if (it.has_response) {
          const auto g = plare::http::parse_generate_response(
              it.response.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
          (void)plare::http::parse_label(g.text);
        }
    } catch (const std::exception& e) {
      plare_fuzz::finding("parse_batch_operation (documented never to throw)", e.what());
    }
    return 0;
  }
  // the store: a header record, then the parts as run entries
  std::string image(plare::io::detail::store_magic, sizeof(plare::io::detail::store_magic));
  plare::io::detail::append_frame(image, R"({"type":"header","format":1,"settings":{}})");
  constexpr std::string_view sep = "\n@@REC\n";
  for (std::size_t pos = 0;;) {
    const auto next = rest.find(sep, pos);
    plare::io::detail::append_frame(
        image, std::string(rest.substr(pos, next == rest.npos ? rest.npos : next - pos)));
    if (next == rest.npos) break;
    pos = next + sep.size();
  }
  plare_fuzz::expect_clean_failure([&] {
    const auto c = plare::io::detail::parse_store(image, "labels.plrl");
    (void)plare::http::detail::read_batch_entries(c, "labels.plrl");
  });
  return 0;
}
