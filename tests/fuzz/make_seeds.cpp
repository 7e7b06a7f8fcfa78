// SPDX-License-Identifier: MIT
// Writes the seed corpora of the fuzz targets with plare's own writers: `plare_fuzz_seeds DIR`
// fills DIR/<target>/ (a few KB each). seeds.py adds numpy's and h5py's files where they apply.
// Each seed is a valid input (the readers accept it), so the fuzzer starts from deep paths.
#include <cstdint>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "../learn/learn_test_util.hpp"
#include "fuzz_util.hpp"
#if PLARE_FUZZ_HAS_NPZ
#include "plare/npz/cpl_npz.hpp"
#include "plare/npz/npz.hpp"
#endif
#if PLARE_FUZZ_HAS_HDF5
#include "plare/hdf5/minari.hpp"
#endif
#include "plare/io/dataset_io.hpp"
#include "plare/io/npy.hpp"
#include "plare/io/label_store.hpp"
#include "plare/io/checkpoint.hpp"

namespace fs = std::filesystem;

namespace {
fs::path out_root;
int written = 0;

void seed(const std::string& target, const std::string& name, const std::string& bytes) {
  const auto dir = out_root / target;
  fs::create_directories(dir);
  plare_fuzz::write_file(dir / name, bytes);
  ++written;
}
std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
fs::path work(const std::string& name) {
  const auto p = out_root / ".work" / name;
  fs::remove_all(p);
  fs::create_directories(p.parent_path());
  return p;
}

/// A small dataset: 3 episodes of 4, 3 and 5 steps, 2-d observations, 1-d actions, states.
plare::trajectory_dataset<float> tiny_dataset() {
  plare::trajectory_dataset<float> ds(2, 1, 3, true);
  float v = 0.25f;
  for (plare::index T : {4, 3, 5}) {
    plare::matrix<float> obs(2, T), act(1, T), rew(1, T);
    plare::matrix<double> st(3, T);
    for (plare::index i = 0; i < obs.size(); ++i) obs.data()[i] = v += 0.5f;
    for (plare::index i = 0; i < T; ++i) act(0, i) = rew(0, i) = -v / 10;
    for (plare::index i = 0; i < st.size(); ++i) st.data()[i] = i * 0.125;
    std::vector<std::uint8_t> succ(static_cast<std::size_t>(T), 0);
    succ.back() = T == 4;
    ds.add_episode(obs, act, rew, st, succ);
  }
  ds.task = "tiny";
  return ds;
}
plare::preference_dataset tiny_preferences() {
  plare::preference_dataset p;
  p.records.push_back({{{0, 0, 3}, {2, 1, 3}}, plare::label::first(), "oracle", "a"});
  p.records.push_back({{{1, 0, 3}, {2, 2, 3}}, plare::label::second(), "vlm", "{\"x\":1}"});
  p.records.push_back({{{0, 1, 3}, {1, 0, 3}}, plare::label::equal(), "vlm", ""});
  p.source_dataset = "tiny";
  p.settings_json = R"({"pairs":3})";
  return p;
}

void npy_seeds() {
  const std::vector<double> d{1.5, -2, 3e10, 0, 1e-300, 7};
  const std::vector<float> f{1.5f, -2, 3, 4};
  const std::vector<std::int64_t> i8{0, 5, -1};
  const std::vector<std::int8_t> i1{1, -1, 0, 2};
  const std::vector<std::uint8_t> u1{1, 0, 1};
  const std::vector<std::int32_t> i4{7, 8, 9, 10, 11, 12};
  auto put = [](const std::string& name, auto span, std::vector<std::int64_t> shape) {
    const auto file = work("npy") / name;
    fs::create_directories(file.parent_path());
    plare::io::write_npy(file, span, shape);
    seed("npy", name, slurp(file));
  };
  put("f8_2x3.npy", std::span<const double>(d), {2, 3});
  put("f4_4.npy", std::span<const float>(f), {4});
  put("f4_4x1x1.npy", std::span<const float>(f), {4, 1, 1});
  put("i8_3.npy", std::span<const std::int64_t>(i8), {3});
  put("i1_2x2.npy", std::span<const std::int8_t>(i1), {2, 2});
  put("u1_3.npy", std::span<const std::uint8_t>(u1), {3});
  put("i4_3x2.npy", std::span<const std::int32_t>(i4), {3, 2});
  put("f8_scalar.npy", std::span<const double>(d.data(), 1), {});
  put("f8_empty.npy", std::span<const double>(), {0, 3});
}

void manifest_seeds() {
  const auto ds = tiny_dataset();
  const auto dir = work("manifest") / "trajectories";
  plare::io::save_dataset(dir, ds);
  seed("manifest", "trajectories", plare_fuzz::pack_folder(dir));
  const auto pd = work("manifest") / "preferences";
  plare::io::save_preferences(pd, tiny_preferences());
  seed("manifest", "preferences", plare_fuzz::pack_folder(pd));
}

void checkpoint_seeds() {
  const auto ds = plare_test::point_mass_data<float>(4, 1);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 6, 5, 2), plare::soft_equal{});
  plare::train_config c;
  c.hidden = {3};
  c.batch = 2;
  c.steps = 2;
  c.bc_steps = 1;
  c.warmup_steps = 1;
  for (const char* precision : {"float", "double"}) {
    const auto dir = work("checkpoint") / precision;
    if (std::string(precision) == "float") {
      plare::trainer<float> t(c, ds, pairs);
      plare::io::checkpoint_every<float> saver(1000, dir);
      t.run(saver);
    } else {
      const auto dd = plare_test::point_mass_data<double>(4, 1);
      const auto pd =
          plare::make_training_pairs(plare_test::oracle_labels(dd, 6, 5, 2), plare::soft_equal{});
      plare::trainer<double> t(c, dd, pd);
      plare::io::checkpoint_every<double> saver(1000, dir);
      t.run(saver);
    }
    seed("checkpoint", precision, plare_fuzz::pack_folder(dir));
  }
}

std::string store_payloads(const std::vector<std::string>& payloads) {
  std::string s;
  for (std::size_t i = 0; i < payloads.size(); ++i) s += (i ? "\n@@REC\n" : "") + payloads[i];
  return s;
}

void label_store_seeds() {
  using plare::io::detail::dump_json;
  const std::string header = R"({"type":"header","format":1,"settings":{"pairs":2,"seed":1}})";
  plare::io::store_record ok{0,
                             0,
                             {{0, 0, 5}, {1, 2, 5}},
                             plare::teacher_result::success(plare::label::first(), "raw"),
                             "oracle",
                             1700000000000};
  ok.result.input_tokens = 10;
  ok.result.output_tokens = 3;
  plare::io::store_record bad{
      1,        1, {{0, 1, 5}, {2, 0, 5}}, plare::teacher_result::failure("HTTP 503", "busy"),
      "gemini", 1};
  const std::vector<std::string> payloads = {
      header, dump_json(plare::io::detail::record_to_json(ok)),
      dump_json(plare::io::detail::record_to_json(bad)),
      R"({"type":"batch_submit","display_name":"plare-1","stage":1,"items":[[0,0],[1,1]],"unix_ms":5})"};
  seed("label_store", "framed", std::string(1, '\0') + store_payloads(payloads));
  std::string image(plare::io::detail::store_magic, sizeof(plare::io::detail::store_magic));
  for (const auto& p : payloads) plare::io::detail::append_frame(image, p);
  seed("label_store", "raw", std::string(1, '\1') + image);
  seed("label_store", "raw_torn", std::string(1, '\1') + image.substr(0, image.size() - 7));
  // a real store file, written by label_store itself
  const auto file = work("label_store") / "labels.plrl";
  fs::create_directories(file.parent_path());
  {
    auto s = plare::io::label_store::open_or_create(file, nlohmann::json{{"pairs", 2}});
    s.append(ok);
    s.append(bad);
    s.flush();
  }
  seed("label_store", "written", std::string(1, '\1') + slurp(file));
}

#if PLARE_FUZZ_HAS_NPZ
void npz_seeds() {
  const auto ds = tiny_dataset();
  plare::preference_dataset p;
  p.records.push_back({{{0, 0, 3}, {2, 1, 3}}, plare::label::first(), "oracle", ""});
  p.records.push_back({{{1, 0, 3}, {2, 2, 3}}, plare::label::equal(), "oracle", ""});
  const auto file = work("npz") / "cpl.npz";
  fs::create_directories(file.parent_path());
  plare::npz::write_cpl_npz(file, ds, p);
  seed("npz", "cpl_written.npz", slurp(file));
  plare::npz::npz_writer w;
  const std::vector<double> d{1, 2, 3, 4, 5, 6};
  const std::vector<std::int64_t> n{1, 0};
  w.add("obs/a", std::span<const double>(d), {1, 2, 3});
  w.add("label", std::span<const std::int64_t>(n), {2});
  seed("npz", "members.npz", w.bytes());
}

#endif
#if PLARE_FUZZ_HAS_HDF5
void hdf5_seeds() {
  const auto ds = tiny_dataset();
  const auto dir = work("hdf5") / "minari";
  (void)plare::hdf5::write_minari(dir, ds, "plare/tiny-v0");
  seed("hdf5", "minari_written.hdf5", slurp(dir / "data" / "main_data.hdf5"));
}

#endif

void vlm_seeds() {
  seed(
      "vlm_answer", "gemini",
      R"({"candidates":[{"content":{"parts":[{"text":"thinking","thought":true},{"text":"second"}],"role":"model"},"finishReason":"STOP"}],"usageMetadata":{"promptTokenCount":12,"candidatesTokenCount":1,"thoughtsTokenCount":4},"modelVersion":"gemini-x"})");
  seed("vlm_answer", "gemini_blocked", R"({"promptFeedback":{"blockReason":"SAFETY"}})");
  seed(
      "vlm_answer", "openai",
      R"({"id":"c","object":"chat.completion","model":"m","choices":[{"index":0,"message":{"role":"assistant","content":"<think>hmm</think>{\"label\": \"first\"}","reasoning_content":"r"},"finish_reason":"stop"}],"usage":{"prompt_tokens":9,"completion_tokens":2}})");
  seed(
      "vlm_answer", "openai_parts",
      R"({"choices":[{"message":{"content":[{"type":"text","text":"Segment 2"}],"refusal":null},"finish_reason":"length"}]})");
  seed(
      "vlm_answer", "google_error",
      R"([{"error":{"code":429,"message":"quota","status":"RESOURCE_EXHAUSTED","details":[{"@type":"type.googleapis.com/google.rpc.QuotaFailure","violations":[{"quotaId":"GenerateRequestsPerDayPerProjectPerModel"}]},{"@type":"type.googleapis.com/google.rpc.RetryInfo","retryDelay":"12.5s"},{"reason":"API_KEY_INVALID"}]}}])");
  seed(
      "vlm_answer", "openai_error",
      R"({"error":{"message":"response_format json_schema is not supported","type":"invalid_request_error","param":"response_format","code":400}})");
  seed("vlm_answer", "text_fenced", "```json\n{\"label\": \"no difference\"}\n```");
  seed("vlm_answer", "text_lines",
       "The first clip moves the drawer.\nFinal answer: **Segment 1**.");
  seed("vlm_answer", "text_array", "[2]");
}

void batch_seeds() {
  seed(
      "batch", "operation",
      std::string(1, '\0') +
          R"({"name":"batches/abc-1","metadata":{"@type":"type.googleapis.com/google.ai.generativelanguage.v1main.GenerateContentBatch","displayName":"plare-x","state":"BATCH_STATE_SUCCEEDED","output":{"inlinedResponses":{"inlinedResponses":[{"metadata":{"key":"pair-0-attempt-0"},"response":{"candidates":[{"content":{"parts":[{"text":"first"}]}}]}},{"metadata":{"key":"pair-1-attempt-0"},"error":{"code":400,"message":"bad","status":"INVALID_ARGUMENT"}},7]}}},"done":true,"response":{"responsesFile":"files/x"}})");
  seed(
      "batch", "operation_error",
      std::string(1, '\0') +
          R"({"name":"batches/q","done":true,"error":{"code":13,"message":"internal"},"metadata":{"state":"JOB_STATE_FAILED"}})");
  seed(
      "batch", "entries",
      std::string(1, '\1') +
          store_payloads(
              {R"({"type":"batch_submit","display_name":"plare-1","stage":1,"items":[[0,0],[1,0]],"unix_ms":5})",
               R"({"type":"batch_job","display_name":"plare-1","name":"batches/abc-1"})",
               R"({"type":"batch_analysis","pair":0,"attempt":0,"analysis":"the first","thoughts":"t","job":"batches/abc-1","input_tokens":5,"output_tokens":2,"submitted_unix_ms":5})",
               R"({"type":"batch_end","display_name":"plare-1","name":"batches/abc-1","state":"BATCH_STATE_SUCCEEDED"})"}));
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: plare_fuzz_seeds OUTPUT_DIR\n";
    return 2;
  }
  out_root = argv[1];
  npy_seeds();
  manifest_seeds();
  checkpoint_seeds();
  label_store_seeds();
#if PLARE_FUZZ_HAS_NPZ
  npz_seeds();
#endif
#if PLARE_FUZZ_HAS_HDF5
  hdf5_seeds();
#endif
  vlm_seeds();
  batch_seeds();
  fs::remove_all(out_root / ".work");
  std::cout << "plare_fuzz_seeds: " << written << " seeds in " << out_root.string() << "\n";
  return 0;
}
