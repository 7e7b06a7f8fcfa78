// SPDX-License-Identifier: MIT
// The labelling pace of the VLM teachers (issue 18), against the fake server of the tests
// (tests/http/fake_gemini.hpp) answering every call after 1.8 s (PLARE's measured time per
// Gemini call, vlm-api.md 1.7), in a child process so that its CPU is not the client's:
// - BM_pairs_in_flight/{gemini,openai}/K: pairs/s with K pairs in flight (two stages each),
//   against the ideal K / 3.6 s, and the client's CPU per pair (this process: teacher, JSON,
//   libcurl; the frames are pre-rendered and PNG-encoded once, so PNG encoding is excluded);
// - BM_render_composite_png/T: frames/s of MuJoCo drawer-open rendering (200 x 200, corner2)
//   + PLARE's composite + PNG + base64 with T worker threads, the other limit of a run.
#include <benchmark/benchmark.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <latch>
#include <mutex>
#include <plare/env/generate.hpp>
#include <plare/http/gemini.hpp>
#include <plare/http/openai.hpp>
#include <plare/label/frames.hpp>
#include <plare/mujoco/tasks.hpp>
#include <thread>

#include "fake_gemini.hpp"

namespace {

constexpr double latency = 1.8;  // seconds per call
constexpr int frame_size = 200;  // PLARE's

double process_cpu_seconds() {
  timespec ts{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// The fake in a child process; its port read from a pipe. The child dies with the parent.
struct fake_process {
  pid_t pid = -1;
  int port = 0;
  fake_process() {
    int fds[2];
    if (::pipe(fds) != 0) throw std::runtime_error("pipe");
    pid = ::fork();
    if (pid == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGTERM);
      ::close(fds[0]);
      plare_test::fake_gemini fake(256);
      fake.composite = true;
      fake.frame_width = fake.frame_height = frame_size;
      fake.latency_seconds = latency;
      fake.keep_alive_seconds(
          10);  // the client's connections stay open between calls, as a server's would
      fake.rule = [](const std::vector<plare::rgb_image>& a,
                     const std::vector<plare::rgb_image>& b) {
        return std::string(a.back().pixels[0] < b.back().pixels[0] ? "second" : "first");
      };
      fake.start();
      const std::string url = fake.base_url();
      const int p = std::stoi(url.substr(url.rfind(':') + 1));
      if (::write(fds[1], &p, sizeof p) != sizeof p) ::_exit(1);
      ::close(fds[1]);
      for (;;) ::pause();
    }
    ::close(fds[1]);
    if (::read(fds[0], &port, sizeof port) != sizeof port)
      throw std::runtime_error("the fake did not start");
    ::close(fds[0]);
  }
  ~fake_process() {
    ::kill(pid, SIGTERM);
    ::waitpid(pid, nullptr, 0);
  }
  std::string base_url() const { return "http://127.0.0.1:" + std::to_string(port); }
};
fake_process& fake() {
  static fake_process f;
  return f;
}
const std::string key = "fake-key-9f3a1c77e0b24d58";  // fake_gemini's

/// A segment of 3 pre-rendered 200 x 200 frames (a gradient of `shade`), PNGs prepared.
plare::trajectory_dataset<double>& tiny_dataset() {
  static plare::trajectory_dataset<double> ds = [] {
    plare::trajectory_dataset<double> d(1, 1, 1, true);
    for (int e = 0; e < 2; ++e)
      d.add_episode(Eigen::MatrixXd::Zero(1, 80), Eigen::MatrixXd::Zero(1, 80),
                    Eigen::VectorXd::Zero(80), Eigen::MatrixXd::Zero(1, 80),
                    std::vector<std::uint8_t>(80, 0));
    return d;
  }();
  return ds;
}
template <class Teacher>
plare::rendered_segment<double> segment(const Teacher& t, int episode, int shade) {
  std::vector<plare::rgb_image> frames;
  for (int i = 0; i < 3; ++i) {
    plare::rgb_image img(frame_size, frame_size);
    for (std::size_t p = 0; p < img.pixels.size(); ++p)
      img.pixels[p] = static_cast<std::uint8_t>(shade + (p / 600 + i) % 40);
    frames.push_back(std::move(img));
  }
  plare::rendered_segment<double> s(plare::segment_view<double>(tiny_dataset(), {episode, 0, 64}),
                                    {0, 36, 63}, std::move(frames));
  t.prepare(s);
  return s;
}

template <class Options>
Options common_options(Options o, long in_flight) {
  o.model = "gemini-test-flash";
  o.api_key = key;
  o.prompts =
      plare::http::load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  o.http.max_host_connections = in_flight;
  o.http.ramp_start = 4;
  o.http.ramp_step_ms = 10;  // 64 connections in 0.6 s
  return o;
}

/// `rounds` x K pairs through one teacher, K submitted at a time, each replaced as it ends.
template <class Teacher, class Options>
void pairs_in_flight(benchmark::State& state, Options base) {
  const long K = state.range(0);
  const int rounds = K >= 16 ? 8 : 3;  // a long run: the last wave's tail weighs less
  const long N = K * rounds;
  Teacher t(common_options(std::move(base), K));
  t.check_model();
  std::vector<plare::rendered_segment<double>> segs;
  for (int i = 0; i < 8; ++i) segs.push_back(segment(t, i % 2, 20 + 25 * i));
  double wall = 0, cpu = 0, latency_sum = 0, latency_max = 0;
  long failures = 0;
  // one untimed round first: a long run's steady state has its connections open (the client
  // ramps them up, and the fake's listen backlog of 5 drops SYNs in a burst, vlm-api.md 6.4)
  bool warm = false;
  auto round = [&](long n, bool timed) {
    std::mutex m;
    std::condition_variable cv;
    long in_flight = 0, done = 0;
    const double c0 = process_cpu_seconds();
    const auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < n; ++k) {
      {
        std::unique_lock lk(m);
        cv.wait(lk, [&] { return in_flight < K; });
        ++in_flight;
      }
      const auto& a = segs[static_cast<std::size_t>(k % 8)];
      const auto& b = segs[static_cast<std::size_t>((k * 3 + 1) % 8)];
      t.submit(a, b, plare::rng(static_cast<std::uint64_t>(k)), [&](plare::teacher_result r) {
        std::lock_guard lk(m);
        --in_flight;
        ++done;
        failures += r.ok() ? 0 : 1;
        if (timed) {
          latency_sum += r.latency_seconds;
          latency_max = std::max(latency_max, r.latency_seconds);
        }
        cv.notify_all();
      });
    }
    std::unique_lock lk(m);
    cv.wait(lk, [&] { return done == n; });
    if (!timed) return;
    wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cpu += process_cpu_seconds() - c0;
  };
  for (auto _ : state) {
    if (!warm) {
      state.PauseTiming();
      round(K, false);
      warm = true;
      state.ResumeTiming();
    }
    round(N, true);
  }
  const double pairs = static_cast<double>(N * static_cast<long>(state.iterations()));
  const double ideal = static_cast<double>(K) / (2 * latency);
  state.counters["pairs_per_s"] = pairs / wall;
  state.counters["ideal_pairs_per_s"] = ideal;
  state.counters["frac_ideal"] = pairs / wall / ideal;
  state.counters["client_cpu_ms_per_pair"] = 1e3 * cpu / pairs;
  state.counters["failures"] = static_cast<double>(failures);
  state.counters["pair_latency_mean_s"] = latency_sum / pairs;
  state.counters["pair_latency_max_s"] = latency_max;
}

void BM_pairs_in_flight_gemini(benchmark::State& state) {
  plare::http::gemini_options o;
  o.base_url = fake().base_url();
  pairs_in_flight<plare::http::gemini_teacher>(state, o);
}
void BM_pairs_in_flight_openai(benchmark::State& state) {
  plare::http::openai_options o;
  o.base_url = fake().base_url() + "/v1";
  pairs_in_flight<plare::http::openai_teacher>(state, o);
}
BENCHMARK(BM_pairs_in_flight_gemini)
    ->Arg(1)
    ->Arg(4)
    ->Arg(16)
    ->Arg(64)
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);
BENCHMARK(BM_pairs_in_flight_openai)
    ->Arg(1)
    ->Arg(4)
    ->Arg(16)
    ->Arg(64)
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

/// Drawer-open states rendered (200 x 200, corner2), composed and encoded as the teacher's
/// `prepare` does, on T threads each with its own renderer; no cache.
void BM_render_composite_png(benchmark::State& state) {
  const int T = static_cast<int>(state.range(0));
  static plare::task_registry tasks = [] {
    plare::task_registry r;
    plare::mujoco::register_tasks(r);
    return r;
  }();
  const auto& task = tasks.find("drawer-open");
  static plare::trajectory_dataset<double> ds = [&] {
    auto env = task.make_environment({100});
    plare::behaviour_options b;
    b.episodes = 2;
    plare::rng g(1);
    return plare::generate_dataset<double>(task, env, b, g);
  }();
  plare::state_renderer_options ro;
  ro.camera = "corner2";
  ro.width = ro.height = frame_size;
  ro.threads = T;
  ro.cache_frames = 0;
  plare::state_renderer renderer([&] { return task.make_environment({100}); }, ro);
  plare::http::gemini_options go;
  go.base_url = "http://127.0.0.1:9";
  go.api_key = key;
  go.prompts =
      plare::http::load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  const plare::http::gemini_teacher teacher(go);
  const int segments_per_thread = 8;
  long frames = 0;
  double seconds = 0;
  for (auto _ : state) {
    std::vector<std::thread> threads;
    std::atomic<long> n{0};
    // each thread's renderer (its GL context) is made before the clock starts
    std::latch ready(T), go(1);
    for (int w = 0; w < T; ++w)
      threads.emplace_back([&, w] {
        auto worker = renderer.make_worker();
        ready.count_down();
        go.wait();
        for (int i = 0; i < segments_per_thread; ++i) {
          plare::segment_view<double> v(ds, {(w + i) % 2, (7 * i) % 30, 64});
          std::vector<plare::index> steps{0, 36, 63};
          auto imgs = worker(v, steps);
          plare::rendered_segment<double> s(v, std::move(steps), std::move(imgs));
          teacher.prepare(s);
          benchmark::DoNotOptimize(s.images);
          n += 3;
        }
      });
    ready.wait();
    const auto t0 = std::chrono::steady_clock::now();
    go.count_down();
    for (auto& t : threads) t.join();
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(secs);
    seconds += secs;
    frames += n.load();
  }
  state.SetItemsProcessed(frames);
  state.counters["frames_per_s"] = static_cast<double>(frames) / seconds;
}
BENCHMARK(BM_render_composite_png)->Arg(1)->Arg(2)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace

namespace {
/// The teacher's `prepare` alone on pre-rendered frames: composite + PNG + base64 (one thread).
void BM_composite_png(benchmark::State& state) {
  plare::http::gemini_options go;
  go.base_url = "http://127.0.0.1:9";
  go.api_key = key;
  go.prompts =
      plare::http::load_prompt_templates(std::string(PLARE_PROMPTS_DIR) + "/drawer-open.txt");
  const plare::http::gemini_teacher teacher(go);
  long frames = 0;
  for (auto _ : state) {
    auto s = segment(teacher, 0, 40 + static_cast<int>(frames % 7));
    benchmark::DoNotOptimize(s.images);
    frames += 3;
  }
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_composite_png)->Unit(benchmark::kMillisecond);
}  // namespace
