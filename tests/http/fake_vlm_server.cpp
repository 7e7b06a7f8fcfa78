// SPDX-License-Identifier: MIT
// The loopback fake of the Gemini API (fake_gemini.hpp) as a standalone server, so that `plare
// label --teacher gemini` and `plare run` can be run end to end, over real HTTP, without a key
// or the internet (examples/experiments/RESULTS.md, "The Gemini teacher end to end"). It
// validates every request as the tests' fake does and answers by a pixel rule of its own: the
// segment whose frames change more from the first to the last is the one "achieving more"
// ("no difference" within 10 %). That rule is a stand-in, not a model of Gemini's judgement.
//
//   fake_vlm_server --url-file URL [--latency SECONDS]   (runs until SIGINT or SIGTERM)
// writes its base URL (http://127.0.0.1:PORT) to URL once it listens; the key is the fake's
// (printed), the model gemini-2.5-flash. On exit it prints the requests it answered and every
// problem it saw in a request (none is the expected outcome).
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "fake_gemini.hpp"

namespace {

/// Sum over pixels of |last - first|: how much a segment's frames change.
double change(const std::vector<plare::rgb_image>& seg) {
  if (seg.size() < 2) return 0;
  const auto& a = seg.front().pixels;
  const auto& b = seg.back().pixels;
  double s = 0;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i)
    s += std::abs(static_cast<int>(a[i]) - static_cast<int>(b[i]));
  return s;
}

std::string motion_rule(const std::vector<plare::rgb_image>& a,
                        const std::vector<plare::rgb_image>& b) {
  const double ca = change(a), cb = change(b);
  if (std::abs(ca - cb) <= 0.1 * std::max(ca, cb)) return "no difference";
  return ca > cb ? "first" : "second";
}

}  // namespace

int main(int argc, char** argv) {
  std::string url_file;
  double latency = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--url-file" && i + 1 < argc)
      url_file = argv[++i];
    else if (a == "--latency" && i + 1 < argc)
      latency = std::atof(argv[++i]);
    else {
      std::fprintf(stderr, "usage: fake_vlm_server --url-file FILE [--latency SECONDS]\n");
      return 2;
    }
  }
  if (url_file.empty()) {
    std::fprintf(stderr, "fake_vlm_server: --url-file is required\n");
    return 2;
  }
  // block the signals before the server's threads start, so only sigwait below takes them
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);

  plare_test::fake_gemini f(16);
  f.rule = motion_rule;
  f.latency_seconds = latency;
  f.start();
  {
    const std::string tmp = url_file + ".tmp";
    std::ofstream(tmp) << f.base_url() << "\n";
    std::rename(tmp.c_str(), url_file.c_str());  // whole or absent for a reader polling it
  }
  std::printf("fake_vlm_server: %s, key %s, model gemini-2.5-flash\n", f.base_url().c_str(),
              f.key.c_str());
  std::fflush(stdout);
  int sig = 0;
  sigwait(&set, &sig);
  f.stop();
  const auto problems = f.problems();
  std::printf("fake_vlm_server: %zu requests, %zu distinct bodies answered, %zu problems\n",
              f.requests().size(), f.distinct_delivered(), problems.size());
  for (const auto& p : problems) std::printf("  problem: %s\n", p.c_str());
  return problems.empty() ? 0 : 1;
}
