// SPDX-License-Identifier: MIT
// Registries from C++: typed options are checked (name, type, range, choice), unknown names list
// the known ones, and a trainer over a registered loss and optimizer (type-erased) gives CPL+Adam's
// weights bit for bit.
#include <doctest/doctest.h>

#include <cstring>
#include <plare/filter/registry.hpp>
#include <plare/loss/registry.hpp>
#include <plare/optim/registry.hpp>
#include <plare/select/registry.hpp>
#include <plare/train/trainer.hpp>

#include "learn_test_util.hpp"

namespace {
/// A filter of the test's own: keeps only labels that prefer the second segment.
struct second_only {
  using label_filter_concept = plare::label_filter_tag;
  bool keep(plare::label l) const { return l == plare::label::second(); }
  double weight(plare::label) const { return 1; }
  double target(plare::label l) const { return l.y(); }
  std::string name() const { return "second-only"; }
};
}  // namespace

TEST_CASE("registry: typed options are checked, defaults filled, unknown names listed") {
  const auto frames = plare::builtin_frame_selectors();
  CHECK(frames.make("plare", {}).name() == plare::plare_frames().name());
  CHECK(frames.make("uniform", {}).select(64) ==
        plare::uniform_frames(3).select(64));  // the default
  CHECK(frames.make("uniform", {{"frame-count", 5LL}}).select(64) ==
        plare::uniform_frames(5).select(64));
  CHECK_THROWS_WITH_AS(frames.make("uniform", {{"frame-count", 0LL}}),
                       doctest::Contains("invalid frame-count: 0 is outside"), plare::usage_error);
  CHECK_THROWS_WITH_AS(frames.make("uniform", {{"frame-count", 2.5}}),
                       doctest::Contains("expects an integer"), plare::usage_error);
  CHECK_THROWS_WITH_AS(frames.make("uniform", {{"count", 2LL}}),
                       doctest::Contains("has no option 'count'"), plare::usage_error);
  CHECK_THROWS_WITH_AS(frames.make("middle", {}),
                       doctest::Contains("invalid frames: unknown frame selector 'middle' (known: "
                                         "all, first-middle-last, plare, uniform)"),
                       plare::usage_error);

  const auto filters = plare::builtin_label_filters();
  CHECK(filters.make("ignore-equal", {}).weight(plare::label::equal()) == 0.0);
  CHECK(filters.make("drop-equal", {}).keep(plare::label::equal()) == false);
  CHECK(filters.make("soft-equal", {}).target(plare::label::equal()) == 0.5);

  // a new part is one add: here a filter that keeps only labels that prefer the second segment
  plare::label_filter_registry mine = plare::builtin_label_filters();
  mine.add({"second-only",
            "keeps pairs whose second segment is preferred",
            {},
            [](const plare::option_values&) { return plare::any_label_filter(second_only{}); }});
  CHECK(mine.make("second-only", {}).keep(plare::label::first()) == false);
  CHECK(mine.names() == "drop-equal, ignore-equal, second-only, soft-equal");

  const auto losses = plare::builtin_preference_losses<float>();
  CHECK_THROWS_WITH_AS(losses.make("cpl", {{"bias", 1.5}}), doctest::Contains("invalid bias"),
                       plare::usage_error);
  const auto opts = plare::builtin_optimizers<double>();
  CHECK_THROWS_WITH_AS(opts.make("sgd", {{"momentum", std::string("high")}}),
                       doctest::Contains("expects a number"), plare::usage_error);
}

TEST_CASE("trainer over a registered loss and optimizer: CPL and Adam's weights bit for bit") {
  const auto ds = plare_test::point_mass_data<float>(30, 1);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 60, 8, 2), plare::ignore_equal{});
  plare::train_config c;
  c.hidden = {16, 16};
  c.batch = 8;
  c.steps = 30;
  c.bc_steps = 10;
  c.warmup_steps = 5;
  c.lr = 1e-3;
  c.seed = 3;
  plare::trainer<float> plain(c, ds, pairs);
  plain.run();

  const auto losses = plare::builtin_preference_losses<float>();
  const auto optimizers = plare::builtin_optimizers<float>();
  plare::trainer<float, plare::any_preference_loss<float>, plare::any_optimizer<float>> erased(
      c, ds, pairs,
      losses.make(
          "cpl",
          {{"alpha", c.cpl.alpha}, {"bias", c.cpl.contrastive_bias}, {"discount", c.cpl.discount}}),
      optimizers.make("adam", {{"lr", c.lr}}));
  erased.run();
  const auto a = plain.policy().parameters(), b = erased.policy().parameters();
  REQUIRE(a.size() == b.size());
  CHECK(std::memcmp(a.data(), b.data(), a.size_bytes()) == 0);

  // another optimizer from the registry trains differently, and is used
  plare::trainer<float, plare::any_preference_loss<float>, plare::any_optimizer<float>> with_sgd(
      c, ds, pairs, losses.make("cpl", {}),
      optimizers.make("sgd", {{"lr", 1e-2}, {"momentum", 0.9}}));
  with_sgd.run();
  CHECK(std::memcmp(a.data(), with_sgd.policy().parameters().data(), a.size_bytes()) != 0);
  CHECK(with_sgd.optimizer().target<plare::sgd<float>>() != nullptr);
}
