// SPDX-License-Identifier: MIT
/// @file mujoco/sawyer.hpp
/// @brief The Sawyer base shared by the MetaWorld-like tasks: `sawyer_env<Task>` models
///        `Environment`, `RenderableEnvironment` and `StatefulEnvironment`. The task supplies its
///        objects (MJCF), their randomisation, the object part of the observation, reward and
///        success; the base does the rest exactly as tasks.md 1 and CPL's wrapper (5) describe.
///
/// Per step (tasks.md 1.2): mocap_pos <- clip(mocap_pos + 0.01 clip(a[0:3]), hand bounds),
/// mocap_quat <- (1, 0, 1, 0)/sqrt 2, ctrl <- (a3, -a3) (a3 = +1 closes), 5 substeps of 2.5 ms.
/// Observation (39, tasks.md 1.5): [hand(3), gripper(1), object pos(3), object quat(4), zeros(7)]
/// for the current frame, the same 18 for the previous frame (prev = curr at reset), goal(3).
/// `observation()` is CPL's 35-dim trim (drops the previous hand and gripper, indices 18..21),
/// the policy input; `full_observation()` is the raw 39.
///
/// A Task type provides (see drawer_open.hpp for the model):
///   static constexpr const char* name; static constexpr std::size_t random_dim;
///   std::string model_xml() const;
///   void bind(const mjModel*);                                     // look up ids
///   void reset(mjModel*, mjData*, rng&);                           // sample and place objects
///   void random_values(double* out) const;                         // random_dim values
///   void apply_random_values(mjModel*, const double* in);          // restore them
///   void object(const mjModel*, const mjData*, double* pos, double* quat) const;
///   std::array<double, 3> goal() const;
///   task_evaluation evaluate(const sawyer_frame&) const;
/// and optionally (detected with requires-expressions):
///   void after_reset(mjModel*, mjData*);   // after the hand reset (e.g. settle an object)
///   void after_step(mjModel*, mjData*);    // after the substeps (e.g. rewrite a goal site)
#pragma once

#if !defined(PLARE_HAS_MUJOCO)
#error "plare/mujoco/sawyer.hpp needs the plare::mujoco CMake target (it defines PLARE_HAS_MUJOCO)"
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "plare/concepts/environment.hpp"
#include "plare/core/error.hpp"
#include "plare/core/rng.hpp"
#include "plare/mujoco/assets.hpp"
#include "plare/mujoco/model.hpp"
#include "plare/mujoco/render.hpp"

PLARE_BEGIN_NAMESPACE
namespace mujoco {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// Options shared by the Sawyer tasks.
struct sawyer_config {
  index episode_length = 250;  ///< CPL's horizon; MetaWorld's is 500
  /// CPL's hand randomisation at reset: the hand target (0, 0.6, 0.2) + U(+-(0.25, 0.15, 0.2)),
  /// clipped to the hand bounds, reached in 50 x 5 substeps with the gripper open.
  bool randomize_hand = true;
  double reward_scale = 1.0;  ///< MetaWorld's rewards lie in [0, 10]; 0.1 gives CPL's [0, 1]
  int frame_skip = 5;
  void validate() const {
    detail::require(episode_length > 0, "episode_length",
                    "must be positive, got " + std::to_string(episode_length));
    detail::require(frame_skip > 0, "frame_skip",
                    "must be positive, got " + std::to_string(frame_skip));
    detail::require(reward_scale > 0, "reward_scale", "must be positive");
  }
};

/// What a task's reward sees: positions after the step and the action taken.
struct sawyer_frame {
  std::array<double, 3> hand;      ///< body `plr_hand` (obs 0..2)
  std::array<double, 3> tcp;       ///< midpoint of the finger tips
  std::array<double, 3> init_tcp;  ///< the TCP after the default hand reset (reward margins)
  std::array<double, 3> object;    ///< obs 4..6
  std::array<double, 3> goal;
  double gripper = 0;  ///< obs 3
  std::array<double, 4> action{};
  const mjModel* model = nullptr;  ///< for task rewards that need more (contacts, joint angles)
  const mjData* data = nullptr;
};

struct task_evaluation {
  double reward = 0;  ///< MetaWorld scale, [0, 10]
  bool success = false;
};

namespace detail {
inline double norm3(double x, double y, double z) noexcept {
  return std::sqrt(x * x + y * y + z * z);
}
inline constexpr double hand_quat[4] = {0.70710678118654752, 0, 0.70710678118654752, 0};
}  // namespace detail

template <class Task>
class sawyer_env {
 public:
  using environment_concept = environment_tag;
  using task_type = Task;
  static constexpr index full_dim = 39;
  static constexpr index obs_dim = 35;
  static constexpr index act_dim = 4;
  static constexpr double action_scale = 0.01;
  static constexpr std::array<double, 3> hand_low{-0.5, 0.40, 0.05};
  static constexpr std::array<double, 3> hand_high{0.5, 1.0, 0.5};
  static constexpr std::array<double, 3> hand_init{0.0, 0.6, 0.2};
  static constexpr std::array<double, 3> hand_random_range{0.25, 0.15, 0.2};

  explicit sawyer_env(sawyer_config cfg = {}, Task task = {}) : cfg_(cfg), task_(std::move(task)) {
    cfg_.validate();
    model_ = load_model_from_string(task_.model_xml(), std::string(Task::name) + ".xml");
    data_ = make_data(model_.get());
    const mjModel* m = model_.get();
    hand_body_ = require_id(m, mjOBJ_BODY, "plr_hand");
    const int mocap_body = require_id(m, mjOBJ_BODY, "plr_mocap");
    mocap_ = m->body_mocapid[mocap_body];
    right_tip_ = require_id(m, mjOBJ_SITE, "plr_right_tip");
    left_tip_ = require_id(m, mjOBJ_SITE, "plr_left_tip");
    camera_ = require_id(m, mjOBJ_CAMERA, "plr_corner");
    task_.bind(m);
    // the weld pulls the hand frame exactly onto the mocap frame (tasks.md 1.2, reset_mocap_welds)
    const int weld = require_id(m, mjOBJ_EQUALITY, "plr_hand_weld");
    mjtNum* eq = model_->eq_data + weld * mjNEQDATA;
    std::fill(eq, eq + mjNEQDATA, 0.0);
    eq[6] = 1.0;   // relative quaternion (1, 0, 0, 0) after anchor(3) and relative position(3)
    eq[10] = 1.0;  // torquescale
    obs_.setZero(obs_dim);
    full_.setZero(full_dim);
    // the default hand reset from qpos0 is the same every episode: do it once, keep the result
    mj_resetData(m, data_.get());
    apply_gravity_compensation();
    hand_reset(hand_init);
    settled_ = save_physics();
    mj_kinematics(m, data_.get());  // positions of the settled state itself
    init_tcp_ = tcp();
    refresh_observation(true);
  }

  sawyer_env(sawyer_env&&) noexcept = default;
  sawyer_env& operator=(sawyer_env&&) noexcept = default;

  const sawyer_config& config() const noexcept { return cfg_; }
  index observation_dim() const noexcept { return obs_dim; }
  index action_dim() const noexcept { return act_dim; }
  index max_episode_steps() const noexcept { return cfg_.episode_length; }

  /// Starts an episode: the settled default hand pose, the task's object randomisation, then
  /// (CPL) the randomised hand reset. Randomness only from `g`.
  const vector<double>& reset(rng& g) {
    load_physics(settled_);
    task_.reset(model_.get(), data_.get(), g);
    if (cfg_.randomize_hand) {
      std::array<double, 3> target;
      for (int i = 0; i < 3; ++i)
        target[i] =
            std::clamp(hand_init[i] + uniform(g, -hand_random_range[i], hand_random_range[i]),
                       hand_low[i], hand_high[i]);
      hand_reset(target);
    }
    if constexpr (requires { task_.after_reset(model_.get(), data_.get()); })
      task_.after_reset(model_.get(), data_.get());
    mj_kinematics(model_.get(), data_.get());
    t_ = 0;
    refresh_observation(true);
    return obs_;
  }

  step_result step(const_vector_ref<double> a) {
    if (a.size() != act_dim)
      throw usage_error("action", std::string(Task::name) + " actions have 4 components, got " +
                                      std::to_string(a.size()));
    std::array<double, 4> act;
    for (int i = 0; i < 4; ++i) act[i] = std::isfinite(a[i]) ? std::clamp(a[i], -1.0, 1.0) : 0.0;
    mjData* d = data_.get();
    const mjModel* m = model_.get();
    for (int i = 0; i < 3; ++i)
      d->mocap_pos[3 * mocap_ + i] = std::clamp(
          d->mocap_pos[3 * mocap_ + i] + action_scale * act[i], hand_low[i], hand_high[i]);
    std::copy(detail::hand_quat, detail::hand_quat + 4, d->mocap_quat + 4 * mocap_);
    d->ctrl[0] = act[3];
    d->ctrl[1] = -act[3];
    const int bad_before = instability_count();
    for (int k = 0; k < cfg_.frame_skip; ++k) mj_step(m, d);
    ++t_;
    const bool done = t_ >= cfg_.episode_length;
    if (instability_count() != bad_before) {
      // MuJoCo reset the data after a blow-up: like MetaWorld, keep the last stable observation
      // and report reward 0, no success. The reset also cleared the arm's gravity compensation.
      apply_gravity_compensation();
      return {0.0, false, done};
    }
    if constexpr (requires { task_.after_step(model_.get(), d); })
      task_.after_step(model_.get(), d);
    mj_kinematics(m, d);  // positions of the new state, so observations match a restored state
    refresh_observation(false);
    const task_evaluation ev = task_.evaluate(frame(act));
    return {ev.reward * cfg_.reward_scale, ev.success, done};
  }

  /// CPL's 35-dim observation (the policy input).
  const vector<double>& observation() const noexcept { return obs_; }
  /// MetaWorld's raw 39-dim observation.
  const vector<double>& full_observation() const noexcept { return full_; }

  /// Reward and success of the current state under `action` (MetaWorld scale times reward_scale):
  /// for tests at constructed states.
  task_evaluation evaluate(std::array<double, 4> action = {}) const {
    task_evaluation ev = task_.evaluate(frame(action));
    ev.reward *= cfg_.reward_scale;
    return ev;
  }

  // --- StatefulEnvironment
  /// Layout: [step, time, qpos(nq), qvel(nv), act(na), ctrl(nu), mocap_pos(3), mocap_quat(4),
  /// qacc_warmstart(nv), previous frame(18), task random values]. Everything the next mj_step
  /// reads, so a restored state replays bit for bit.
  index state_dim() const noexcept {
    const mjModel* m = model_.get();
    return 2 + m->nq + 2 * m->nv + m->na + m->nu + 7 * m->nmocap + 18 +
           static_cast<index>(Task::random_dim);
  }
  std::vector<double> save_state() const {
    const mjModel* m = model_.get();
    const mjData* d = data_.get();
    std::vector<double> s;
    s.reserve(static_cast<std::size_t>(state_dim()));
    s.push_back(static_cast<double>(t_));
    s.push_back(d->time);
    s.insert(s.end(), d->qpos, d->qpos + m->nq);
    s.insert(s.end(), d->qvel, d->qvel + m->nv);
    s.insert(s.end(), d->act, d->act + m->na);
    s.insert(s.end(), d->ctrl, d->ctrl + m->nu);
    s.insert(s.end(), d->mocap_pos, d->mocap_pos + 3 * m->nmocap);
    s.insert(s.end(), d->mocap_quat, d->mocap_quat + 4 * m->nmocap);
    s.insert(s.end(), d->qacc_warmstart, d->qacc_warmstart + m->nv);
    s.insert(s.end(), full_.data() + 18, full_.data() + 36);
    std::array<double, Task::random_dim> r{};
    task_.random_values(r.data());
    s.insert(s.end(), r.begin(), r.end());
    return s;
  }
  void restore_state(std::span<const double> s) {
    if (static_cast<index>(s.size()) != state_dim())
      throw usage_error("state", std::string(Task::name) + " states have " +
                                     std::to_string(state_dim()) + " values, got " +
                                     std::to_string(s.size()));
    const mjModel* m = model_.get();
    mjData* d = data_.get();
    const double* p = s.data();
    const double step = *p++;
    if (!(step >= 0) || step != std::floor(step))
      throw usage_error("state", "step count is not a non-negative integer");
    t_ = static_cast<index>(step);
    d->time = *p++;
    auto take = [&p](mjtNum* dst, int n) {
      std::copy(p, p + n, dst);
      p += n;
    };
    take(d->qpos, m->nq);
    take(d->qvel, m->nv);
    take(d->act, m->na);
    take(d->ctrl, m->nu);
    take(d->mocap_pos, 3 * m->nmocap);
    take(d->mocap_quat, 4 * m->nmocap);
    take(d->qacc_warmstart, m->nv);
    vector<double> prev = Eigen::Map<const vector<double>>(p, 18);
    p += 18;
    task_.apply_random_values(model_.get(), p);
    mj_kinematics(m, d);
    refresh_observation(true);
    full_.segment(18, 18) = prev;
    trim();
  }

  // --- RenderableEnvironment
  /// An RGB frame of the current state from the corner camera `plr_corner` (mujoco/assets.hpp).
  rgb_image render(int width = 200, int height = 200) { return render(width, height, camera_); }
  /// ... from the camera named `camera` (`sawyer_cameras`: "corner", "corner2"; empty: "corner").
  /// @throws usage_error naming the known cameras for any other name.
  rgb_image render(int width, int height, std::string_view camera) {
    return render(width, height, camera_id(camera));
  }
  /// The names `render` takes.
  std::vector<std::string> cameras() const {
    return {std::begin(sawyer_cameras), std::end(sawyer_cameras)};
  }
  /// The model camera id of a camera name.
  int camera_id(std::string_view camera) const {
    if (camera.empty()) return camera_;
    for (auto c : sawyer_cameras)
      if (c == camera)
        return require_id(model_.get(), mjOBJ_CAMERA, ("plr_" + std::string(c)).c_str());
    std::string known;
    for (auto c : sawyer_cameras) known += (known.empty() ? "" : ", ") + std::string(c);
    throw usage_error("camera", "unknown camera '" + std::string(camera) + "' (" +
                                    std::string(Task::name) + " has: " + known + ")");
  }
  /// ... from model camera `camera` (-1: MuJoCo's free camera).
  rgb_image render(int width, int height, int camera) {
    if (!renderer_) renderer_ = std::make_unique<offscreen_renderer>(model_.get());
    return renderer_->render(data_.get(), camera, width, height);
  }

  // --- access for tests, tools and task code
  const mjModel* model() const noexcept { return model_.get(); }
  mjModel* model() noexcept { return model_.get(); }
  const mjData* data() const noexcept { return data_.get(); }
  mjData* data() noexcept { return data_.get(); }
  const Task& task() const noexcept { return task_; }
  Task& task() noexcept { return task_; }
  index steps_taken() const noexcept { return t_; }
  std::array<double, 3> hand_position() const noexcept {
    const mjtNum* x = data_->xpos + 3 * hand_body_;
    return {x[0], x[1], x[2]};
  }
  std::array<double, 3> mocap_position() const noexcept {
    const mjtNum* x = data_->mocap_pos + 3 * mocap_;
    return {x[0], x[1], x[2]};
  }
  std::array<double, 3> tcp() const noexcept {
    const mjtNum* r = data_->site_xpos + 3 * right_tip_;
    const mjtNum* l = data_->site_xpos + 3 * left_tip_;
    return {(r[0] + l[0]) / 2, (r[1] + l[1]) / 2, (r[2] + l[2]) / 2};
  }
  const std::array<double, 3>& init_tcp() const noexcept { return init_tcp_; }
  /// Gripper opening obs[3]: finger-tip distance / 0.1, clipped to [0, 1].
  double gripper_opening() const noexcept {
    const mjtNum* r = data_->site_xpos + 3 * right_tip_;
    const mjtNum* l = data_->site_xpos + 3 * left_tip_;
    return std::clamp(detail::norm3(r[0] - l[0], r[1] - l[1], r[2] - l[2]) / 0.1, 0.0, 1.0);
  }
  /// After editing data() by hand (tests): recompute positions and the observation (prev = curr).
  void refresh() {
    mj_kinematics(model_.get(), data_.get());
    refresh_observation(true);
  }
  /// The hand reset of tasks.md 1.4: 50 x {mocap at target, 5 substeps, gripper open}.
  void hand_reset(const std::array<double, 3>& target) {
    mjData* d = data_.get();
    for (int it = 0; it < 50; ++it) {
      std::copy(target.begin(), target.end(), d->mocap_pos + 3 * mocap_);
      std::copy(detail::hand_quat, detail::hand_quat + 4, d->mocap_quat + 4 * mocap_);
      d->ctrl[0] = -1.0;
      d->ctrl[1] = 1.0;
      for (int k = 0; k < cfg_.frame_skip; ++k) mj_step(model_.get(), d);
    }
  }

 private:
  struct physics {
    double time;
    std::vector<double> qpos, qvel, act, ctrl, mocap_pos, mocap_quat, warm;
  };
  physics save_physics() const {
    const mjModel* m = model_.get();
    const mjData* d = data_.get();
    return {d->time,
            {d->qpos, d->qpos + m->nq},
            {d->qvel, d->qvel + m->nv},
            {d->act, d->act + m->na},
            {d->ctrl, d->ctrl + m->nu},
            {d->mocap_pos, d->mocap_pos + 3 * m->nmocap},
            {d->mocap_quat, d->mocap_quat + 4 * m->nmocap},
            {d->qacc_warmstart, d->qacc_warmstart + m->nv}};
  }
  void load_physics(const physics& p) {
    mjData* d = data_.get();
    d->time = p.time;
    std::copy(p.qpos.begin(), p.qpos.end(), d->qpos);
    std::copy(p.qvel.begin(), p.qvel.end(), d->qvel);
    std::copy(p.act.begin(), p.act.end(), d->act);
    std::copy(p.ctrl.begin(), p.ctrl.end(), d->ctrl);
    std::copy(p.mocap_pos.begin(), p.mocap_pos.end(), d->mocap_pos);
    std::copy(p.mocap_quat.begin(), p.mocap_quat.end(), d->mocap_quat);
    std::copy(p.warm.begin(), p.warm.end(), d->qacc_warmstart);
  }
  /// The arm's links float (a real Sawyer's controller compensates gravity); the hand and fingers
  /// do not, the weld carries them. MuJoCo 2.2 has no gravcomp attribute, so each link gets a
  /// constant upward force m g at its centre of mass through xfrc_applied.
  void apply_gravity_compensation() {
    const mjModel* m = model_.get();
    mjData* d = data_.get();
    std::fill(d->xfrc_applied, d->xfrc_applied + 6 * m->nbody, 0.0);
    for (int b = 1; b < m->nbody; ++b) {
      const char* nm = mj_id2name(m, mjOBJ_BODY, b);
      if (!nm || std::strncmp(nm, "plr_link", 8) != 0) continue;
      for (int i = 0; i < 3; ++i) d->xfrc_applied[6 * b + i] = -m->body_mass[b] * m->opt.gravity[i];
    }
  }
  int instability_count() const noexcept {
    const mjData* d = data_.get();
    return d->warning[mjWARN_BADQACC].number + d->warning[mjWARN_BADQVEL].number +
           d->warning[mjWARN_BADQPOS].number;
  }
  sawyer_frame frame(const std::array<double, 4>& action) const {
    sawyer_frame f;
    f.hand = hand_position();
    f.tcp = tcp();
    f.init_tcp = init_tcp_;
    f.object = {full_[4], full_[5], full_[6]};
    f.goal = task_.goal();
    f.gripper = full_[3];
    f.action = action;
    f.model = model_.get();
    f.data = data_.get();
    return f;
  }
  /// Writes the current 18-dim frame; `reset_prev` copies it into the previous-frame block too.
  void refresh_observation(bool reset_prev) {
    if (!reset_prev) full_.segment(18, 18) = full_.head(18);
    const auto h = hand_position();
    full_[0] = h[0], full_[1] = h[1], full_[2] = h[2];
    full_[3] = gripper_opening();
    task_.object(model_.get(), data_.get(), full_.data() + 4, full_.data() + 7);
    for (int i = 11; i < 18; ++i) full_[i] = 0.0;
    if (reset_prev) full_.segment(18, 18) = full_.head(18);
    const auto g = task_.goal();
    full_[36] = g[0], full_[37] = g[1], full_[38] = g[2];
    trim();
  }
  void trim() {
    obs_.head(18) = full_.head(18);
    obs_.tail(17) = full_.tail(17);
  }

  sawyer_config cfg_;
  Task task_;
  model_ptr model_;
  data_ptr data_;
  std::unique_ptr<offscreen_renderer> renderer_;
  int hand_body_ = -1, mocap_ = -1, right_tip_ = -1, left_tip_ = -1, camera_ = -1;
  physics settled_;
  std::array<double, 3> init_tcp_{};
  index t_ = 0;
  vector<double> obs_, full_;
};

}  // namespace mujoco
PLARE_END_NAMESPACE
