// SPDX-License-Identifier: MIT
/// @file http/batch.hpp
/// @brief `run_batch_labelling`: a labelling run through Gemini's Batch API (vlm-api.md 1.11,
///        `models/{model}:batchGenerateContent`, half the price, answers within 24 h) for large
///        offline label runs: the pending pairs' stage-1 requests go as one batch job, then,
///        once those answers are in, their stage-2 requests as a second job. The answers are
///        filed as the same label and failure records an online run writes (the same requests,
///        parsing, unsure/equal handling and bad-reply rules), in the same store.
///
/// Durability (a `kill -9` at any moment must never pay twice). Each job is three run entries
/// of the label store (store.hpp), each durable before the next step:
/// 1. `batch_submit`: the job's unique display name, its stage and the pairs (and attempts) it
///    covers, written before the create request is sent;
/// 2. `batch_job`: the job's id (`batches/...`) once the API returned it; only then is it
///    polled;
/// 3. `batch_end`: its final state, after every answer of it is filed.
/// A rerun polls every job that has no `batch_end` instead of submitting its pairs again. A
/// submit without its id (killed while the create request was in flight) is looked up by its
/// display name in the list of batches; found, it is polled; not found, it was never created
/// and its pairs are submitted again. Stage-1 analyses are kept as `batch_analysis` entries, so
/// a run killed between the two jobs submits stage 2 from them. Filing is idempotent: a pair
/// that already has its record is skipped when a job's answers are read again.
///
/// Outcomes. A succeeded job's answers are read from its inline responses (requests are sent
/// inline: several jobs when they exceed `max_job_bytes`, the API's inline limit being 20 MB).
/// A per-item error, a blocked or empty answer, or an answer no label parses from is a failure
/// record for that pair only. A job that ends failed, cancelled or expired files a failure
/// record (naming the job and its state) for each of its pairs: nothing is resubmitted on its
/// own, since a failed job may be a bad request paid again; `--retry-failed` submits them anew.
///
/// Polling waits `poll_initial_seconds`, then `poll_factor` times longer each poll up to
/// `poll_max_seconds`. Not supported yet: `--both-orders` and `--stage2 conversation` (refused
/// with a usage error), and JSONL file input and output through the Files API.
#pragma once

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <functional>
#include <future>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <unistd.h>
#include <vector>

#include "plare/http/gemini.hpp"
#include "plare/io/label_run.hpp"

PLARE_BEGIN_NAMESPACE
namespace http {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

struct batch_options {
  double poll_initial_seconds = 10;  ///< the wait before the first poll of a job
  double poll_max_seconds = 120;     ///< the longest wait between polls
  double poll_factor = 1.5;          ///< each wait is this much longer than the last
  /// Inline requests per job stay below this many bytes (the API's limit is 20 MB); more
  /// requests go as further jobs.
  std::size_t max_job_bytes = std::size_t{19} << 20;
  double price_factor = 0.5;  ///< the Batch API's price relative to the online one
  /// Progress lines ("submitted batches/...", state changes); none if empty.
  std::function<void(const std::string&)> on_event;
};

/// One answer of a batch job's output.
struct batch_item {
  std::string key;  ///< the request's `metadata.key` (empty: matched by position)
  bool has_response = false;
  nlohmann::json response;  ///< a GenerateContentResponse
  std::string error;        ///< the item's error status, as text
};

/// What a batch operation (create, get, list entry) says.
struct batch_status {
  bool parsed = false;
  std::string name, display_name, state;  ///< state as sent (BATCH_STATE_... or JOB_STATE_...)
  bool done = false;
  std::string error;  ///< the operation's error, as text
  bool has_inline = false;
  std::vector<batch_item> items;
  std::string responses_file;  ///< output as a file (not read by plare)
};

/// The state without its prefix: PENDING, RUNNING, SUCCEEDED, FAILED, CANCELLED, EXPIRED.
inline std::string batch_state_short(const std::string& s) {
  for (const char* p : {"BATCH_STATE_", "JOB_STATE_"})
    if (s.rfind(p, 0) == 0) return s.substr(std::strlen(p));
  return s;
}
inline bool batch_state_final(const std::string& s) {
  const auto t = batch_state_short(s);
  return t == "SUCCEEDED" || t == "FAILED" || t == "CANCELLED" || t == "EXPIRED";
}

namespace detail {
/// A google.rpc.Status as "STATUS (code N): message".
inline std::string status_text(const nlohmann::json& e) {
  if (!e.is_object()) return e.dump();
  std::string t = e.contains("status") && e["status"].is_string() ? e["status"].get<std::string>()
                                                                  : std::string();
  if (e.contains("code") && e["code"].is_number_integer())
    t += (t.empty() ? "" : " ") + std::string("(code ") +
         std::to_string(e["code"].get<long long>()) + ")";
  if (e.contains("message") && e["message"].is_string())
    t += (t.empty() ? "" : ": ") + e["message"].get<std::string>();
  return t.empty() ? e.dump() : t;
}
inline const nlohmann::json* path_of(const nlohmann::json& j,
                                     std::initializer_list<const char*> keys) {
  const nlohmann::json* p = &j;
  for (const char* k : keys) {
    if (!p->is_object() || !p->contains(k)) return nullptr;
    p = &(*p)[k];
  }
  return p;
}
}  // namespace detail

/// Reads a batch operation (an object already parsed); never throws. The responses are looked for
/// where the API puts them (`response.inlinedResponses.inlinedResponses`, also
/// `metadata.output...`).
inline batch_status batch_status_of(const nlohmann::json& j) {
  batch_status s;
  if (!j.is_object()) return s;
  s.parsed = true;
  auto str = [](const nlohmann::json* o) {
    return o && o->is_string() ? o->get<std::string>() : std::string();
  };
  const nlohmann::json md = j.contains("metadata") && j["metadata"].is_object() ? j["metadata"] : j;
  s.name = str(detail::path_of(j, {"name"}));
  if (s.name.empty()) s.name = str(detail::path_of(md, {"name"}));
  s.state = str(detail::path_of(md, {"state"}));
  if (s.state.empty()) s.state = str(detail::path_of(j, {"state"}));
  s.display_name = str(detail::path_of(md, {"displayName"}));
  if (s.display_name.empty()) s.display_name = str(detail::path_of(md, {"display_name"}));
  s.done = (j.contains("done") && j["done"].is_boolean() && j["done"].get<bool>()) ||
           batch_state_final(s.state);
  if (j.contains("error")) s.error = detail::status_text(j["error"]);
  const nlohmann::json* list = nullptr;
  for (auto keys :
       {std::initializer_list<const char*>{"response", "inlinedResponses", "inlinedResponses"},
        std::initializer_list<const char*>{"response", "inlinedResponses"},
        std::initializer_list<const char*>{"metadata", "output", "inlinedResponses",
                                           "inlinedResponses"},
        std::initializer_list<const char*>{"response", "output", "inlinedResponses", "responses"}})
    if (const auto* p = detail::path_of(j, keys); p && p->is_array()) {
      list = p;
      break;
    }
  if (list) {
    s.has_inline = true;
    for (const auto& it : *list) {
      batch_item b;
      if (it.is_object()) {
        b.key = str(detail::path_of(it, {"metadata", "key"}));
        if (it.contains("response") && it["response"].is_object()) {
          b.has_response = true;
          b.response = it["response"];
        }
        if (it.contains("error")) b.error = detail::status_text(it["error"]);
      } else {
        b.error = "an output item that is not an object";
      }
      s.items.push_back(std::move(b));
    }
  }
  for (auto keys : {std::initializer_list<const char*>{"response", "responsesFile"},
                    std::initializer_list<const char*>{"metadata", "output", "responsesFile"}})
    if (const auto* p = detail::path_of(j, keys); p && p->is_string())
      s.responses_file = p->get<std::string>();
  return s;
}
/// Parses a batch operation body (a create's or get's answer); never throws.
inline batch_status parse_batch_operation(const std::string& body) {
  return batch_status_of(nlohmann::json::parse(body, nullptr, false));
}

/// A job's id as the API gives it (`batches/` and a URL-safe id); anything else is refused,
/// since it goes into a URL.
inline bool valid_batch_name(const std::string& n) {
  if (n.rfind("batches/", 0) != 0 || n.size() == 8) return false;
  for (std::size_t i = 8; i < n.size(); ++i)
    if (!std::isalnum(static_cast<unsigned char>(n[i])) && n[i] != '-' && n[i] != '_') return false;
  return true;
}

inline request batch_create_request(const gemini_options& o, std::string body) {
  request r;
  r.url = o.base_url + "/v1beta/models/" + o.model + ":batchGenerateContent";
  r.headers = {"Content-Type: application/json", "x-goog-api-key: " + o.api_key};
  r.body = std::move(body);
  return r;
}
inline request batch_get_request(const gemini_options& o, const std::string& name) {
  request r;
  r.method = "GET";
  r.url = o.base_url + "/v1beta/" + name;
  r.headers = {"x-goog-api-key: " + o.api_key};
  return r;
}
inline request batch_list_request(const gemini_options& o, const std::string& page_token) {
  request r;
  r.method = "GET";
  r.url = o.base_url + "/v1beta/batches?pageSize=100";
  if (!page_token.empty()) {
    std::string t;
    for (char c : page_token)
      if (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.') t += c;
    r.url += "&pageToken=" + t;
  }
  r.headers = {"x-goog-api-key: " + o.api_key};
  return r;
}

/// One job of a batch run, for the summary.
struct batch_job_report {
  std::string display_name, name, state;  ///< state: the final one, or the last seen
  int stage = 1;
  std::size_t requests = 0;
  bool resumed = false;  ///< submitted by an earlier run, polled by this one
};

struct batch_run_result {
  io::label_run_result run;
  std::vector<batch_job_report> jobs;
  long long creates = 0;  ///< create requests that made a job (this run)
  long long polls = 0;
  std::int64_t prompt_tokens = 0, output_tokens = 0;
  double cost = 0;   ///< at the batch price (`price_factor` of the teacher's prices)
  std::string note;  ///< why fewer pairs were submitted than pending (max_cost), or empty
};

namespace detail {

inline std::string batch_item_key(index k, int attempt) {
  return "pair-" + std::to_string(k) + "-attempt-" + std::to_string(attempt);
}

struct batch_submission {
  std::string display_name, name;
  int stage = 1;
  std::vector<std::pair<index, int>> items;
  std::int64_t submitted_ms = 0;
  bool ended = false;
  std::size_t report = 0;  ///< index in the result's jobs
};
struct stored_analysis {
  std::string text, thoughts, model_version, job;
  std::int64_t in = -1, out = -1, submitted_ms = 0;
};

/// The batch jobs and stage-1 analyses a label store's run entries record.
struct stored_batch_jobs {
  std::map<std::string, batch_submission> subs;
  std::vector<std::string> order;  ///< display names, in submission order
  std::map<std::pair<index, int>, stored_analysis> analyses;
};
/// Reads the run entries of `c` (see the file comment). A function of its own so that it can be
/// fuzzed (tests/fuzz/fuzz_batch.cpp). @throws data_error naming `file`, the entry's byte
/// offset and what is wrong.
inline stored_batch_jobs read_batch_entries(const io::store_contents& c, const std::string& file) {
  stored_batch_jobs out;
  auto& subs = out.subs;
  auto& order = out.order;
  auto& analyses = out.analyses;
  for (std::size_t i = 0; i < c.entries.size(); ++i) {
    const auto& e = c.entries[i];
    const std::string where = "run entry at byte offset " + std::to_string(c.entry_offsets[i]);
    try {
      const std::string type = e.at("type").get<std::string>();
      if (type == "batch_analysis") {
        stored_analysis a;
        a.text = e.at("analysis").get<std::string>();
        a.thoughts = e.value("thoughts", std::string());
        a.model_version = e.value("model_version", std::string());
        a.job = e.value("job", std::string());
        a.in = plare::io::detail::json_value_or<std::int64_t>(e, "input_tokens", -1);
        a.out = plare::io::detail::json_value_or<std::int64_t>(e, "output_tokens", -1);
        a.submitted_ms = plare::io::detail::json_value_or<std::int64_t>(e, "submitted_unix_ms", 0);
        analyses[{plare::io::detail::json_as<index>(e.at("pair")),
                  plare::io::detail::json_as<int>(e.at("attempt"))}] = std::move(a);
        continue;
      }
      const std::string dn = e.at("display_name").get<std::string>();
      if (type == "batch_submit") {
        auto& s = subs[dn];
        s.display_name = dn;
        s.stage = plare::io::detail::json_as<int>(e.at("stage"));
        for (const auto& it : e.at("items"))
          s.items.push_back({plare::io::detail::json_as<index>(it.at(0)),
                             plare::io::detail::json_as<int>(it.at(1))});
        s.submitted_ms = plare::io::detail::json_value_or<std::int64_t>(e, "unix_ms", 0);
        order.push_back(dn);
        continue;
      }
      if (!subs.count(dn))
        throw std::runtime_error("a " + type + " entry for a job never submitted (" + dn + ")");
      if (type == "batch_job") {
        subs[dn].name = e.at("name").get<std::string>();
        if (!valid_batch_name(subs[dn].name))
          throw std::runtime_error("'" + subs[dn].name + "' is not a batch job id");
      } else if (type == "batch_end") {
        subs[dn].ended = true;
      }
    } catch (const std::exception& ex) {
      throw data_error(file, "batch", where + ": " + ex.what());
    }
  }
  return out;
}

inline response send_and_wait(client& c, request r) {
  std::promise<response> p;
  auto f = p.get_future();
  c.send(std::move(r), [&p](response res) { p.set_value(std::move(res)); });
  return f.get();
}

}  // namespace detail

/// Labels pairs 0..N-1 of `sampler` through Gemini's Batch API (see the file comment), in the
/// label store at `opt.store`, which an online run (`io::run_labelling` with the same teacher) can
/// share: the settings are the same, and so are the records. `opt.max_in_flight` is unused.
/// @throws usage_error for options the Batch API path does not support, or a store made with
///         other settings; plare::error when the API refuses the key or a job cannot be
///         created (the pairs stay submitted; a rerun looks the job up or submits it again).
template <Real Scalar, class Sampler, FrameSelector F, class R>
requires PairSampler<Sampler, Scalar> && FrameRenderer<R, Scalar> batch_run_result
run_batch_labelling(const trajectory_dataset<Scalar>& ds, const Sampler& sampler, const F& frames,
                    const R& renderer, gemini_teacher& teacher, const io::label_run_options& opt,
                    const batch_options& bopt = {}, const io::label_run_callbacks& cb = {}) {
  using clk = std::chrono::steady_clock;
  plare::io::detail::check_run_options(opt);
  const auto& to = teacher.options();
  if (to.both_orders)
    throw usage_error("batch-api",
                      "--both-orders is not supported with --batch-api yet; label online for it");
  if (to.stage2 == stage2_mode::conversation)
    throw usage_error(
        "batch-api",
        "--stage2 conversation is not supported with --batch-api yet; use --stage2 text");
  detail::require(bopt.poll_initial_seconds > 0 &&
                      bopt.poll_max_seconds >= bopt.poll_initial_seconds && bopt.poll_factor >= 1,
                  "batch-poll", "needs 0 < initial <= max and a factor >= 1");
  auto settings = plare::io::label_run_settings(ds, sampler, frames, teacher, opt);
  settings["render"] = nlohmann::json::parse(renderer.settings());
  const auto t0 = clk::now();
  io::label_store store =
      io::label_store::open_or_create(opt.store, settings, opt.store_durability);
  batch_run_result res;
  io::label_run_result& out = res.run;
  std::vector<int> next_attempt;
  plare::io::detail::resume_run(store, opt, settings, sampler, ds, out, next_attempt);
  auto& sum = out.summary;
  sum.mode = "batch";
  const auto N = static_cast<std::size_t>(opt.pairs);
  const std::string file = opt.store.string();
  const std::string teacher_name = teacher.name();
  auto event = [&](const std::string& s) {
    if (bopt.on_event) bopt.on_event(s);
  };

  // ---- the store's jobs and analyses
  auto stored = detail::read_batch_entries(store.contents(), file);
  auto& subs = stored.subs;
  auto& order = stored.order;  // display names, in submission order
  auto& analyses = stored.analyses;

  // an open job's pairs must be part of this run, or their answers could not be filed
  for (const auto& dn : order) {
    if (subs[dn].ended) continue;
    index top = -1;
    for (const auto& ka : subs[dn].items) top = std::max(top, ka.first);
    if (top >= opt.pairs)
      throw usage_error("pairs", "the label store " + file + " has batch job " + dn +
                                     " (not yet collected) covering pair " + std::to_string(top) +
                                     ": rerun with --pairs " + std::to_string(top + 1) +
                                     " or more to collect its answers");
  }

  // ---- HTTP: GETs with the teacher's retries; creates are never retried blindly (a create
  // that timed out may have made a job: it is looked up by its display name first)
  auto hopt = to.http;
  hopt.retry_hint = [](const response& r) { return gemini_protocol::retry_hint(r); };
  hopt.permanent = [](const response& r) { return gemini_protocol::permanent(r); };
  auto copt = hopt;
  copt.retry.max_attempts = 1;
  client http_get(hopt), http_create(copt);
  auto api_error_text = [&](const response& r) {
    const auto e = parse_api_error(r.body);
    std::string t = r.describe();
    if (e.json)
      t += " " + e.status + ": " + e.message;
    else if (!r.body.empty())
      t += ": " + r.body.substr(0, 300);
    return redact(t, to.api_key);
  };
  auto fatal_if_refused = [&](const response& r, const std::string& what) {
    if (r.curl_code != 0) return;
    const std::string why = teacher.protocol().fatal_reason(r);
    if (!why.empty())
      throw error("plare: " + what + ": " + why + ". Every answer so far is in " + file);
  };
  // every batch's display name -> id, from the list (all pages)
  auto list_batches = [&]() {
    std::map<std::string, std::string> found;
    std::string token;
    for (int page = 0; page < 1000; ++page) {
      const response r = detail::send_and_wait(http_get, batch_list_request(to, token));
      if (!r.ok()) {
        fatal_if_refused(r, "listing the batch jobs failed");
        throw error("plare: listing the batch jobs (to find one a killed run created) failed: " +
                    api_error_text(r) + "; rerun later. Every answer so far is in " + file);
      }
      const auto j = nlohmann::json::parse(r.body, nullptr, false);
      const nlohmann::json* ops = detail::path_of(j, {"operations"});
      if (!ops) ops = detail::path_of(j, {"batches"});
      if (ops && ops->is_array())
        for (const auto& op : *ops) {
          const auto st = batch_status_of(op);
          if (!st.display_name.empty() && valid_batch_name(st.name))
            found[st.display_name] = st.name;
        }
      const auto* next = detail::path_of(j, {"nextPageToken"});
      if (!next || !next->is_string() || next->get<std::string>().empty()) break;
      token = next->get<std::string>();
    }
    return found;
  };

  // ---- answers into records
  io::label_run_progress prog;
  prog.total = opt.pairs;
  prog.labelled = sum.resumed_labels;
  prog.failed = sum.resumed_failures;
  auto pending = [&](index k, int a) {
    if (k < 0 || k >= opt.pairs) return false;
    const auto i = static_cast<std::size_t>(k);
    return next_attempt[i] == a && !(out.latest[i] && out.latest[i]->result.ok());
  };
  auto now_ms = [] { return plare::io::detail::unix_ms_now(); };
  // makes durable, then counts and reports, every record of one job
  auto file_records = [&](std::vector<io::store_record>& recs) {
    for (auto& r : recs) store.append_async(r, {});
    store.flush();
    for (auto& r : recs) {
      const auto k = static_cast<std::size_t>(r.pair_index);
      const bool was_failed = out.latest[k].has_value();
      if (was_failed) --prog.failed, ++prog.retried;
      ++prog.asked;
      if (r.result.ok()) {
        ++prog.labelled;
        ++sum.new_labels;
        if (was_failed) ++sum.retried_ok;
      } else {
        ++prog.failed;
        ++sum.new_failures;
      }
      next_attempt[k] = r.attempt + 1;
      out.latest[k] = r;
      prog.elapsed_seconds = std::chrono::duration<double>(clk::now() - t0).count();
      if (cb.on_record) cb.on_record(r);
      if (cb.on_progress) cb.on_progress(prog);
    }
    recs.clear();
  };
  auto make_record = [&](index k, int a, teacher_result r, std::int64_t submitted_ms) {
    io::store_record rec;
    rec.pair_index = k;
    rec.attempt = a;
    rec.pair = sampler.pair(ds, k);
    if (r.latency_seconds <= 0 && submitted_ms > 0)
      r.latency_seconds = static_cast<double>(now_ms() - submitted_ms) / 1000.0;
    rec.result = std::move(r);
    rec.teacher = teacher_name;
    rec.unix_ms = now_ms();
    return rec;
  };
  auto raw_json = [&](const nlohmann::json& j) {
    return redact(j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), to.api_key);
  };

  // files one finished job's answers (idempotent: pairs already answered are skipped)
  auto file_job = [&](detail::batch_submission& s, const batch_status& st) {
    const std::string state = batch_state_short(st.state);
    const bool label_stage = s.stage == 2 || to.stages == 1;
    const std::string where = to.stages == 1 ? "label request"
                              : s.stage == 1 ? "stage 1 (analysis)"
                                             : "stage 2 (label)";
    std::map<std::string, const batch_item*> by_key;
    for (const auto& it : st.items)
      if (!it.key.empty()) by_key[it.key] = &it;
    std::vector<io::store_record> recs;
    std::vector<nlohmann::json> kept;
    std::size_t position = 0;
    for (const auto& ka : s.items) {
      // not a structured binding: the lambdas below capture k and a, which Clang before 16
      // refuses for bindings (P1091; the fuzz build is Clang 14)
      const index k = ka.first;
      const int a = ka.second;
      const std::size_t pos = position++;
      if (!pending(k, a)) continue;
      if (s.stage == 1 && to.stages == 2 && analyses.count({k, a})) continue;
      const detail::stored_analysis* first = nullptr;
      if (s.stage == 2) {
        auto it = analyses.find({k, a});
        if (it == analyses.end())
          throw data_error(file, "batch",
                           "stage-2 job " + s.display_name + " covers pair " + std::to_string(k) +
                               " attempt " + std::to_string(a) + ", which has no stored analysis");
        first = &it->second;
      }
      auto fail = [&](const std::string& why, nlohmann::json raw = nlohmann::json::object()) {
        raw["batch"] = s.name;
        if (first) raw["analysis"] = first->text;
        auto r = teacher_result::failure(redact(why, to.api_key), raw_json(raw));
        recs.push_back(
            make_record(k, a, std::move(r), first ? first->submitted_ms : s.submitted_ms));
      };
      if (state != "SUCCEEDED") {
        fail("batch job " + s.name + " (" + where + ") ended " + st.state +
             (st.error.empty() ? std::string() : " (" + st.error + ")") +
             ": no answer; rerun with --retry-failed to submit the pair again");
        continue;
      }
      if (!st.has_inline) {
        fail(
            "batch job " + s.name + " succeeded but its output is " +
            (st.responses_file.empty() ? std::string("missing") : "the file " + st.responses_file) +
            ", which plare does not read (it sends inline requests and reads inline responses)");
        continue;
      }
      const batch_item* item = nullptr;
      if (auto it = by_key.find(detail::batch_item_key(k, a)); it != by_key.end())
        item = it->second;
      else if (by_key.empty() && pos < st.items.size())
        item = &st.items[pos];  // no keys: in request order
      if (!item) {
        fail(where + ": batch job " + s.name + " has no answer for this request in its output");
        continue;
      }
      if (!item->error.empty() || !item->has_response) {
        fail(where + " failed in batch job " + s.name + ": " +
             (item->error.empty() ? std::string("no response") : item->error));
        continue;
      }
      const std::string body = item->response.dump();
      const vlm_answer ans = teacher.protocol().parse(body);
      if (ans.prompt_tokens > 0) res.prompt_tokens += ans.prompt_tokens;
      if (ans.output_tokens > 0) res.output_tokens += ans.output_tokens;
      const std::string excerpt = body.size() <= 2000 ? body : body.substr(0, 2000) + "...";
      if (!ans.has_text()) {
        teacher_result r =
            teacher_result::failure(where + ": " + ans.no_text + " (batch job " + s.name + ")",
                                    redact(excerpt, to.api_key));
        recs.push_back(
            make_record(k, a, std::move(r), first ? first->submitted_ms : s.submitted_ms));
        continue;
      }
      if (!label_stage) {  // an analysis for the stage-2 job
        nlohmann::json e = {
            {"type", "batch_analysis"}, {"pair", k},     {"attempt", a},
            {"analysis", ans.text},     {"job", s.name}, {"submitted_unix_ms", s.submitted_ms},
            {"unix_ms", now_ms()}};
        if (!ans.thoughts.empty()) e["thoughts"] = ans.thoughts;
        if (!ans.model_version.empty()) e["model_version"] = ans.model_version;
        if (ans.prompt_tokens >= 0) e["input_tokens"] = ans.prompt_tokens;
        if (ans.output_tokens >= 0) e["output_tokens"] = ans.output_tokens;
        kept.push_back(std::move(e));
        continue;
      }
      nlohmann::json raw;
      if (first) raw["analysis"] = first->text;
      raw["answer"] = ans.text;
      const std::string mv = !ans.model_version.empty() ? ans.model_version
                             : first                    ? first->model_version
                                                        : std::string();
      if (!mv.empty()) raw["model_version"] = mv;
      const std::string thoughts = (first ? first->thoughts : std::string()) + ans.thoughts;
      if (!thoughts.empty()) raw["thoughts"] = thoughts;
      raw["batch"] = first ? nlohmann::json{{"stage1", first->job}, {"stage2", s.name}}
                           : nlohmann::json{{"stage1", s.name}};
      const auto l = parse_label(ans.text);
      teacher_result r = l ? teacher_result::success(*l, raw_json(raw))
                           : teacher_result::failure(where + ": unparseable answer", raw_json(raw));
      const std::int64_t in = std::max<std::int64_t>(ans.prompt_tokens, 0) +
                              (first ? std::max<std::int64_t>(first->in, 0) : 0);
      const std::int64_t o = std::max<std::int64_t>(ans.output_tokens, 0) +
                             (first ? std::max<std::int64_t>(first->out, 0) : 0);
      if (ans.prompt_tokens >= 0 || (first && first->in >= 0)) r.input_tokens = in;
      if (ans.output_tokens >= 0 || (first && first->out >= 0)) r.output_tokens = o;
      recs.push_back(make_record(k, a, std::move(r), first ? first->submitted_ms : s.submitted_ms));
    }
    for (const auto& e : kept) store.append_entry_async(e);
    file_records(recs);  // flushes the analyses too
    for (const auto& e : kept) {
      auto& a = analyses[{e["pair"].get<index>(), e["attempt"].get<int>()}];
      a.text = e["analysis"];
      a.thoughts = e.value("thoughts", std::string());
      a.model_version = e.value("model_version", std::string());
      a.job = s.name;
      a.in = e.value("input_tokens", std::int64_t{-1});
      a.out = e.value("output_tokens", std::int64_t{-1});
      a.submitted_ms = s.submitted_ms;
    }
    store.append_entry({{"type", "batch_end"},
                        {"display_name", s.display_name},
                        {"name", s.name},
                        {"state", st.state},
                        {"unix_ms", now_ms()}});
    s.ended = true;
    res.jobs[s.report].state = st.state;
    event("batch job " + s.name + " (stage " + std::to_string(s.stage) + ", " +
          std::to_string(s.items.size()) + " requests) ended " + st.state +
          (st.error.empty() ? std::string() : ": " + st.error));
  };

  for (const auto& dn : order) {
    auto& s = subs[dn];
    s.report = res.jobs.size();
    res.jobs.push_back({dn, s.name, s.ended ? "filed" : "", s.stage, s.items.size(), true});
  }
  for (const auto& dn : order) {
    auto& s = subs[dn];
    if (s.ended) res.jobs[s.report].resumed = false;  // finished before this run: not part of it
  }

  // ---- submits without an id: created or not?
  {
    bool any = false;
    for (const auto& dn : order) any |= !subs[dn].ended && subs[dn].name.empty();
    if (any) {
      const auto found = list_batches();
      for (const auto& dn : order) {
        auto& s = subs[dn];
        if (s.ended || !s.name.empty()) continue;
        if (auto it = found.find(dn); it != found.end()) {
          s.name = it->second;
          store.append_entry({{"type", "batch_job"},
                              {"display_name", dn},
                              {"name", s.name},
                              {"unix_ms", now_ms()},
                              {"found_by", "list"}});
          res.jobs[s.report].name = s.name;
          event("found batch job " + s.name + " (" + dn +
                "), created by a run that was stopped before it recorded the id");
        } else {
          store.append_entry({{"type", "batch_end"},
                              {"display_name", dn},
                              {"state", "NOT_CREATED"},
                              {"unix_ms", now_ms()}});
          s.ended = true;
          res.jobs[s.report].state = "NOT_CREATED";
          event("batch job " + dn +
                " was never created (not in the list of batches): its pairs are submitted again");
        }
      }
    }
  }

  // ---- the work, as of now: pairs without an answer and not in an open job
  std::set<std::pair<index, int>> covered;
  for (const auto& dn : order)
    if (!subs[dn].ended)
      for (const auto& ka : subs[dn].items) covered.insert(ka);
  struct work_item {
    index k;
    int attempt;
    pair_ref pair;
  };
  std::vector<work_item> work;
  for (std::size_t k = 0; k < N; ++k) {
    const auto& l = out.latest[k];
    if (l && (l->result.ok() || !opt.retry_failed)) continue;
    const std::pair<index, int> ka{static_cast<index>(k), next_attempt[k]};
    if (covered.count(ka) || analyses.count(ka)) continue;
    work.push_back({ka.first, ka.second, sampler.pair(ds, ka.first)});
  }
  if (to.max_cost > 0 && !work.empty()) {
    const auto images =
        static_cast<std::int64_t>(to.images == image_mode::composite
                                      ? 2
                                      : 2 * frames.select(work.front().pair.first.length).size());
    const double per_pair = teacher.estimated_pair_cost(images) * bopt.price_factor;
    const auto affordable = static_cast<std::size_t>(std::max(0.0, to.max_cost / per_pair));
    if (affordable < work.size()) {
      res.note = "submitted " + std::to_string(affordable) + " of " + std::to_string(work.size()) +
                 " pending pairs: more would take the estimated spend past --max-cost " +
                 std::to_string(to.max_cost) + " USD";
      work.resize(affordable);
    }
  }
  prog.to_ask = static_cast<index>(work.size() + covered.size());
  if (cb.on_progress) cb.on_progress(prog);

  // ---- polling every open job until it ends
  auto poll_open = [&] {
    double wait = bopt.poll_initial_seconds;
    for (;;) {
      std::vector<detail::batch_submission*> open;
      for (const auto& dn : order)
        if (!subs[dn].ended && !subs[dn].name.empty()) open.push_back(&subs[dn]);
      if (open.empty()) return;
      // wait in short slices, so that a progress callback (which may stop the run) runs
      const auto until = clk::now() + std::chrono::duration_cast<clk::duration>(
                                          std::chrono::duration<double>(wait));
      while (clk::now() < until) {
        std::this_thread::sleep_for(
            std::min<clk::duration>(until - clk::now(), std::chrono::milliseconds(200)));
        prog.elapsed_seconds = std::chrono::duration<double>(clk::now() - t0).count();
        if (cb.on_progress) cb.on_progress(prog);
      }
      for (auto* s : open) {
        const response r = detail::send_and_wait(http_get, batch_get_request(to, s->name));
        ++res.polls;
        if (!r.ok()) {
          fatal_if_refused(r, "polling batch job " + s->name + " failed");
          if (r.curl_code == 0 && r.status == 404) {  // gone (deleted): its pairs have no answer
            batch_status gone;
            gone.state = "NOT_FOUND";
            gone.error = api_error_text(r);
            file_job(*s, gone);
            continue;
          }
          event("polling " + s->name + " failed (" + api_error_text(r) + "); polling again later");
          continue;
        }
        const auto st = parse_batch_operation(r.body);
        if (!st.parsed) {
          event("polling " + s->name + ": the answer is not JSON; polling again later");
          continue;
        }
        if (!st.done) {
          if (res.jobs[s->report].state != st.state)
            event("batch job " + s->name + ": " + st.state);
          res.jobs[s->report].state = st.state;
          continue;
        }
        file_job(*s, st);
      }
      wait = std::min(wait * bopt.poll_factor, bopt.poll_max_seconds);
    }
  };

  // ---- submitting: chunks under max_job_bytes, each recorded before and after its create
  auto submit = [&](int stage, std::vector<std::pair<std::pair<index, int>, std::string>>& bodies) {
    static std::atomic<unsigned> counter{0};
    std::size_t i = 0;
    while (i < bodies.size()) {
      const std::string dn =
          "plare-" + plare::io::detail::hex32(static_cast<std::uint32_t>(now_ms() & 0xffffffffu)) +
          "-" + std::to_string(::getpid()) + "-" + std::to_string(counter.fetch_add(1)) + "-stage" +
          std::to_string(stage);
      std::string body = "{\"batch\":{\"displayName\":" + nlohmann::json(dn).dump() +
                         ",\"inputConfig\":{\"requests\":{\"requests\":[";
      const std::size_t head = body.size();
      nlohmann::json items = nlohmann::json::array();
      detail::batch_submission s;
      s.display_name = dn;
      s.stage = stage;
      for (; i < bodies.size(); ++i) {
        const auto& [ka, b] = bodies[i];
        std::string one = "{\"request\":" + b + ",\"metadata\":{\"key\":\"" +
                          detail::batch_item_key(ka.first, ka.second) + "\"}}";
        if (body.size() > head && body.size() + one.size() + 8 > bopt.max_job_bytes) break;
        if (body.size() > head) body += ",";
        body += one;
        items.push_back({ka.first, ka.second});
        s.items.push_back(ka);
      }
      body += "]}}}}";
      for (std::size_t j = i - s.items.size(); j < i; ++j)
        std::string().swap(bodies[j].second);  // in `body` now
      s.submitted_ms = now_ms();
      store.append_entry({{"type", "batch_submit"},
                          {"display_name", dn},
                          {"stage", stage},
                          {"model", to.model},
                          {"items", items},
                          {"requests", s.items.size()},
                          {"bytes", body.size()},
                          {"unix_ms", s.submitted_ms}});
      // the create: on a retryable failure, the job may exist all the same; look before resending
      for (int attempt = 1;; ++attempt) {
        const response r = detail::send_and_wait(http_create, batch_create_request(to, body));
        if (r.ok()) {
          const auto st = parse_batch_operation(r.body);
          if (!valid_batch_name(st.name))
            throw error("plare: the Batch API's answer to creating " + dn + " has no job id: " +
                        r.body.substr(0, 300) + ". Rerun: the job is looked up by its name");
          s.name = st.name;
          break;
        }
        fatal_if_refused(r, "creating batch job " + dn + " failed");
        const bool retryable = r.curl_code != 0 ? plare::http::detail::retryable_curl(r.curl_code)
                                                : plare::http::detail::retryable_status(r.status) &&
                                                      !gemini_protocol::permanent(r);
        if (!retryable || attempt >= std::max(to.http.retry.max_attempts, 1))
          throw error("plare: creating batch job " + dn + " (" + std::to_string(s.items.size()) +
                      " requests) failed: " + api_error_text(r) +
                      ". The pairs are recorded as submitted; a rerun looks the job up and submits "
                      "them again if it was never made");
        if (auto found = list_batches(); found.count(dn)) {
          s.name = found[dn];
          break;
        }
        const double hint = std::max(gemini_protocol::retry_hint(r),
                                     plare::http::detail::parse_retry_after(r.retry_after));
        const double backoff =
            std::max(hint, std::min(to.http.retry.cap_seconds,
                                    to.http.retry.base_seconds * std::pow(2.0, attempt - 1)));
        std::this_thread::sleep_for(to.http.time->real(
            std::chrono::duration_cast<clk::duration>(std::chrono::duration<double>(backoff))));
      }
      ++res.creates;
      store.append_entry(
          {{"type", "batch_job"}, {"display_name", dn}, {"name", s.name}, {"unix_ms", now_ms()}});
      event("submitted batch job " + s.name + " (stage " + std::to_string(stage) + ", " +
            std::to_string(s.items.size()) + " requests, " + std::to_string(body.size() / 1024) +
            " KiB)");
      s.report = res.jobs.size();
      res.jobs.push_back({dn, s.name, "BATCH_STATE_PENDING", stage, s.items.size(), false});
      order.push_back(dn);
      subs[dn] = std::move(s);
    }
  };

  // 1. jobs of earlier runs
  poll_open();
  // 2. stage 1 (or the only stage) of the new work
  if (!work.empty()) {
    std::vector<std::pair<std::pair<index, int>, std::string>> bodies;
    std::vector<io::store_record> failed;
    {
      std::vector<pair_ref> pairs;
      for (const auto& w : work) pairs.push_back(w.pair);
      const auto window = static_cast<std::size_t>(2 + 2 * std::max<index>(renderer.threads(), 1));
      plare::io::detail::render_source<Scalar, R, F, gemini_teacher> source(ds, renderer, frames,
                                                                            teacher, window);
      source.start(pairs);
      // a job is submitted as soon as its requests are built: memory holds one job's worth
      std::size_t bytes = 200;
      for (std::size_t i = 0; i < work.size(); ++i) {
        std::string body;
        try {
          auto& v = source.get(i);
          body = teacher.stage1_body(v.first, v.second).dump();
          if (!to.dump_images.empty()) teacher.write_images(v.first, v.second);
        } catch (const std::exception& e) {
          failed.push_back(make_record(
              work[i].k, work[i].attempt,
              teacher_result::failure(std::string("could not build the request: ") + e.what()),
              now_ms()));
        }
        source.release(i);
        if (body.empty()) continue;
        if (!bodies.empty() && bytes + body.size() + 100 > bopt.max_job_bytes) {
          submit(1, bodies);
          bodies.clear();
          bytes = 200;
        }
        bytes += body.size() + 100;
        bodies.push_back({{work[i].k, work[i].attempt}, std::move(body)});
      }
    }
    if (!bodies.empty()) submit(1, bodies);
    bodies.clear();
    file_records(failed);
    poll_open();
  }
  // 3. stage 2 from every stored analysis still waiting for its label
  if (to.stages == 2) {
    std::set<std::pair<index, int>> in_stage2;
    for (const auto& dn : order)
      if (!subs[dn].ended && subs[dn].stage == 2)
        for (const auto& ka : subs[dn].items) in_stage2.insert(ka);
    std::vector<std::pair<std::pair<index, int>, std::string>> bodies;
    for (const auto& [ka, a] : analyses)
      if (pending(ka.first, ka.second) && !in_stage2.count(ka))
        bodies.push_back({ka, teacher.stage2_body(a.text).dump()});
    if (!bodies.empty()) {
      submit(2, bodies);
      poll_open();
    }
  }

  res.cost = teacher.cost_of(res.prompt_tokens, res.output_tokens) * bopt.price_factor;
  plare::io::detail::collect_preferences(out, opt, settings);
  sum.asked = prog.asked;
  sum.retried = prog.retried;
  sum.seconds = std::chrono::duration<double>(clk::now() - t0).count();
  sum.mode = "batch(" + std::to_string(res.creates) + " job(s) created, " +
             std::to_string(res.polls) + " polls)";
  return res;
}

}  // namespace http
PLARE_END_NAMESPACE
