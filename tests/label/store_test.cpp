// SPDX-License-Identifier: MIT
// The label store: round trip, torn tails, corruption with offsets, the writer lock, concurrency.
#include <doctest/doctest.h>

#include <fstream>
#include <plare/label/crc32c.hpp>
#include <plare/io/label_store.hpp>

#include "label_test_util.hpp"

namespace {

plare::io::store_record make_record(plare::index k, bool ok) {
  plare::io::store_record r;
  r.pair_index = k;
  r.attempt = 0;
  r.pair = {{k % 7, k % 5, 8}, {(k + 3) % 7, (k * 3) % 5, 8}};
  r.result =
      ok ? plare::teacher_result::success(k % 2 ? plare::label::second() : plare::label::first(),
                                          "analysis of pair " + std::to_string(k) + " \xce\xbb\n")
         : plare::teacher_result::failure("HTTP 503 for pair " + std::to_string(k));
  r.result.latency_seconds = 0.25 * static_cast<double>(k);
  r.result.input_tokens = ok ? 1000 + k : -1;
  r.result.output_tokens = ok ? 10 : -1;
  r.teacher = "test-teacher(x=1)";
  r.unix_ms = 1700000000000 + k;
  return r;
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void spit(const std::filesystem::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(s.data(), static_cast<std::streamsize>(s.size()));
}

const nlohmann::json settings = {{"seed", 7}, {"teacher", "test"}};

}  // namespace

TEST_CASE("crc32c matches the standard check value") {
  CHECK(plare::detail::crc32c("123456789") == 0xE3069283u);
  CHECK(plare::detail::crc32c("") == 0u);
  // incremental == one shot, across the 8-byte fast path boundary
  const std::string s = "The quick brown fox jumps over the lazy dog, twice over.";
  for (std::size_t cut = 0; cut <= s.size(); ++cut)
    CHECK(plare::detail::crc32c_update(plare::detail::crc32c(s.data(), cut), s.data() + cut,
                                       s.size() - cut) == plare::detail::crc32c(s));
}

TEST_CASE("records round-trip with every field") {
  plare_test::temp_dir dir("roundtrip");
  const auto path = dir.path / "labels.store";
  {
    auto store = plare::io::label_store::open_or_create(path, settings);
    CHECK(store.contents().records.empty());
    for (int k = 0; k < 20; ++k) store.append(make_record(k, k % 3 != 0));
  }
  const auto c = plare::io::read_label_store(path);
  CHECK(c.settings == settings);
  CHECK(c.torn_bytes == 0);
  REQUIRE(c.records.size() == 20);
  for (int k = 0; k < 20; ++k) {
    const auto want = make_record(k, k % 3 != 0);
    const auto& got = c.records[static_cast<std::size_t>(k)];
    CHECK(got.pair_index == want.pair_index);
    CHECK(got.pair == want.pair);
    CHECK(got.result.ok() == want.result.ok());
    if (want.result.ok()) CHECK(*got.result.value == *want.result.value);
    CHECK(got.result.error == want.result.error);
    CHECK(got.result.raw == want.result.raw);
    CHECK(got.result.latency_seconds == want.result.latency_seconds);
    CHECK(got.result.input_tokens == want.result.input_tokens);
    CHECK(got.result.output_tokens == want.result.output_tokens);
    CHECK(got.teacher == want.teacher);
    CHECK(got.unix_ms == want.unix_ms);
  }
  // reopening keeps everything and appends after it
  {
    auto store = plare::io::label_store::open(path);
    CHECK(store.contents().records.size() == 20);
    store.append(make_record(20, true));
  }
  CHECK(plare::io::read_label_store(path).records.size() == 21);
}

TEST_CASE("a torn last record is ignored on read and truncated away on reopen") {
  plare_test::temp_dir dir("torn");
  const auto path = dir.path / "labels.store";
  {
    // no fsync needed to test the format
    auto store = plare::io::label_store::open_or_create(path, settings,
                                                        plare::io::durability::process_crash);
    for (int k = 0; k < 5; ++k) store.append(make_record(k, true));
  }
  const std::string whole = slurp(path);
  const auto before = plare::io::read_label_store(path);
  const auto last = before.offsets.back();
  // every possible cut inside the last frame (header or payload) is a torn tail
  for (std::uint64_t cut = last + 1; cut < whole.size(); cut += 7) {
    spit(path, whole.substr(0, cut));
    const auto c = plare::io::read_label_store(path);
    REQUIRE(c.records.size() == 4);
    CHECK(c.valid_bytes == last);
    CHECK(c.torn_bytes == cut - last);
  }
  // a zero-filled tail (size grew, data never landed) is torn too
  spit(path, whole + std::string(100, '\0'));
  CHECK(plare::io::read_label_store(path).records.size() == 5);
  CHECK(plare::io::read_label_store(path).torn_bytes == 100);

  spit(path, whole.substr(0, whole.size() - 3));
  {
    auto store = plare::io::label_store::open(path);
    CHECK(store.truncated_bytes() == whole.size() - 3 - last);
    CHECK(store.contents().records.size() == 4);
    store.append(make_record(99, false));
  }
  const auto after = plare::io::read_label_store(path);
  CHECK(after.torn_bytes == 0);
  REQUIRE(after.records.size() == 5);
  CHECK(after.records.back().pair_index == 99);
  CHECK(after.offsets.back() == last);
}

TEST_CASE("a corrupted byte anywhere before the tail is an error naming its frame's offset") {
  plare_test::temp_dir dir("corrupt");
  const auto path = dir.path / "labels.store";
  {
    auto store = plare::io::label_store::open_or_create(path, settings,
                                                        plare::io::durability::process_crash);
    for (int k = 0; k < 10; ++k) store.append(make_record(k, k != 4));
  }
  const std::string whole = slurp(path);
  const auto c = plare::io::read_label_store(path);
  int checked = 0;
  // flip one byte at a time in records 2..9 (header fields and payloads), including the last record
  for (std::size_t i = 2; i < c.offsets.size(); ++i) {
    const auto begin = c.offsets[i];
    const auto end = i + 1 < c.offsets.size() ? c.offsets[i + 1] : whole.size();
    for (auto at : {begin, begin + 4, begin + 5, begin + 9, begin + 13, begin + 16,
                    (begin + end) / 2, end - 1}) {
      std::string bad = whole;
      bad[at] = static_cast<char>(bad[at] ^ 0x20);
      spit(path, bad);
      bool thrown = false;
      try {
        plare::io::read_label_store(path);
      } catch (const plare::io::store_corruption& e) {
        thrown = true;
        CHECK(e.offset() == begin);
        CHECK(std::string(e.what()).find("byte offset " + std::to_string(begin)) !=
              std::string::npos);
        CHECK(std::string(e.what()).find(path.string()) != std::string::npos);
      }
      CHECK_MESSAGE(thrown, "flipped byte at offset " << at << " was not reported");
      // opening for append refuses as well, and does not truncate anything
      CHECK_THROWS_AS(plare::io::label_store::open(path), plare::io::store_corruption);
      CHECK(slurp(path) == bad);
      ++checked;
    }
  }
  CHECK(checked == 64);
}

TEST_CASE("not a store, a missing store, a second writer") {
  plare_test::temp_dir dir("misc");
  const auto path = dir.path / "labels.store";
  CHECK_THROWS_AS(plare::io::read_label_store(path), plare::format_error);
  spit(path, "hello, world");
  CHECK_THROWS_WITH_AS(plare::io::read_label_store(path),
                       doctest::Contains("not a plare label store"), plare::format_error);
  std::filesystem::remove(path);
  auto a = plare::io::label_store::open_or_create(path, settings);
  CHECK_THROWS_WITH_AS(plare::io::label_store::open(path),
                       doctest::Contains("open for writing by another process"), plare::error);
}

TEST_CASE(
    "run entries (the Batch API's jobs) are kept apart from the records; a store without them "
    "reads as before") {
  plare_test::temp_dir dir("entries");
  const auto path = dir.path / "labels.store";
  {
    auto store = plare::io::label_store::open_or_create(path, settings);
    store.append(make_record(0, true));
    store.append_entry({{"type", "batch_submit"},
                        {"display_name", "plare-x-stage1"},
                        {"stage", 1},
                        {"items", {{1, 0}, {2, 0}}}});
    store.append_entry(
        {{"type", "batch_job"}, {"display_name", "plare-x-stage1"}, {"name", "batches/abc"}});
    store.append(make_record(1, false));
    store.append_entry_async(
        {{"type", "batch_analysis"}, {"pair", 2}, {"attempt", 0}, {"analysis", "clip 2 \xce\xbb"}});
    store.flush();
    // only entry types: a record type or anything else is refused before it is written
    CHECK_THROWS_AS(store.append_entry({{"type", "label"}, {"pair", 3}}), plare::error);
    CHECK_THROWS_AS(store.append_entry(nlohmann::json::array()), plare::error);
    CHECK(store.appended() == 5);
  }
  const auto c = plare::io::read_label_store(path);
  REQUIRE(c.records.size() == 2);
  CHECK(c.records[1].pair_index == 1);
  REQUIRE(c.entries.size() == 3);
  CHECK(c.entries[0]["type"] == "batch_submit");
  CHECK(c.entries[1]["name"] == "batches/abc");
  CHECK(c.entries[2]["analysis"] == "clip 2 \xce\xbb");
  REQUIRE(c.entry_offsets.size() == 3);
  CHECK(c.entry_offsets[0] > c.offsets[0]);
  CHECK(c.entry_offsets[2] > c.offsets[1]);
  // reopened for appending: the entries are there, the log continues after them
  {
    auto store = plare::io::label_store::open(path);
    CHECK(store.contents().entries.size() == 3);
    store.append(make_record(2, true));
  }
  CHECK(plare::io::read_label_store(path).records.size() == 3);
  // a store of records only (every store made before run entries) has none
  const auto plain = dir.path / "plain.store";
  {
    auto store = plare::io::label_store::open_or_create(plain, settings);
    store.append(make_record(0, true));
  }
  CHECK(plare::io::read_label_store(plain).entries.empty());
  CHECK(plare::io::read_label_store(plain).records.size() == 1);
}

// issue 22: the label-store fuzzer (tests/fuzz/fuzz_label_store.cpp) found that a record's
// integers were read with nlohmann's get<long>: the 40-digit "pair" below is a JSON float, and
// its conversion to long was undefined behaviour (UBSan); 2^40 as "attempt" wrapped silently
TEST_CASE("fuzz regressions: a record's integers out of range are a damaged record, not UB") {
  const std::string header = R"({"type":"header","format":1,"settings":{}})";
  auto parse_error = [&](const std::string& record) {
    std::string image(plare::io::detail::store_magic, sizeof(plare::io::detail::store_magic));
    plare::io::detail::append_frame(image, header);
    plare::io::detail::append_frame(image, record);
    try {
      (void)plare::io::detail::parse_store(image, "labels.plrl");
    } catch (const plare::io::store_corruption& e) {
      CHECK(e.file() == "labels.plrl");
      CHECK(e.field() == "record");
      return e.reason();
    }
    return std::string("no error");
  };
  const std::string rest =
      R"("first":[0,0,5],"second":[1,2,5],"type":"label","label":0,"teacher":"t")";
  const auto offset = std::to_string(8 + 16 + header.size());
  const std::string huge =
      parse_error(R"({"pair":7777777777777777777777777777777777777770,"attempt":0,)" + rest + "}");
  CHECK(huge.rfind("corrupted frame at byte offset " + offset + " (bytes " + offset + "..", 0) ==
        0);
  CHECK(
      huge.find("): bad record: 'pair' is not an integer in range (value 7.777777777777778e+39)") !=
      std::string::npos);
  CHECK(parse_error(R"({"pair":1,"attempt":1099511627776,)" + rest + "}")
            .find("bad record: 'attempt' is not an integer in range (value 1099511627776)") !=
        std::string::npos);
  CHECK(parse_error(R"({"pair":1,"attempt":0,"unix_ms":"soon",)" + rest + "}")
            .find("bad record: 'unix_ms' is not an integer (value \"soon\")") != std::string::npos);
  CHECK(parse_error(R"({"pair":1,"attempt":0,)" + rest + "}") == "no error");
}
