// SPDX-License-Identifier: MIT
// Label store append throughput (durable and not) and the labelling loop's own CPU cost per
// pair with an instant teacher.
#include <benchmark/benchmark.h>
#include <time.h>
#include <unistd.h>

#include <filesystem>
#include <plare/io/label_run.hpp>
#include <plare/label/slow_teacher.hpp>
#include <plare/select/frames.hpp>

namespace {

std::filesystem::path fresh(const std::string& name) {
  auto p = std::filesystem::temp_directory_path() /
           ("plare_bench_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  return p;
}

double process_cpu_seconds() {
  timespec ts{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

plare::io::store_record sample_record(plare::index k) {
  plare::io::store_record r;
  r.pair_index = k;
  r.pair = {{k % 97, 3, 64}, {(k * 7) % 97, 11, 64}};
  // a VLM-sized answer: a paragraph of analysis
  r.result = plare::teacher_result::success(plare::label::second(), std::string(600, 'a'));
  r.result.latency_seconds = 2.5;
  r.result.input_tokens = 1668;
  r.result.output_tokens = 180;
  r.teacher = "gemini-2.0-flash(two-stage,T=0)";
  return r;
}

/// One appender that waits for every record: one fdatasync per record.
void BM_store_append_blocking(benchmark::State& state) {
  const auto d =
      state.range(0) ? plare::io::durability::process_crash : plare::io::durability::sync;
  const auto path = fresh("blocking");
  auto store = plare::io::label_store::open_or_create(path, {{"bench", true}}, d);
  plare::index k = 0;
  for (auto _ : state) store.append(sample_record(k++));
  state.SetItemsProcessed(static_cast<std::int64_t>(k));
  std::filesystem::remove(path);
}
BENCHMARK(BM_store_append_blocking)->Arg(0)->Arg(1)->ArgNames({"no_sync"})->UseRealTime();

/// `window` records outstanding (as with that many requests in flight): group commit shares one
/// fdatasync among everything queued meanwhile.
void BM_store_append_group_commit(benchmark::State& state) {
  const auto window = static_cast<int>(state.range(0));
  const auto path = fresh("group");
  auto store =
      plare::io::label_store::open_or_create(path, {{"bench", true}}, plare::io::durability::sync);
  plare::index k = 0;
  std::mutex m;
  std::condition_variable cv;
  int outstanding = 0;
  for (auto _ : state) {
    {
      std::unique_lock lk(m);
      cv.wait(lk, [&] { return outstanding < window; });
      ++outstanding;
    }
    store.append_async(sample_record(k++), [&](std::uint64_t, std::exception_ptr) {
      std::lock_guard lk(m);
      --outstanding;
      cv.notify_all();
    });
  }
  store.flush();
  state.SetItemsProcessed(static_cast<std::int64_t>(k));
  std::filesystem::remove(path);
}
BENCHMARK(BM_store_append_group_commit)->Arg(8)->Arg(64)->ArgNames({"window"})->UseRealTime();

/// The instant teacher, declared not thread-safe: the serial path.
struct serial_teacher : plare::detail::return_order_teacher {
  static constexpr bool thread_safe = false;
};

/// A whole run of 2000 pairs with a teacher that answers at once: what the loop itself costs
/// (pair sampling, segment views, rng streams, records, JSON, checksums, the writer thread).
/// Process CPU time, so the writer thread is counted.
void BM_labelling_loop_instant_teacher(benchmark::State& state) {
  const auto ds = [] {
    plare::trajectory_dataset<float> d(4, 2, 0, true);
    plare::rng g(1);
    for (int e = 0; e < 200; ++e) {
      Eigen::MatrixXf obs(4, 100), act(2, 100);
      Eigen::VectorXf rew(100);
      for (auto* m : {&obs, &act})
        for (Eigen::Index i = 0; i < m->size(); ++i)
          (*m)(i) = static_cast<float>(plare::uniform(g, -1, 1));
      for (Eigen::Index i = 0; i < rew.size(); ++i)
        rew(i) = static_cast<float>(plare::uniform01(g));
      d.add_episode(obs, act, rew, Eigen::MatrixXd(0, 100), std::vector<std::uint8_t>(100, 0));
    }
    return d;
  }();
  const plare::index N = 2000;
  const auto d =
      state.range(0) ? plare::io::durability::process_crash : plare::io::durability::sync;
  const auto mode = state.range(1);  // 0 serial, 1 async (slow_teacher with no delay), 2 threads(8)
  double cpu_seconds = 0;            // process CPU (all threads), this loop only
  for (auto _ : state) {
    const double c0 = process_cpu_seconds();
    plare::io::label_run_options o;
    o.store = fresh("loop");
    o.pairs = N;
    o.seed = 1;
    o.max_in_flight = 8;
    o.store_durability = d;
    plare::io::label_run_result r;
    if (mode == 1) {
      plare::slow_teacher_options so;
      so.delay_seconds = 0;
      plare::slow_teacher<> t(so);
      r = plare::io::run_labelling(ds, plare::uniform_pair_sampler{64, 1},
                                   plare::first_middle_last{}, t, o);
    } else if (mode == 2) {
      plare::detail::return_order_teacher t;
      r = plare::io::run_labelling(ds, plare::uniform_pair_sampler{64, 1},
                                   plare::first_middle_last{}, t, o);
    } else {
      serial_teacher t;
      r = plare::io::run_labelling(ds, plare::uniform_pair_sampler{64, 1},
                                   plare::first_middle_last{}, t, o);
    }
    benchmark::DoNotOptimize(r.preferences.records.data());
    cpu_seconds += process_cpu_seconds() - c0;
    if (r.summary.labelled != N) state.SkipWithError("not every pair labelled");
    std::filesystem::remove(o.store);
  }
  state.SetItemsProcessed(state.iterations() * N);
  state.counters["cpu_us_per_pair"] =
      cpu_seconds * 1e6 / static_cast<double>(state.iterations() * N);
}
BENCHMARK(BM_labelling_loop_instant_teacher)
    ->Args({1, 0})
    ->Args({1, 1})
    ->Args({1, 2})
    ->Args({0, 0})
    ->Args({0, 1})
    ->Args({0, 2})
    ->ArgNames({"no_sync", "mode"})
    ->MeasureProcessCPUTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
