// SPDX-License-Identifier: MIT
/// @file env/any_environment.hpp
/// @brief Type erasure at the tool boundary: `any_environment` (any `Environment`, optionally
///        renderable and stateful), `scripted_policy` (an observation -> action function, e.g. a
///        scripted expert) and the task registry that creates both by task name.
///
/// Inner loops use concrete types; programs that pick a task by name ("point-mass",
/// "drawer-open") go through this header. A virtual call costs nanoseconds against the
/// microseconds of a physics step.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "plare/concepts/environment.hpp"
#include "plare/core/error.hpp"
#include "plare/env/behaviour.hpp"

PLARE_BEGIN_NAMESPACE

/// Any `Environment`; renders and saves state when the wrapped type can (else throws).
class any_environment {
 public:
  using environment_concept = environment_tag;

  template <Environment E>
  requires(!std::same_as<std::remove_cvref_t<E>, any_environment>) explicit any_environment(E env)
      : impl_(std::make_unique<model<E>>(std::move(env))) {}

  index observation_dim() const { return impl_->observation_dim(); }
  index action_dim() const { return impl_->action_dim(); }
  index max_episode_steps() const { return impl_->max_episode_steps(); }
  const vector<double>& reset(rng& g) { return impl_->reset(g); }
  step_result step(const_vector_ref<double> a) { return impl_->step(a); }
  const vector<double>& observation() const { return impl_->observation(); }

  bool renderable() const { return impl_->renderable(); }
  rgb_image render(int width, int height) { return impl_->render(width, height, {}); }
  /// From the camera named `camera` (empty: the default view).
  rgb_image render(int width, int height, std::string_view camera) {
    return impl_->render(width, height, camera);
  }
  /// The camera names `render` takes (empty if the environment does not render).
  std::vector<std::string> cameras() const { return impl_->cameras(); }
  bool stateful() const { return impl_->stateful(); }
  index state_dim() const { return impl_->state_dim(); }
  std::vector<double> save_state() const { return impl_->save_state(); }
  void restore_state(std::span<const double> s) { impl_->restore_state(s); }
  /// Environments whose policy input is a trimmed form of a longer raw observation (MetaWorld:
  /// 35 of 39 dims) expose the raw one as `full_observation()`; generators store it beside.
  bool has_full_observation() const { return impl_->has_full_observation(); }
  const vector<double>& full_observation() const { return impl_->full_observation(); }

  /// The wrapped environment, or nullptr if it is not an E.
  template <class E>
  E* target() noexcept {
    auto* m = dynamic_cast<model<E>*>(impl_.get());
    return m ? &m->env : nullptr;
  }

 private:
  struct base {
    virtual ~base() = default;
    virtual index observation_dim() const = 0;
    virtual index action_dim() const = 0;
    virtual index max_episode_steps() const = 0;
    virtual const vector<double>& reset(rng&) = 0;
    virtual step_result step(const_vector_ref<double>) = 0;
    virtual const vector<double>& observation() const = 0;
    virtual bool renderable() const = 0;
    virtual rgb_image render(int, int, std::string_view) = 0;
    virtual std::vector<std::string> cameras() const = 0;
    virtual bool stateful() const = 0;
    virtual index state_dim() const = 0;
    virtual std::vector<double> save_state() const = 0;
    virtual void restore_state(std::span<const double>) = 0;
    virtual bool has_full_observation() const = 0;
    virtual const vector<double>& full_observation() const = 0;
  };
  template <class E>
  struct model final : base {
    explicit model(E e) : env(std::move(e)) {}
    index observation_dim() const override { return env.observation_dim(); }
    index action_dim() const override { return env.action_dim(); }
    index max_episode_steps() const override { return env.max_episode_steps(); }
    const vector<double>& reset(rng& g) override { return env.reset(g); }
    step_result step(const_vector_ref<double> a) override { return env.step(a); }
    const vector<double>& observation() const override { return env.observation(); }
    bool renderable() const override { return RenderableEnvironment<E>; }
    rgb_image render(int w, int h, std::string_view camera) override {
      if constexpr (RenderableEnvironment<E>)
        return camera.empty() ? env.render(w, h) : env.render(w, h, camera);
      else
        throw error("plare: this environment does not render");
    }
    std::vector<std::string> cameras() const override {
      if constexpr (RenderableEnvironment<E>)
        return env.cameras();
      else
        return {};
    }
    bool stateful() const override { return StatefulEnvironment<E>; }
    index state_dim() const override {
      if constexpr (StatefulEnvironment<E>)
        return env.state_dim();
      else
        return 0;
    }
    std::vector<double> save_state() const override {
      if constexpr (StatefulEnvironment<E>)
        return env.save_state();
      else
        throw error("plare: this environment cannot save its state");
    }
    void restore_state(std::span<const double> s) override {
      if constexpr (StatefulEnvironment<E>)
        env.restore_state(s);
      else
        throw error("plare: this environment cannot restore a state");
    }
    bool has_full_observation() const override {
      return requires { env.full_observation(); };
    }
    const vector<double>& full_observation() const override {
      if constexpr (requires { env.full_observation(); })
        return env.full_observation();
      else
        return env.observation();
    }
    E env;
  };
  std::unique_ptr<base> impl_;
};

/// An observation -> action function: a scripted expert, a biased policy, a wrapped network.
/// Writes action_dim values into `action`. Scripted policies may keep per-episode state, so
/// `reset()` is called at each episode start.
struct scripted_policy {
  std::function<void(const_vector_ref<double> observation, vector_ref<double> action)> act;
  std::function<void()> reset = [] {};
};

/// Options every task understands.
struct task_options {
  index episode_length = 0;  ///< 0: the task's default horizon
};

/// A task by name: how to make its environment and its scripted policies.
struct task_info {
  std::string name;
  /// One-line task description, in the form PLARE gives the VLM ("open the drawer").
  std::string description;
  std::function<any_environment(const task_options&)> make_environment;
  /// Scripted policies by name: at least "expert"; tasks may add "biased" and others.
  std::map<std::string, std::function<scripted_policy(const any_environment&)>> policies;
  /// Behaviour-data defaults for `plare generate`: Gaussian action noise (std) on the expert and
  /// the probability of a uniformly random action, chosen per task so that about half of the
  /// generated episodes succeed (CPL's datasets: ~50%).
  double default_noise = 0.3;
  double default_epsilon = 0.0;
  /// The scripted policies behaviour episodes are drawn from by default, with probabilities
  /// (the simple form: each with `default_noise` and `default_epsilon`).
  std::vector<std::pair<std::string, double>> default_mix{{"expert", 1.0}};
  /// The default behaviour mixture in full (env/behaviour.hpp); when empty, `default_mix`.
  std::vector<behaviour_component> default_behaviour;

  /// The default mixture, either form.
  std::vector<behaviour_component> default_components() const {
    if (!default_behaviour.empty()) return default_behaviour;
    std::vector<behaviour_component> out;
    for (const auto& [name, w] : default_mix) {
      behaviour_component c;
      c.policy = name;
      c.weight = w;
      out.push_back(std::move(c));
    }
    return out;
  }
};

/// Tasks by name. `find` names the known tasks when a name is unknown.
class task_registry {
 public:
  void add(task_info t) {
    auto name = t.name;
    tasks_[name] = std::move(t);
  }
  const task_info& find(const std::string& name) const {
    auto it = tasks_.find(name);
    if (it == tasks_.end())
      throw usage_error("task", "unknown task '" + name + "' (known: " + names() + ")");
    return it->second;
  }
  bool contains(const std::string& name) const { return tasks_.count(name) != 0; }
  std::string names() const {
    std::string s;
    for (const auto& [k, v] : tasks_) {
      if (!s.empty()) s += ", ";
      s += k;
    }
    return s;
  }
  const std::map<std::string, task_info>& all() const noexcept { return tasks_; }

 private:
  std::map<std::string, task_info> tasks_;
};

PLARE_END_NAMESPACE
