// SPDX-License-Identifier: MIT
// Child process of the Gemini kill test: labels drawer-open pairs through the Gemini teacher
// against the test's fake server, resuming the store, until done or SIGKILLed.
// usage: gemini_kill_driver DATASET STORE BASE_URL PAIRS IN_FLIGHT PROMPTS_DIR (key in
// GEMINI_API_KEY)
#include <cstdio>
#include <cstdlib>
#include <plare/io/dataset_io.hpp>
#include <plare/io/label_run.hpp>
#include <plare/select/frames.hpp>

#include "drawer_fixture.hpp"

int main(int argc, char** argv) {
  if (argc != 7) {
    std::fprintf(stderr,
                 "usage: gemini_kill_driver DATASET STORE BASE_URL PAIRS IN_FLIGHT PROMPTS_DIR\n");
    return 2;
  }
  try {
    const auto ds = plare::io::load_dataset<double>(argv[1]);
    const char* key = std::getenv("GEMINI_API_KEY");
    auto o = plare_test::drawer_teacher_options(argv[3], key ? key : "", 50);
    o.prompts = plare::http::load_prompt_templates(std::string(argv[6]) + "/drawer-open.txt");
    plare::http::gemini_teacher teacher(o);
    const auto renderer = plare_test::drawer_renderer();
    const plare::uniform_pair_sampler sampler{plare_test::segment_length, 11};
    plare::io::label_run_options opt;
    opt.store = argv[2];
    opt.pairs = std::atoll(argv[4]);
    opt.seed = 3;
    opt.max_in_flight = std::atoll(argv[5]);
    opt.extra_settings = teacher.settings();
    const auto res =
        plare::io::run_labelling(ds, sampler, plare::plare_frames(), renderer, teacher, opt);
    std::printf("labelled %lld\n", static_cast<long long>(res.summary.labelled));
    return res.summary.labelled == opt.pairs ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
