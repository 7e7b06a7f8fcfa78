// SPDX-License-Identifier: MIT
// The label store under concurrent appends (fsync-bound, so not in the `fast` set).
#include <doctest/doctest.h>

#include <plare/io/label_store.hpp>
#include <atomic>
#include <set>
#include <thread>

#include "label_test_util.hpp"

namespace {
plare::io::store_record make_record(plare::index k, bool ok) {
  plare::io::store_record r;
  r.pair_index = k;
  r.pair = {{k % 7, k % 5, 8}, {(k + 3) % 7, (k * 3) % 5, 8}};
  r.result = ok ? plare::teacher_result::success(plare::label::second(), "raw " + std::to_string(k))
                : plare::teacher_result::failure("HTTP 503 for pair " + std::to_string(k));
  r.teacher = "test-teacher";
  return r;
}
const nlohmann::json settings = {{"seed", 7}};
}  // namespace

TEST_CASE("concurrent appends from many threads: each record exactly once, group-committed") {
  plare_test::temp_dir dir("concurrent");
  const auto path = dir.path / "labels.store";
  const int threads = 8, per = 100;
  std::uint64_t appended = 0;
  {
    auto store = plare::io::label_store::open_or_create(path, settings);
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t)
      pool.emplace_back([&, t] {
        for (int i = 0; i < per; ++i) store.append(make_record(t * per + i, (i % 5) != 0));
      });
    for (auto& th : pool) th.join();
    appended = store.appended();
  }
  CHECK(appended == threads * per);
  const auto c = plare::io::read_label_store(path);
  REQUIRE(c.records.size() == threads * per);
  std::set<plare::index> seen;
  for (const auto& r : c.records) CHECK(seen.insert(r.pair_index).second);
  CHECK(seen.size() == threads * per);
}

TEST_CASE("runs creating the same store at once: one file, no acknowledged record lost") {
  for (int round = 0; round < 5; ++round) {
    plare_test::temp_dir dir("create_race");
    const auto path = dir.path / "labels.store";
    std::atomic<int> go{0};
    std::vector<int> appended(8, 0);
    std::vector<std::thread> pool;
    for (int t = 0; t < 8; ++t)
      pool.emplace_back([&, t] {
        go.fetch_add(1);
        while (go.load() < 8) {
        }
        try {
          auto store = plare::io::label_store::open_or_create(path, {{"creator", t}});
          store.append(make_record(t, true));
          appended[static_cast<std::size_t>(t)] = 1;
        } catch (const plare::error& e) {
          // the lock is held by another instance: refused, nothing written
          CHECK_MESSAGE(std::string(e.what()).find("open for writing by another process") !=
                            std::string::npos,
                        e.what());
        }
      });
    for (auto& th : pool) th.join();
    const auto c = plare::io::read_label_store(path);
    std::set<plare::index> present;
    for (const auto& r : c.records) present.insert(r.pair_index);
    int acked = 0;
    for (int t = 0; t < 8; ++t)
      if (appended[static_cast<std::size_t>(t)]) {
        ++acked;
        CHECK_MESSAGE(present.count(t) == 1, "record of thread " << t << " lost");
      }
    CHECK(acked >= 1);
    CHECK(c.records.size() == static_cast<std::size_t>(acked));
    int leftovers = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir.path))
      leftovers += e.path() != path;
    CHECK(leftovers == 0);  // no temporary files left behind
  }
}
