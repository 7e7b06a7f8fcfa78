// SPDX-License-Identifier: MIT
// The baselines of issue 19: transitions with episode ends, the Bradley-Terry, expectile, TD and
// AWR losses (hand-computed cases and finite differences), the linear-output critic, the reward
// model, IQL and RL-VLM-F on the generic trainer with bit-exact resume, and SFT.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <plare/embed/similarity.hpp>
#include <plare/io/dataset_io.hpp>
#include <limits>
#include <plare/io/checkpoint.hpp>
#include <plare/train/guard.hpp>
#include <plare/train/iql.hpp>

#include "learn_test_util.hpp"

namespace fs = std::filesystem;

// this file shares a unity translation unit with other tests (CMakeLists.txt): its names
// live in a namespace of their own
namespace iql_test {
namespace {
fs::path scratch(const std::string& name) {
  const fs::path p = fs::path(PLARE_TEST_BINARY_DIR) / "iql_test" / name;
  fs::remove_all(p);
  fs::create_directories(p.parent_path());
  return p;
}
template <class T, class U>
bool same_bits(const T& a, const U& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0;
}
/// 20 oracle-labelled pairs of 8 steps (label seed 4): the small cases' training pairs.
template <class S>
std::vector<plare::training_pair> small_pairs(const plare::trajectory_dataset<S>& ds) {
  return plare::make_training_pairs(plare_test::oracle_labels(ds, 20, 8, 4), plare::soft_equal{});
}
plare::train_config iql_config(plare::algorithm a) {
  plare::train_config c;
  c.algo = a;
  c.hidden = {16, 16};
  c.reward_hidden = {16, 16};
  c.critic_hidden = {16, 16};
  c.dropout = 0.25;
  c.batch = 8;
  c.iql_batch = 32;
  c.steps = 40;
  c.reward_steps = 15;
  c.lr = 1e-3;
  c.critic_lr = 1e-3;
  c.seed = 5;
  return c;
}
}  // namespace

TEST_CASE(
    "transitions: s' is the next observation, the final one at an episode's end; old datasets drop "
    "the last step") {
  const auto ds = plare_test::point_mass_data<double>(4, 1);
  REQUIRE(ds.has_episode_ends());
  const auto all = plare::make_transitions(ds, nullptr);
  CHECK(all.size() == ds.step_count());
  CHECK(all.dropped_without_next == 0);
  const auto e0 = ds.episode(0);
  CHECK(all.next[0] == 1);
  CHECK(all.next[static_cast<std::size_t>(e0.length - 1)] ==
        -1);  // the final observation of episode 0
  CHECK(all.timeout[static_cast<std::size_t>(e0.length - 1)] ==
        1);  // point-mass ends by its horizon
  CHECK(all.terminal[static_cast<std::size_t>(e0.length - 1)] == 0);
  CHECK(all.reward[3] == ds.rewards()(0, 3));
  // the final observation is the one after the last action: it is not any stored observation
  CHECK((ds.final_observations().col(0) - ds.observations().col(e0.length - 1)).norm() > 0);

  // a dataset without episode ends (as written before issue 19) loads; the last steps are dropped
  plare::trajectory_dataset<double> old(ds.observation_dim(), ds.action_dim(), 0, true);
  for (plare::index e = 0; e < ds.episode_count(); ++e) {
    const auto sp = ds.episode(e);
    old.add_episode(ds.observations().middleCols(sp.begin, sp.length),
                    ds.actions().middleCols(sp.begin, sp.length),
                    ds.rewards().middleCols(sp.begin, sp.length),
                    plare::matrix<double>(0, sp.length),
                    std::vector<std::uint8_t>(static_cast<std::size_t>(sp.length), 0));
  }
  const auto dir = scratch("old_dataset");
  plare::io::save_dataset(dir, old);
  const auto back = plare::io::load_dataset<double>(dir);
  CHECK_FALSE(back.has_episode_ends());
  CHECK_FALSE(back.terminal(0));
  const auto t = plare::make_transitions(back, nullptr);
  CHECK(t.size() == ds.step_count() - ds.episode_count());
  CHECK(t.dropped_without_next == ds.episode_count());

  // and a dataset with them keeps them through disk
  const auto dir2 = scratch("new_dataset");
  plare::io::save_dataset(dir2, ds);
  const auto back2 = plare::io::load_dataset<double>(dir2);
  REQUIRE(back2.has_episode_ends());
  CHECK(back2.final_observations() == ds.final_observations());
  CHECK(back2.terminals() == ds.terminals());

  // the labelled segments' transitions: each step once
  plare::preference_dataset p;
  p.records.push_back({{{0, 0, 5}, {0, 3, 5}}, plare::label::first(), "t", ""});
  const auto pairs = plare::make_training_pairs(p, plare::soft_equal{});
  CHECK(plare::make_transitions(ds, &pairs).size() == 8);
}

TEST_CASE("Bradley-Terry: a hand-computed pair, equal labels as 0.5, and finite differences") {
  plare::matrix<double> r(2, 2), d;
  r << 1, 0.5, 2, 0.5;  // segment 1 sums to 3, segment 2 to 1: x = R2 - R1 = -2
  const std::vector<double> y1{1.0}, w{1.0};
  auto res = plare::bradley_terry<double>(r, y1, w, d);
  CHECK(res.loss == doctest::Approx(2 + std::log1p(std::exp(-2.0))));  // softplus(2)
  const double g = 1 / (1 + std::exp(2.0)) - 1;                        // sigmoid(-2) - 1
  CHECK(d(0, 1) == doctest::Approx(g));
  CHECK(d(1, 1) == doctest::Approx(g));
  CHECK(d(0, 0) == doctest::Approx(-g));
  CHECK(res.accuracy == 0.0);  // the first segment has the larger sum, the second is preferred
  CHECK(res.decided == 1);
  const std::vector<double> half{0.5};
  res = plare::bradley_terry<double>(r, half, w, d);
  CHECK(res.loss ==
        doctest::Approx(0.5 * (2 + std::log1p(std::exp(-2.0))) + 0.5 * std::log1p(std::exp(-2.0))));
  CHECK(res.decided == 0);

  plare::rng gen(3);
  plare::matrix<double> x(5, 6);
  for (plare::index i = 0; i < x.size(); ++i) x.data()[i] = plare::normal(gen);
  const std::vector<double> y{1.0, 0.0, 0.5}, ws{1.0, 0.5, 1.0};
  plare::matrix<double> dx, scratch_d;
  plare::bradley_terry<double>(x, y, ws, dx);
  for (plare::index i = 0; i < x.size(); ++i) {
    const double h = 1e-6, keep = x.data()[i];
    x.data()[i] = keep + h;
    const double up = plare::bradley_terry<double>(x, y, ws, scratch_d).loss;
    x.data()[i] = keep - h;
    const double down = plare::bradley_terry<double>(x, y, ws, scratch_d).loss;
    x.data()[i] = keep;
    CHECK(dx.data()[i] == doctest::Approx((up - down) / (2 * h)).epsilon(1e-6));
  }
}

TEST_CASE("IQL's losses: hand-computed cases and finite differences") {
  // expectile: u = q - v = (1, -1), weights (0.7, 0.3)
  std::vector<double> q{1, 0}, v{0, 1}, dv(2);
  CHECK(plare::expectile_loss<double>(q, v, 0.7, dv) == doctest::Approx(0.5));
  CHECK(dv[0] == doctest::Approx(-0.7));
  CHECK(dv[1] == doctest::Approx(0.3));
  // squared TD error
  std::vector<double> qq{1, 3}, target{0, 1}, dq(2);
  CHECK(plare::squared_td_loss<double>(qq, target, dq) == doctest::Approx(2.5));
  CHECK(dq[0] == doctest::Approx(1.0));
  CHECK(dq[1] == doctest::Approx(2.0));
  // AWR: exp(adv / beta) with beta = 1/3, clipped at 100
  std::vector<double> adv{0, std::log(2.0) / 3, 10}, wt(3);
  const double wm = plare::awr_weights<double>(adv, 1.0 / 3, 100, wt);
  CHECK(wt[0] == doctest::Approx(1.0));
  CHECK(wt[1] == doctest::Approx(2.0));
  CHECK(wt[2] == 100.0);
  CHECK(wm == doctest::Approx(103.0 / 3));
  std::vector<double> logp{-1, -2, -0.5}, dl(3);
  CHECK(plare::awr_loss<double>(logp, wt, dl) == doctest::Approx((1 + 4 + 50) / 3.0));
  CHECK(dl[1] == doctest::Approx(-2.0 / 3));

  plare::rng g(9);
  std::vector<double> a(7), b(7), da(7), scratch(7);
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = plare::normal(g), b[i] = plare::normal(g);
  auto fd = [&](auto loss) {
    loss(a, da);
    for (std::size_t i = 0; i < a.size(); ++i) {
      const double h = 1e-6, keep = a[i];
      a[i] = keep + h;
      const double up = loss(a, scratch);
      a[i] = keep - h;
      const double down = loss(a, scratch);
      a[i] = keep;
      CHECK(da[i] == doctest::Approx((up - down) / (2 * h)).epsilon(1e-6));
    }
  };
  fd([&](std::vector<double>& x, std::vector<double>& d) {
    return plare::expectile_loss<double>(b, x, 0.7, d);
  });
  fd([&](std::vector<double>& x, std::vector<double>& d) {
    return plare::squared_td_loss<double>(x, b, d);
  });
  for (auto& x : b) x = std::abs(x);  // AWR weights are positive
  fd([&](std::vector<double>& x, std::vector<double>& d) {
    return plare::awr_loss<double>(x, b, d);
  });
}

TEST_CASE(
    "a linear-output critic's parameter gradient through the Bradley-Terry loss matches finite "
    "differences") {
  plare::rng g(4);
  auto net = plare::make_critic<double>(3, 1, {6, 5}, g);
  const plare::index l = 3, b = 2;
  plare::matrix<double> sa(3, 2 * b * l), d_r;
  for (plare::index i = 0; i < sa.size(); ++i) sa.data()[i] = plare::normal(g);
  const std::vector<double> y{1.0, 0.5}, w{1.0, 1.0};
  auto loss = [&](plare::matrix<double>* d) {
    const auto& r = net.forward_train(sa, g);
    plare::matrix<double> scratch;
    return plare::bradley_terry<double>(Eigen::Map<const plare::matrix<double>>(r.data(), l, 2 * b),
                                        y, w, d ? *d : scratch)
        .loss;
  };
  loss(&d_r);
  std::vector<double> grad(static_cast<std::size_t>(net.parameter_count()));
  net.backward(Eigen::Map<const plare::matrix<double>>(d_r.data(), 1, 2 * b * l), grad);
  auto p = net.parameters();
  for (std::size_t i = 0; i < p.size(); i += 3) {
    const double h = 1e-6, keep = p[i];
    p[i] = keep + h;
    const double up = loss(nullptr);
    p[i] = keep - h;
    const double down = loss(nullptr);
    p[i] = keep;
    CHECK(grad[i] == doctest::Approx((up - down) / (2 * h)).epsilon(1e-5));
  }
  // no squashing: outputs beyond [-1, 1] are possible, and act() does not clamp
  net.bias(net.layer_count() - 1)[0] = 5.0;
  plare::matrix<double> out(1, 1);
  net.act(sa.leftCols(1), out);
  CHECK(out(0, 0) > 1.0);
}

TEST_CASE("the reward model learns oracle preferences on point-mass (held-out accuracy)") {
  const auto ds = plare_test::point_mass_data<float>(60, 11);
  const auto train =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 300, 10, 12), plare::soft_equal{});
  const auto held =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 200, 10, 13), plare::soft_equal{});
  plare::rng g(1);
  plare::reward_model<float> m(ds.observation_dim(), ds.action_dim(),
                               {.hidden = {32, 32}, .ensemble = 2, .lr = 3e-3}, g);
  CHECK(m.size() == 2);
  plare::pair_batch<float> batch(ds, train, 32);
  plare::epoch_sampler sampler(static_cast<plare::index>(train.size()), 32, 2);
  plare::matrix<float> sa(ds.observation_dim() + ds.action_dim(), batch.obs.cols());
  const double before = plare::reward_accuracy(m, ds, held);
  double first_loss = 0, last_loss = 0;
  for (int k = 0; k < 300; ++k) {
    batch.gather(sampler.next());
    sa.topRows(ds.observation_dim()) = batch.obs;
    sa.bottomRows(ds.action_dim()) = batch.act;
    const auto r = m.train_step(sa, batch.segment_length(), batch.y, batch.w);
    if (k == 0) first_loss = r.loss;
    last_loss = r.loss;
  }
  const double after = plare::reward_accuracy(m, ds, held);
  MESSAGE("held-out accuracy " << before << " -> " << after << ", loss " << first_loss << " -> "
                               << last_loss);
  CHECK(last_loss < first_loss);
  CHECK(after > 0.8);
}

TEST_CASE(
    "IQL and RL-VLM-F: resumed from a checkpoint equal an unbroken run (memcmp), every network") {
  const auto ds = plare_test::point_mass_data<float>(20, 3);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 40, 8, 4), plare::soft_equal{});
  for (auto algo : {plare::algorithm::iql, plare::algorithm::rlvlmf}) {
    CAPTURE(plare::to_string(algo));
    const auto c = iql_config(algo);
    auto full = plare::make_iql_trainer<float>(c, ds, pairs);
    full->run();
    for (plare::index k : {7, 15, 22}) {
      CAPTURE(k);
      const auto dir = scratch(std::string("resume_") + plare::to_string(algo) + std::to_string(k));
      {
        auto part = plare::make_iql_trainer<float>(c, ds, pairs);
        while (part->step() < k) part->train_step();
        plare::io::save_checkpoint(dir, *part);
      }
      const auto stored = plare::io::read_checkpoint_config(dir);
      CHECK(stored.algo == algo);
      CHECK(stored.reward_steps == c.reward_steps);
      auto resumed = plare::make_iql_trainer<float>(stored, ds, pairs);
      plare::io::load_checkpoint(dir, *resumed);
      CHECK(resumed->step() == k);
      resumed->run();
      CHECK(same_bits(resumed->policy().parameters(), full->policy().parameters()));
      const auto a = resumed->algorithm().networks(), b = full->algorithm().networks();
      REQUIRE(a.size() == b.size());
      for (std::size_t i = 0; i < a.size(); ++i) {
        CAPTURE(a[i].name);
        CHECK(same_bits(std::as_const(*a[i].net).parameters(),
                        std::as_const(*b[i].net).parameters()));
      }
    }
    CHECK(std::string(full->algorithm().phase_name(0)) ==
          (algo == plare::algorithm::rlvlmf ? "reward" : "iql"));
  }
}

TEST_CASE("a checkpoint missing one of the algorithm's networks is refused, naming it") {
  const auto ds = plare_test::point_mass_data<float>(10, 3);
  const auto pairs = small_pairs(ds);
  auto cpl_cfg = iql_config(plare::algorithm::cpl);
  cpl_cfg.bc_steps = 5;
  cpl_cfg.warmup_steps = 5;
  plare::trainer<float> t(cpl_cfg, ds, pairs);
  t.train_step();
  const auto dir = scratch("cpl_for_iql");
  plare::io::save_checkpoint(dir, t);
  auto iql = plare::make_iql_trainer<float>(iql_config(plare::algorithm::iql), ds, pairs);
  CHECK_THROWS_WITH_AS(plare::io::load_checkpoint(dir, *iql), doctest::Contains("\"value\""),
                       plare::data_error);
}

TEST_CASE("IQL on true rewards: V tracks the data's values and the critics' losses fall") {
  const auto ds = plare_test::point_mass_data<float>(40, 21);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 60, 10, 4), plare::soft_equal{});
  auto c = iql_config(plare::algorithm::iql);
  c.hidden = {32, 32};
  c.critic_hidden = {32, 32};
  c.steps = 600;
  c.iql_batch = 64;
  c.whole_dataset = true;
  auto t = plare::make_iql_trainer<float>(c, ds, pairs);
  double q_first = 0, q_last = 0, v_last = 0;
  for (plare::index k = 0; k < c.steps; ++k) {
    const auto st = t->train_step();
    if (k < 50) q_first += st.q_loss / 50;
    if (k >= c.steps - 50) q_last += st.q_loss / 50, v_last += st.value_loss / 50;
    CHECK_FALSE(st.bc_phase);
    REQUIRE(std::isfinite(st.loss));
  }
  MESSAGE("q loss " << q_first << " -> " << q_last << ", value loss " << v_last);
  CHECK(q_last < q_first);
  // rewards in [0, 1] at gamma 0.99: V is positive and grows towards 1 / (1 - gamma) = 100
  plare::matrix<float> v(1, 10);
  t->algorithm().value().act(ds.observations().leftCols(10), v);
  CHECK(v.minCoeff() > 0.0f);
}

TEST_CASE(
    "SFT: BC on all segments, then on the preferred ones, with the optimizer restarted at the "
    "switch") {
  const auto ds = plare_test::point_mass_data<float>(10, 3);
  const auto pairs = small_pairs(ds);
  auto c = iql_config(plare::algorithm::sft);
  c.bc_steps = 3;
  c.warmup_steps = 0;
  c.steps = 6;
  plare::trainer<float> t(c, ds, pairs);
  CHECK(std::string(t.phase()) == "bc");
  for (int k = 0; k < 3; ++k) t.train_step();
  CHECK(t.optimizer().step_count() == 0);  // restarted after the BC-on-all phase
  CHECK(std::string(t.phase()) == "sft");
  const auto st = t.train_step();
  CHECK(st.phase == 1);
  CHECK(st.bc_phase);
  CHECK(t.learning_rate_at(4) == c.lr);  // no warm-up
}

TEST_CASE(
    "similarity rewards: the progress test embedder's similarity rises as the point nears the "
    "goal") {
  static_assert(plare::Embedder<plare::point_mass_progress_embedder>);
  plare::task_registry reg;
  plare::register_point_mass(reg);
  auto env = reg.find("point-mass").make_environment({});
  plare::trajectory_dataset<double> ds = plare_test::point_mass_data<double>(6, 2);
  const plare::point_mass_progress_embedder emb;
  const auto r = plare::similarity_rewards(ds, env, emb, "the point is at the goal");
  REQUIRE(static_cast<plare::index>(r.size()) == ds.step_count());
  // similarity and the true (distance) reward move together over the data
  double mr = 0, ms = 0;
  for (plare::index t = 0; t < ds.step_count(); ++t)
    mr += ds.rewards()(0, t), ms += r[static_cast<std::size_t>(t)];
  mr /= static_cast<double>(ds.step_count());
  ms /= static_cast<double>(ds.step_count());
  double cov = 0, vr = 0, vs = 0;
  for (plare::index t = 0; t < ds.step_count(); ++t) {
    const double a = ds.rewards()(0, t) - mr, b = r[static_cast<std::size_t>(t)] - ms;
    cov += a * b, vr += a * a, vs += b * b;
  }
  const double corr = cov / std::sqrt(vr * vs);
  MESSAGE("correlation of similarity and true reward " << corr);
  CHECK(corr > 0.8);
  for (double x : r) CHECK((x > 0 && x <= 1.0));
  // another text turns the reward around
  const auto other = plare::similarity_rewards(ds, env, emb, "the point is far away");
  CHECK(other[5] != r[5]);
  // a clip of frames is embedded as one
  plare::similarity_options clip;
  clip.clip = 4;
  const auto rc = plare::similarity_rewards(ds, env, emb, "the point is at the goal", clip);
  CHECK(rc.size() == r.size());
  const auto with = plare::with_rewards(ds, r);
  CHECK(with.rewards()(0, 7) == r[7]);
}

TEST_CASE("IQL and RL-VLM-F in double precision") {
  const auto ds = plare_test::point_mass_data<double>(10, 3);
  const auto pairs = small_pairs(ds);
  auto c = iql_config(plare::algorithm::rlvlmf);
  c.steps = 20;
  c.reward_steps = 10;
  auto t = plare::make_iql_trainer<double>(c, ds, pairs);
  t->run();
  CHECK(t->step() == 20);
  for (double p : t->policy().parameters()) REQUIRE(std::isfinite(p));
  const auto dir = scratch("double");
  plare::io::save_checkpoint(dir, *t);
  auto back = plare::make_iql_trainer<double>(c, ds, pairs);
  plare::io::load_checkpoint(dir, *back);
  CHECK(same_bits(back->algorithm().value().parameters(), t->algorithm().value().parameters()));
  // a float program refuses the double checkpoint, naming the field
  const auto fds = plare_test::point_mass_data<float>(10, 3);
  auto f = plare::make_iql_trainer<float>(c, fds, pairs);
  CHECK_THROWS_WITH_AS(plare::io::load_checkpoint(dir, *f), doctest::Contains("precision"),
                       plare::data_error);
}

TEST_CASE("a diverged IQL update stops the run, naming the phase and the batch of transitions") {
  const auto ds = plare_test::point_mass_data<float>(10, 3);
  const auto pairs = small_pairs(ds);
  auto c = iql_config(plare::algorithm::iql);
  c.steps = 10;
  auto t = plare::make_iql_trainer<float>(c, ds, pairs);
  t->train_step();
  t->policy().parameters()[3] =
      std::numeric_limits<float>::quiet_NaN();  // as a non-finite gradient would leave it
  plare::stop_on_non_finite<float> finite;
  CHECK_THROWS_WITH_AS(t->run(finite), doctest::Contains("iql phase"), plare::training_diverged);
  auto t2 = plare::make_iql_trainer<float>(c, ds, pairs);
  t2->train_step();
  t2->policy().parameters()[3] = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH_AS(t2->run(finite), doctest::Contains("batch of transitions"),
                       plare::training_diverged);
}

TEST_CASE(
    "reward_scale: IQL at scale s trains exactly as at scale 1 on the rewards times s, and is kept "
    "in the checkpoint's configuration") {
  const auto ds = plare_test::point_mass_data<float>(10, 3);
  const auto pairs = small_pairs(ds);
  auto c = iql_config(plare::algorithm::iql);
  c.steps = 20;
  c.reward_scale = 0.25;  // a power of two: s * r is exact, so both runs see the same rewards
  std::vector<float> scaled(static_cast<std::size_t>(ds.step_count()));
  for (plare::index t = 0; t < ds.step_count(); ++t)
    scaled[static_cast<std::size_t>(t)] = 0.25f * ds.rewards()(0, t);
  const auto ds_scaled = plare::with_rewards(ds, scaled);
  auto a = plare::make_iql_trainer<float>(c, ds, pairs);
  a->run();
  auto unit = c;
  unit.reward_scale = 1;
  auto b = plare::make_iql_trainer<float>(unit, ds_scaled, pairs);
  b->run();
  CHECK(same_bits(a->policy().parameters(), b->policy().parameters()));
  CHECK(same_bits(a->algorithm().value().parameters(), b->algorithm().value().parameters()));
  // and the scale is not a no-op: at scale 1 on the original rewards the values differ
  auto u = plare::make_iql_trainer<float>(unit, ds, pairs);
  u->run();
  CHECK_FALSE(same_bits(a->algorithm().value().parameters(), u->algorithm().value().parameters()));
  // the configuration round trip keeps it; a manifest from before the option reads as 1
  auto j = plare::io::config_to_json(c);
  CHECK(plare::io::config_from_json(j, "m.json").reward_scale == 0.25);
  j.erase("reward_scale");
  CHECK(plare::io::config_from_json(j, "m.json").reward_scale == 1);
  // a scale that is not positive is refused, naming the option
  c.reward_scale = 0;
  CHECK_THROWS_WITH_AS(plare::make_iql_trainer<float>(c, ds, pairs),
                       doctest::Contains("reward_scale"), plare::usage_error);
}
}  // namespace iql_test
