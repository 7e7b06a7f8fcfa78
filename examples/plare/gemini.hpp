// SPDX-License-Identifier: MIT
// `plare label --teacher gemini|openai`: the options of the VLM teachers (Gemini's native API,
// and any OpenAI-compatible chat/completions server) and the functions that build them (with
// the frame renderer they need) from them.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <memory>
#include <nlohmann/json.hpp>
#include <plare/env/any_environment.hpp>
#include <plare/label/frames.hpp>
#include <string>

#if defined(PLARE_HAS_HTTP) && defined(PLARE_HAS_IMAGE)
#include <plare/http/gemini.hpp>
#include <plare/http/openai.hpp>
#include <plare/http/batch.hpp>
#define PLARE_CLI_HAS_GEMINI 1
#endif

namespace plare_cli {

struct gemini_cli_options {
  std::string model;     ///< default: gemini-3.5-flash for gemini; required for openai
  std::string base_url;  ///< default: PLARE_VLM_BASE_URL, else Google's endpoint (gemini) or
                         ///< llama-server's (openai)
  std::string prompts;   ///< default: the task's file in the program's prompt directory
  int stages = 2;
  std::string images = "composite";
  std::string camera = "corner2";
  int width = 200, height = 200;
  long long render_threads = 2;
  double rpm = 0;
  double price_in = 0.30, price_out = 2.50;  ///< USD per million tokens (see the README)
  double max_cost = 0;
  double timeout = 180;
  long long max_connections = 8;
  int thinking_budget = -2;
  std::string thinking_level;
  double vlm_temperature = -1;
  long long dry_run = 0;  ///< > 0: build the requests of this many pairs, send nothing
  std::string dump_images;
  std::string stage2 = "text";
  bool both_orders = false;
  std::string response_format = "json_schema";
  std::string reasoning_effort;
  bool batch_api = false;       ///< gemini: through the Batch API (half price, answers within 24 h)
  double batch_poll = 10;       ///< seconds before the first poll of a batch job
  double batch_poll_max = 120;  ///< the longest wait between polls
  CLI::Option* price_in_opt = nullptr;  ///< given or not (openai: 0 unless given)
  CLI::Option* price_out_opt = nullptr;
};

inline void add_gemini_options(CLI::App& app, gemini_cli_options& o) {
  auto* g = app.add_option_group(
      "VLM teachers (--teacher gemini: the key is read from GEMINI_API_KEY; --teacher openai: an "
      "OpenAI-compatible "
      "server, the key, if any, from OPENAI_API_KEY)");
  g->add_option("--model", o.model,
                "model id (gemini default gemini-3.5-flash; openai: the served model, required; "
                "checked at start-up)");
  g->add_option("--base-url", o.base_url,
                "API base URL (default $PLARE_VLM_BASE_URL, else Google's for gemini, "
                "http://127.0.0.1:8080/v1 for openai; "
                "openai: the root /chat/completions is appended to, e.g. http://HOST:11434/v1 or "
                "https://generativelanguage.googleapis.com/v1beta/openai)");
  g->add_option("--prompts", o.prompts,
                "prompt file (default: the task's file in examples/prompts)");
  g->add_option("--stages", o.stages, "2: analysis, then the label (PLARE); 1: the label directly")
      ->check(CLI::IsMember({1, 2}));
  g->add_option("--images", o.images,
                "composite: one image per segment (PLARE); separate: each frame")
      ->check(CLI::IsMember({"composite", "separate"}));
  g->add_option("--camera", o.camera,
                "camera the frames are rendered from (default corner2, PLARE's)");
  g->add_option("--width", o.width, "frame width (default 200)")->check(CLI::PositiveNumber);
  g->add_option("--height", o.height, "frame height (default 200)")->check(CLI::PositiveNumber);
  g->add_option("--render-threads", o.render_threads,
                "threads rendering frames ahead of the requests")
      ->check(CLI::PositiveNumber);
  g->add_option("--rpm", o.rpm, "at most this many requests a minute (0: no cap)")
      ->check(CLI::NonNegativeNumber);
  o.price_in_opt =
      g->add_option("--price-in", o.price_in,
                    "USD per million input tokens, for the cost estimate (openai: 0 unless given)")
          ->check(CLI::NonNegativeNumber);
  o.price_out_opt =
      g->add_option("--price-out", o.price_out, "USD per million output tokens (thinking included)")
          ->check(CLI::NonNegativeNumber);
  g->add_option("--max-cost", o.max_cost,
                "stop before the estimated spend exceeds this many USD (0: no cap)")
      ->check(CLI::NonNegativeNumber);
  g->add_option("--timeout", o.timeout, "seconds a request may take (default 180)")
      ->check(CLI::PositiveNumber);
  g->add_option("--max-connections", o.max_connections, "HTTP connections to the API")
      ->check(CLI::PositiveNumber);
  g->add_option("--thinking-budget", o.thinking_budget,
                "thinking tokens (-1 dynamic; default by model family)");
  g->add_option("--thinking-level", o.thinking_level,
                "gemini-3 thinking level (minimal, low, medium, high)");
  g->add_option("--vlm-temperature", o.vlm_temperature,
                "sampling temperature (default by model family)");
  g->add_option("--dry-run", o.dry_run,
                "render and build the requests of the first N pairs, send nothing")
      ->check(CLI::NonNegativeNumber);
  g->add_option("--dump-images", o.dump_images,
                "write every image exactly as sent (PNG) into this directory");
  g->add_option("--stage2", o.stage2,
                "text: the analysis as text only (PLARE's, cheaper); conversation: images, the "
                "analysis and the question in "
                "one multi-turn request (the images are paid again)")
      ->check(CLI::IsMember({"text", "conversation"}));
  g->add_flag("--both-orders", o.both_orders,
              "ask each pair in both orders; keep the label only where the answers agree (else "
              "equal); twice the calls");
  g->add_option("--response-format", o.response_format,
                "openai: how the label is constrained: json_schema, json_object or none (plain "
                "text, parsed leniently)")
      ->check(CLI::IsMember({"json_schema", "json_object", "none"}));
  g->add_option("--reasoning-effort", o.reasoning_effort,
                "openai: reasoning_effort sent to the server (e.g. none, low)");
  g->add_flag("--batch-api", o.batch_api,
              "gemini: submit the pending pairs as Batch API jobs (stage 1, then stage 2; half the "
              "price, answers within 24 h); "
              "the job ids are kept in the store, so a stopped run resumes polling the same jobs "
              "(tested against a fake only)");
  g->add_option(
       "--batch-poll", o.batch_poll,
       "gemini --batch-api: seconds before the first poll of a job (then 1.5 x longer each time)")
      ->check(CLI::PositiveNumber);
  g->add_option("--batch-poll-max", o.batch_poll_max,
                "gemini --batch-api: the longest wait between polls, in seconds")
      ->check(CLI::PositiveNumber);
}

#ifdef PLARE_CLI_HAS_GEMINI
/// A VLM teacher and its renderer for a dataset of `task`.
template <class Teacher>
struct vlm_setup {
  std::unique_ptr<Teacher> teacher;
  std::unique_ptr<plare::state_renderer> renderer;
};
using gemini_setup = vlm_setup<plare::http::gemini_teacher>;
using openai_setup = vlm_setup<plare::http::openai_teacher>;

namespace detail {
/// --base-url, else PLARE_VLM_BASE_URL, else the API's own address.
inline std::string base_url(const gemini_cli_options& o, const char* fallback) {
  const char* env_url = std::getenv("PLARE_VLM_BASE_URL");
  return !o.base_url.empty() ? o.base_url : env_url && *env_url ? env_url : fallback;
}
inline std::string env_key(const char* name) {
  const char* key = std::getenv(name);
  return key ? key : "";
}
/// --prompts, else the task's file in the program's prompts folder.
inline plare::http::prompt_templates prompts_for(const gemini_cli_options& o,
                                                 const plare::task_info& task) {
  std::string prompts = o.prompts;
  if (prompts.empty()) {
#ifdef PLARE_PROMPTS_DIR
    prompts = std::string(PLARE_PROMPTS_DIR) + "/" + task.name + ".txt";
#endif
    if (prompts.empty() || !std::filesystem::exists(prompts))
      throw plare::usage_error("--prompts",
                               "no prompt file for task '" + task.name + "'" +
                                   (prompts.empty() ? std::string() : " at " + prompts) +
                                   "; give one with --prompts");
  }
  return plare::http::load_prompt_templates(prompts);
}
/// The options both teachers share: stages, images, the pair flow, cost cap, transport.
template <class Options>
void set_shared(Options& g, const gemini_cli_options& o, const plare::task_info& task) {
  g.prompts = prompts_for(o, task);
  g.stages = o.stages;
  g.stage2 = o.stage2 == "conversation" ? plare::http::stage2_mode::conversation
                                        : plare::http::stage2_mode::text;
  g.both_orders = o.both_orders;
  g.images = o.images == "separate" ? plare::http::image_mode::separate
                                    : plare::http::image_mode::composite;
  g.max_cost = o.max_cost;
  g.dump_images = o.dump_images;
  g.http.rpm = o.rpm;
  g.http.total_timeout_ms = static_cast<long>(o.timeout * 1000);
  g.http.max_host_connections = o.max_connections;
}
/// The teacher from `g`, the renderer from the camera options; `settings` receives what
/// defines the answers (stored with the labels).
template <class Teacher, class Options>
vlm_setup<Teacher> finish_setup(Options g, const gemini_cli_options& o,
                                const plare::task_info& task, nlohmann::json& settings,
                                const char* name) {
  vlm_setup<Teacher> s;
  s.teacher = std::make_unique<Teacher>(std::move(g));
  plare::state_renderer_options r;
  r.camera = o.camera;
  r.width = o.width;
  r.height = o.height;
  r.threads = o.render_threads;
  auto make = task.make_environment;
  s.renderer = std::make_unique<plare::state_renderer>([make] { return make({}); }, r);
  settings = s.teacher->settings();
  settings["teacher"] = name;
  return s;
}
}  // namespace detail

/// The Gemini teacher and its renderer; reads the key from GEMINI_API_KEY.
inline gemini_setup make_gemini(const gemini_cli_options& o, const plare::task_info& task,
                                nlohmann::json& settings) {
  plare::http::gemini_options g;
  g.model = o.model.empty() ? "gemini-3.5-flash" : o.model;
  g.base_url = detail::base_url(o, "https://generativelanguage.googleapis.com");
  g.api_key = detail::env_key("GEMINI_API_KEY");
  detail::set_shared(g, o, task);
  g.temperature = o.vlm_temperature;
  g.thinking_budget = o.thinking_budget;
  g.thinking_level = o.thinking_level;
  g.price_in = o.price_in;
  g.price_out = o.price_out;
  return detail::finish_setup<plare::http::gemini_teacher>(std::move(g), o, task, settings,
                                                           "gemini");
}

/// The OpenAI-compatible teacher and its renderer; reads the key (optional) from OPENAI_API_KEY.
inline openai_setup make_openai(const gemini_cli_options& o, const plare::task_info& task,
                                nlohmann::json& settings) {
  if (o.model.empty())
    throw plare::usage_error(
        "--model",
        "is required with --teacher openai: the model id the server serves (its /models list)");
  plare::http::openai_options g;
  g.model = o.model;
  g.base_url = detail::base_url(o, "http://127.0.0.1:8080/v1");
  g.api_key = detail::env_key("OPENAI_API_KEY");
  detail::set_shared(g, o, task);
  if (o.vlm_temperature >= 0) g.temperature = o.vlm_temperature;
  g.response_format = o.response_format;
  g.reasoning_effort = o.reasoning_effort;
  // a local server costs nothing: prices only when given
  g.price_in = o.price_in_opt && o.price_in_opt->count() ? o.price_in : 0.0;
  g.price_out = o.price_out_opt && o.price_out_opt->count() ? o.price_out : 0.0;
  return detail::finish_setup<plare::http::openai_teacher>(std::move(g), o, task, settings,
                                                           "openai");
}
#endif

}  // namespace plare_cli
