// SPDX-License-Identifier: MIT
// A labelling run as a separate process, for the kill -9 test: a slow teacher, many requests in
// flight, an ack line written (O_APPEND) after each record is durable, and a call line written
// (O_APPEND) at each teacher request.
//   label_kill_driver STORE ACKS CALLS RUN_ID PAIRS IN_FLIGHT DELAY FAIL_RATE RETRY(0|1)
//   MODE(async|threads)
#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <plare/io/label_run.hpp>
#include <plare/label/slow_teacher.hpp>
#include <string>

#include "label_test_util.hpp"

namespace {

int open_append(const char* path) {
  const int fd = ::open(path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) {
    std::perror(path);
    std::exit(3);
  }
  return fd;
}

/// One write(2) per line: with O_APPEND a short line lands whole, even from several threads.
void line(int fd, const std::string& s) {
  if (::write(fd, s.data(), s.size()) != static_cast<ssize_t>(s.size())) std::exit(4);
}

/// The slow teacher without `submit`: exercises the thread-pool path.
struct threads_only {
  using teacher_concept = plare::teacher_tag;
  static constexpr bool thread_safe = true;
  plare::slow_teacher<>* inner;
  std::string name() const { return inner->name(); }
  plare::teacher_result label(const plare::segment_view<float>& a,
                              const plare::segment_view<float>& b, plare::rng& g) {
    return inner->label(a, b, g);
  }
};

}  // namespace

int main(int argc, char** argv) {
  if (argc != 11) {
    std::fprintf(stderr, "usage: %s STORE ACKS CALLS RUN PAIRS IN_FLIGHT DELAY FAIL RETRY MODE\n",
                 argv[0]);
    return 2;
  }
  const std::string run = argv[4];
  const int acks = open_append(argv[2]);
  const int calls = open_append(argv[3]);
  try {
    const auto ds = plare_test::random_dataset(40, 50, 123);
    const plare::uniform_pair_sampler sampler{10, 5};
    plare::slow_teacher_options o;
    o.delay_seconds = std::atof(argv[7]);
    o.failure_rate = std::atof(argv[8]);
    o.on_call = [&](const plare::segment_ref& a, const plare::segment_ref& b) {
      line(calls, run + " " + std::to_string(a.episode) + " " + std::to_string(a.start) + " " +
                      std::to_string(b.episode) + " " + std::to_string(b.start) + "\n");
    };
    plare::slow_teacher<> teacher(o);
    plare::io::label_run_options opt;
    opt.store = argv[1];
    opt.pairs = std::atoi(argv[5]);
    opt.seed = 11;
    opt.max_in_flight = std::atoi(argv[6]);
    opt.retry_failed = std::string(argv[9]) == "1";
    opt.dataset_path = "random_dataset(40,50,123)";
    plare::io::label_run_callbacks cb;
    cb.on_record = [&](const plare::io::store_record& r) {
      line(acks, run + " " + std::to_string(r.pair_index) + " " + std::to_string(r.attempt) + "\n");
    };
    plare::io::label_run_result res;
    if (std::string(argv[10]) == "async") {
      res = plare::io::run_labelling(ds, sampler, plare_test::three_frames{}, teacher, opt, cb);
    } else {
      threads_only t{&teacher};
      res = plare::io::run_labelling(ds, sampler, plare_test::three_frames{}, t, opt, cb);
    }
    std::printf("done mode=%s labelled=%lld failed=%lld asked=%lld\n", res.summary.mode.c_str(),
                static_cast<long long>(res.summary.labelled),
                static_cast<long long>(res.summary.failed),
                static_cast<long long>(res.summary.asked));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
