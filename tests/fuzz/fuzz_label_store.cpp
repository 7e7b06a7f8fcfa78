// SPDX-License-Identifier: MIT
// libFuzzer target: label-store images (label/store.hpp: the PLRLOG01 magic, frames of
// magic | size | CRC-32C(payload) | CRC-32C(header), JSON records). Random bytes almost never
// pass two CRCs, so the first input byte chooses the mode: odd, the bytes are the store image as
// they are (torn tails, damaged headers); even, the rest is a list of payloads separated by
// "\n@@REC\n", framed here with correct checksums, so the fuzzer reaches the record parser
// (header, label and failure records, run entries, the open batch jobs).
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.hpp"
#include "plare/io/label_store.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  std::string image;
  if (data[0] & 1) {
    image.assign(rest);
  } else {
    image.assign(plare::io::detail::store_magic, sizeof(plare::io::detail::store_magic));
    constexpr std::string_view sep = "\n@@REC\n";
    std::size_t pos = 0;
    for (;;) {
      const auto next = rest.find(sep, pos);
      plare::io::detail::append_frame(
          image, std::string(rest.substr(pos, next == rest.npos ? rest.npos : next - pos)));
      if (next == rest.npos) break;
      pos = next + sep.size();
    }
  }
  plare_fuzz::expect_clean_failure([&] {
    const auto c = plare::io::detail::parse_store(image, "labels.plrl");
    (void)plare::io::open_batch_jobs(c);
  });
  return 0;
}
